"""The two worlds of a COM stage on a robot: where the feet were placed, and where they are.

A COM stage that commands the grounded feet where it put them down
(:class:`~controllers.base.PlacedFeet`) works in the IK's world; the plant measures the
robot in its own. The two differ by the rigid motion of each stance foot from its placed
to its measured pose: a foot lands a few millimetres off its target, and a support foot
may slip or turn by a few degrees after a hard landing (on ``pybullet``). Compared in one
frame, that offset reads as a COM error, and a footstep target computed from the measured
feet is off by the support foot's slip once commanded in the IK's world.

:class:`TwoWorlds` maps between them, for the stabilizer (``stance_relative``) and for the
stepping lifecycle (``target_relative``):

- :meth:`TwoWorlds.measured_state`: the measured COM state and CoP moved, with the feet on
  the ground, from their measured onto their placed poses (the mean over those feet), for
  the stabilizer (:mod:`controllers.stabilizer`) to read;
- :meth:`TwoWorlds.to_measured`: a point of the IK's world (the commanded ZMP) back in the
  measured world (the exact inverse of the map);
- :meth:`TwoWorlds.target_to_commanded`: a footstep target of the measured world,
  commanded at ``T_placed T_measured^-1 T_target`` of the support foot, so that it lands
  where it was asked relative to the foot it steps from; the map is kept until
  :meth:`TwoWorlds.clear_support` (a touchdown) for :meth:`TwoWorlds.point_to_measured`
  and :meth:`TwoWorlds.swing_to_measured`, which give a footstep stage the stage's capture
  point and swing-foot state in its (measured) world.
"""

from __future__ import annotations

import math

from controllers.base import PlacedFeet
from controllers.types import Foot, Observation, Pose2, wrap_angle

BOTH_FEET = (Foot.LEFT, Foot.RIGHT)
_Map = tuple[float, float, float, float, float, float]
STANCE_FEET = {None: BOTH_FEET, Foot.LEFT: (Foot.RIGHT,), Foot.RIGHT: (Foot.LEFT,)}  # by swing foot


def _apply(maps: list, x: float, y: float) -> tuple[float, float]:
    """The point (x, y) moved by each map of :meth:`TwoWorlds._maps`, the mean of the results."""
    ox = oy = 0.0
    for m in maps:
        if m is None:
            ox += x
            oy += y
            continue
        mx, my, px, py, c, s = m
        lx, ly = x - mx, y - my
        ox += px + c * lx - s * ly
        oy += py + s * lx + c * ly
    k = 1.0 / len(maps)
    return ox * k, oy * k


def moved(pose: Pose2, source: Pose2, dest: Pose2) -> Pose2:
    """``pose`` moved rigidly with a frame from ``source`` to ``dest`` (itself when they are equal)."""
    if source == dest:
        return pose
    lx, ly = source.inverse_apply(pose.x, pose.y)
    return dest.compose(lx, ly, wrap_angle(pose.yaw - source.yaw))


class MeasuredState:
    """The measured COM state and CoP a feedback scheme reads, in the IK's world."""

    __slots__ = ("p_world_com", "v_world_com", "p_world_zmp")

    def __init__(self) -> None:
        self.p_world_com = (0.0, 0.0, 0.0)  # [m]
        self.v_world_com = (0.0, 0.0, 0.0)  # [m/s]
        self.p_world_zmp: tuple[float, float] | None = None  # [m]


