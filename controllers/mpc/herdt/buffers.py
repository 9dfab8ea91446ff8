"""What the MPC stage keeps between cycles: the last plan, its counters, ring buffers of the past."""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers.types import Pose2

# ---------------------------------------------------------------------------------------
# The stage


class _Plan:
    """A solved plan: jerks on absolute cycle boundaries and the footsteps by number.

    The jerks are read from the solution's COM-ZMP offsets when asked for, with the
    operations of :meth:`HerdtQp.jerk_array <controllers.mpc.herdt.problem.HerdtQp.jerk_array>`
    (so the same values): a cycle reads one, re-planning every cycle none else.
    """

    __slots__ = ("_d", "_e", "_u", "_v_rows", "_z2", "boundaries", "footsteps", "v_ref", "variables", "x")

    def __init__(
        self,
        boundaries: list[int],
        intervals: tuple[float, ...],
        zeta: float,
        xdd0: tuple[float, float],
        footsteps: dict[int, Pose2],
        v_ref: np.ndarray,
        x: np.ndarray,
        variables: tuple[int, ...],
    ) -> None:
        """``x``: the QP solution, the offsets at the samples first per axis (``intervals`` [s] long),
        from the initial accelerations ``xdd0`` [m/s^2]; ``v_ref`` (N, 2) [m/s] the previewed
        reference over the intervals; ``variables`` the footstep numbers of the solution's footsteps."""
        self.boundaries = boundaries  # absolute cycle index of each sample
        self.footsteps = footsteps  # absolute footstep number -> pose
        self.v_ref = v_ref
        self.x = x
        self.variables = variables
        self._d = intervals
        self._z2 = z2 = zeta * zeta
        n = len(intervals)
        flat = x.tolist()
        half = len(flat) // 2
        # the offsets per axis, after the current one
        self._e = ((xdd0[0] / z2, *flat[:n]), (xdd0[1] / z2, *flat[half : half + n]))
        self._u: np.ndarray | None = None
        self._v_rows: list[list[float]] | None = None

    @property
    def u(self) -> np.ndarray:
        """The jerks (2, N) along x and y [m/s^3]."""
        if self._u is None:
            self._u = np.array([[self._jerk(axis, j) for j in range(len(self._d))] for axis in (0, 1)])
        return self._u

    def _jerk(self, axis: int, j: int) -> float:
        e = self._e[axis]
        return (e[j + 1] - e[j]) * self._z2 / self._d[j]

    def first_jerk(self) -> tuple[float, float]:
        """The jerks over the first interval [m/s^3]."""
        return self._jerk(0, 0), self._jerk(1, 0)

    def reference_velocity(self, k: int) -> tuple[float, float]:
        """Previewed reference velocity over cycle ``k`` (0 after the horizon)."""
        j = bisect.bisect_right(self.boundaries, k)
        if j >= len(self.boundaries):
            return 0.0, 0.0
        rows = self._v_rows
        if rows is None:
            rows = self._v_rows = self.v_ref.tolist()
        vx, vy = rows[j]
        return vx, vy

    def jerk(self, k: int) -> tuple[float, float]:
        """Planned jerk over cycle ``k`` (0 after the horizon)."""
        j = bisect.bisect_right(self.boundaries, k)
        if j >= len(self.boundaries):
            return 0.0, 0.0
        return self._jerk(0, j), self._jerk(1, j)


@dataclass
class _Stats:
    solves: int = 0
    failures: int = 0
    failure_statuses: dict[str, int] = field(default_factory=dict)
    failure_log: list[dict[str, Any]] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    solve_us: list[float] = field(default_factory=list)
    touchdowns: int = 0
    stops: int = 0
    starts: int = 0
    frozen_targets: int = 0
    disturbance_solves: int = 0


class _History:
    """The last ``size`` measured COM positions (one per cycle), with their running sum."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._xy = np.zeros((size, 2))
        self._i = 0  # index of the newest entry
        self._sum = [0.0, 0.0]  # Python floats: a cheap update every cycle

    def fill(self, xy: tuple[float, float]) -> None:
        """Reset to a robot that stood still at ``xy``."""
        self._xy[:] = xy
        self._sum = [float(v) for v in self._xy.sum(axis=0)]
        self._i = 0

    def append(self, xy: tuple[float, float]) -> None:
        """Record this cycle's position, dropping the oldest."""
        self._i = i = (self._i + 1) % self.size
        x, y = float(xy[0]), float(xy[1])
        old_x, old_y = self._xy[i].tolist()
        self._sum[0] += x - old_x
        self._sum[1] += y - old_y
        self._xy[i] = x, y

    def back(self, cycles: int) -> tuple[float, float]:
        """Position ``cycles`` cycles ago (the oldest kept beyond the window)."""
        row = self._xy[(self._i - min(cycles, self.size - 1)) % self.size]
        return float(row[0]), float(row[1])

    def back_many(self, cycles: np.ndarray) -> np.ndarray:
        """Positions (K, 2) ``cycles[i]`` cycles ago, each at most ``size - 1``."""
        return self._xy.take(self._i - cycles, axis=0, mode="wrap")

    def mean(self) -> tuple[float, float]:
        """Mean position over the window."""
        return float(self._sum[0] / self.size), float(self._sum[1] / self.size)


class _Ring:
    """The last ``size`` points (one per cycle), no running sum: a cheap append."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._xy = np.zeros((size, 2))
        self._i = 0  # index of the newest entry

    def append(self, x: float, y: float) -> None:
        """Record this cycle's point, dropping the oldest."""
        self._i = i = (self._i + 1) % self.size
        self._xy[i] = x, y

    def back_many(self, cycles: np.ndarray) -> np.ndarray:
        """Points (K, 2) ``cycles[i]`` cycles ago, each at most ``size - 1``."""
        return self._xy.take(self._i - cycles, axis=0, mode="wrap")

    def change_since(self, cycles: np.ndarray) -> np.ndarray:
        """The newest point less the points (K, 2) ``cycles[i]`` cycles ago, each at most ``size - 1``."""
        xy = self._xy
        return np.subtract(xy[self._i], xy.take(self._i - cycles, axis=0, mode="wrap"))
