"""Planar geometry on the hot path: soles, support polygons, projections.

Pure-Python floats: for polygons of 4-8 vertices this is several times faster than numpy.
Polygons are tuples of (x, y) vertices in counter-clockwise order.
"""

from __future__ import annotations

import math
from functools import lru_cache

from controllers.params import ParameterError
from controllers.types import Pose2
from robots import Sole

Point = tuple[float, float]
Polygon = tuple[Point, ...]


def sole_polygon(T_world_foot: Pose2, sole: Sole) -> Polygon:
    """The sole's corners in the world frame, counter-clockwise."""
    c, s = math.cos(T_world_foot.yaw), math.sin(T_world_foot.yaw)
    x0, y0 = T_world_foot.x, T_world_foot.y
    return tuple((x0 + c * px - s * py, y0 + s * px + c * py) for px, py in sole.corners)


def convex_hull(points: list[Point] | tuple[Point, ...]) -> Polygon:
    """Convex hull (Andrew's monotone chain), counter-clockwise, without collinear points."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return tuple(pts)

    def cross(o: Point, a: Point, b: Point) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[Point] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list[Point] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return tuple(lower[:-1] + upper[:-1])


@lru_cache(maxsize=64)
def support_polygon(T_world_left: Pose2 | None, T_world_right: Pose2 | None, sole: Sole) -> Polygon:
    """Support polygon: the hull of the soles in contact (None for a foot in the air)."""
    points: list[Point] = []
    for pose in (T_world_left, T_world_right):
        if pose is not None:
            points.extend(sole_polygon(pose, sole))
    return convex_hull(points) if len(points) > 4 else tuple(points)


def contains(poly: Polygon, x: float, y: float, margin: float = 0.0) -> bool:
    """Whether (x, y) lies inside ``poly`` shrunk by ``margin`` [m]."""
    n = len(poly)
    if n < 3:
        return False
    for i in range(n):
        ax, ay = poly[i]
        bx, by = poly[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        # signed distance to the left of edge a->b (inside for a CCW polygon)
        if ex * (y - ay) - ey * (x - ax) < margin * math.hypot(ex, ey):
            return False
    return True


def project(poly: Polygon, x: float, y: float) -> Point:
    """The point of ``poly`` closest to (x, y) (itself when inside)."""
    if contains(poly, x, y):
        return x, y
    best = (x, y)
    best_d2 = math.inf
    n = len(poly)
    for i in range(n):
        ax, ay = poly[i]
        bx, by = poly[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        length2 = ex * ex + ey * ey
        u = 0.0 if length2 == 0.0 else ((x - ax) * ex + (y - ay) * ey) / length2
        u = 0.0 if u < 0.0 else 1.0 if u > 1.0 else u
        px, py = ax + u * ex, ay + u * ey
        d2 = (px - x) ** 2 + (py - y) ** 2
        if d2 < best_d2:
            best_d2, best = d2, (px, py)
    return best


def distance_outside(poly: Polygon, x: float, y: float) -> float:
    """Distance from (x, y) to ``poly``, 0 inside [m]."""
    px, py = project(poly, x, y)
    return math.hypot(px - x, py - y)


def shrunk_sole(sole: Sole, margin: float, name: str) -> Sole:
    """``sole`` shrunk by ``margin`` [m] on every side, an error naming ``name`` if nothing is left
    (a margin of 0 gives ``sole`` itself)."""
    m = margin
    if not (sole.x_min + m < sole.x_max - m and sole.y_min + m < sole.y_max - m):
        raise ParameterError(f"{name} = {m} m: leaves nothing of the {sole.length} x {sole.width} m sole")
    return sole if m == 0.0 else Sole(sole.x_min + m, sole.x_max - m, sole.y_min + m, sole.y_max - m)


def clip_to_sole(T_world_foot: Pose2, sole: Sole, x: float, y: float) -> Point:
    """Closest point of the sole rectangle to (x, y) (exact: clipping in the foot frame)."""
    c, s = math.cos(T_world_foot.yaw), math.sin(T_world_foot.yaw)
    dx, dy = x - T_world_foot.x, y - T_world_foot.y
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    lx = sole.x_min if lx < sole.x_min else sole.x_max if lx > sole.x_max else lx
    ly = sole.y_min if ly < sole.y_min else sole.y_max if ly > sole.y_max else ly
    return T_world_foot.x + c * lx - s * ly, T_world_foot.y + s * lx + c * ly


def in_sole(T_world_foot: Pose2, sole: Sole, x: float, y: float, margin: float = 0.0) -> bool:
    """Whether (x, y) lies in the sole shrunk by ``margin`` [m]."""
    c, s = math.cos(T_world_foot.yaw), math.sin(T_world_foot.yaw)
    dx, dy = x - T_world_foot.x, y - T_world_foot.y
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    return (
        sole.x_min + margin <= lx <= sole.x_max - margin and sole.y_min + margin <= ly <= sole.y_max - margin
    )


def polygons_overlap(a: Polygon, b: Polygon) -> bool:
    """Whether two convex polygons intersect with positive area (separating axis test)."""
    for poly in (a, b):
        n = len(poly)
        for i in range(n):
            ax, ay = poly[i]
            bx, by = poly[(i + 1) % n]
            nx, ny = by - ay, ax - bx  # outward normal of a CCW edge
            pa = [nx * px + ny * py for px, py in a]
            pb = [nx * px + ny * py for px, py in b]
            if max(pa) <= min(pb) + 1e-12 or max(pb) <= min(pa) + 1e-12:
                return False
    return True


def halfplanes(poly: Polygon) -> tuple[tuple[float, float, float], ...]:
    """Rows (a_x, a_y, b) with a . p <= b inside a CCW convex polygon (unit normals)."""
    rows = []
    n = len(poly)
    for i in range(n):
        ax, ay = poly[i]
        bx, by = poly[(i + 1) % n]
        nx, ny = by - ay, ax - bx
        norm = math.hypot(nx, ny)
        nx, ny = nx / norm, ny / norm
        rows.append((nx, ny, nx * ax + ny * ay))
    return tuple(rows)


def is_convex_ccw(poly: Polygon) -> bool:
    """Whether ``poly`` is a strictly convex counter-clockwise polygon."""
    n = len(poly)
    if n < 3:
        return False
    for i in range(n):
        ax, ay = poly[i]
        bx, by = poly[(i + 1) % n]
        cx, cy = poly[(i + 2) % n]
        if (bx - ax) * (cy - by) - (by - ay) * (cx - bx) <= 0.0:
            return False
    return True