class TwoWorlds:
    """Maps points and poses between the measured world and the IK's (placed feet) world.

    Args:
        placed: where the stage put each foot down (read, never written here).
    """

    __slots__ = ("placed", "stance_feet", "support_map", "_measured", "_cache")

    def __init__(self, placed: PlacedFeet) -> None:
        self.placed = placed
        self.stance_feet: tuple[Foot, ...] = BOTH_FEET  # the feet the last map was taken on
        self.support_map: tuple[Pose2, Pose2] | None = None  # (measured, placed) support foot
        self._measured = MeasuredState()
        # the last maps, and what they were taken from: (obs, feet, left, right placed poses)
        self._cache: tuple = (None, None, None, None, [], 0.0)

    def to_commanded(self, obs: Observation, x: float, y: float) -> tuple[float, float]:
        """A measured world point moved with the stance feet onto where they were placed.

        The robot's feet land a few millimetres off their targets (swing tracking, slip at
        touchdown). Compared in the world frame, that rigid offset reads as a COM error,
        which the ``blend`` pull integrates into a steady drift of the reference (3 cm/s
        for 1.5 mm at 2 % a cycle, seen on ``pybullet``). Each foot on the ground
        (:attr:`stance_feet`) maps the point from its measured pose to its placed pose; the
        result is the mean over those feet.
        """
        return _apply(self._maps(obs)[0], x, y)

    def _maps(self, obs: Observation) -> tuple[list[_Map | None], float]:
        """Each stance foot's map and the mean turn of the stance feet [rad].

        A map is the measured and placed position and the cosine and sine of the turn.

        It is None for a foot whose measured pose is its placed pose (``lipm``): the
        identity. The mean turn is that of the wrapped placed-minus-measured yaws [rad]. The
        result is kept for the next call with the same observation, feet and placed poses.
        """
        placed_feet = self.placed
        feet = self.stance_feet
        left, right = placed_feet[Foot.LEFT], placed_feet[Foot.RIGHT]
        cache = self._cache
        if cache[0] is obs and cache[1] is feet and cache[2] is left and cache[3] is right:
            return cache[4], cache[5]
        maps: list[_Map | None] = []
        dyaw_sum = 0.0
        for foot in feet:
            if foot is Foot.LEFT:
                meas, placed = obs.T_world_left, left
            else:
                meas, placed = obs.T_world_right, right
            if meas == placed:  # exact where the plant puts the feet where commanded (lipm)
                maps.append(None)  # and no turn
                continue
            dyaw = placed.yaw - meas.yaw
            maps.append((meas.x, meas.y, placed.x, placed.y, math.cos(dyaw), math.sin(dyaw)))
            dyaw_sum += wrap_angle(dyaw)
        mean = dyaw_sum / len(feet)
        self._cache = (obs, feet, left, right, maps, mean)
        return maps, mean

    def measured_state(self, obs: Observation, swing: Foot | None) -> MeasuredState:
        """The measured COM state and CoP in the IK's world, ``swing`` (if any) in the air.

        The returned object is reused by the next call.
        """
        self.stance_feet = STANCE_FEET[swing]
        maps, dyaw = self._maps(obs)
        com, vel = obs.p_world_com, obs.v_world_com
        px, py = _apply(maps, com[0], com[1])
        vx, vy = vel[0], vel[1]
        c, s = math.cos(dyaw), math.sin(dyaw)
        m = self._measured
        m.p_world_com = (px, py, com[2])
        m.v_world_com = (c * vx - s * vy, s * vx + c * vy, vel[2])
        zmp = obs.p_world_zmp
        m.p_world_zmp = None if zmp is None else _apply(maps, zmp[0], zmp[1])
        return m

    def to_measured(self, obs: Observation, point: tuple[float, float]) -> tuple[float, float]:
        """A point of the IK's world back in the measured world: the inverse of :meth:`to_commanded`.

        :meth:`to_commanded` is the affine map ``p -> A p + b``, ``A`` the mean of the stance
        feet's rotations (a rotation scaled by the cosine of half their difference), so the
        inverse is exact. Uses the stance feet of the last :meth:`measured_state`.
        """
        maps = self._maps(obs)[0]
        bx, by = _apply(maps, 0.0, 0.0)
        ax, ay = _apply(maps, 1.0, 0.0)
        a, c = ax - bx, ay - by  # first column of A = (a, c); A = [[a, -c], [c, a]]
        det = a * a + c * c
        if det < 1e-12:  # the stance feet turned by opposite half turns: no inverse
            return point
        qx, qy = point[0] - bx, point[1] - by
        return (a * qx + c * qy) / det, (-c * qx + a * qy) / det

    def target_to_commanded(self, obs: Observation, support: Foot, target: Pose2) -> Pose2:
        """A target of the measured world moved with ``support`` from its measured to its placed pose.

        Keeps the map for :meth:`point_to_measured` and :meth:`swing_to_measured`.
        """
        measured, placed = obs.foot(support), self.placed[support]
        self.support_map = (measured, placed)
        return moved(target, measured, placed)

    def clear_support(self) -> None:
        """Forget the support foot's map (after a touchdown)."""
        self.support_map = None

    def point_to_measured(self, point: tuple[float, float]) -> tuple[float, float]:
        """A point of the IK's world in the measured world, moved with the support foot."""
        if self.support_map is None or self.support_map[0] == self.support_map[1]:
            return point
        measured, placed = self.support_map
        lx, ly = placed.inverse_apply(*point)
        return measured.compose(lx, ly)[:2]

    def swing_to_measured(
        self, pose: Pose2, rates: tuple[float, float, float]
    ) -> tuple[Pose2, tuple[float, float, float]]:
        """A swing-foot pose and rates (x, y [m/s], yaw [rad/s]) of the IK's world, measured world."""
        if self.support_map is None or self.support_map[0] == self.support_map[1]:
            return pose, rates
        measured, placed = self.support_map
        back = moved(pose, placed, measured)
        dyaw = measured.yaw - placed.yaw
        c, s = math.cos(dyaw), math.sin(dyaw)
        vx, vy, vyaw = rates
        return back, (c * vx - s * vy, s * vx + c * vy, vyaw)
