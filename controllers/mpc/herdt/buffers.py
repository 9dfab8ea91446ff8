"""What the MPC stage keeps between cycles: the last plan, its counters, ring buffers of the past."""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers.types import Pose2

# ---------------------------------------------------------------------------------------
# The stage


@dataclass
class _Plan:
    """A solved plan: jerks on absolute cycle boundaries and the footsteps by number."""

    boundaries: list[int]  # absolute cycle index of each sample
    u: np.ndarray  # (2, N) jerks along x and y [m/s^3]
    footsteps: dict[int, Pose2]  # absolute footstep number -> pose
    v_ref: np.ndarray  # (N, 2) previewed reference velocity over the intervals [m/s]
    x: np.ndarray  # the QP solution (solver variables)
    variables: tuple[int, ...]  # absolute footstep numbers of the variables
    # the same as floats, per sample: what the cycles read
    _jerks: list[tuple[float, float]] = field(init=False, repr=False)
    _v_ref: list[tuple[float, float]] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._jerks = list(zip(*self.u.tolist(), strict=True))
        self._v_ref = list(map(tuple, self.v_ref.tolist()))

    def reference_velocity(self, k: int) -> tuple[float, float]:
        """Previewed reference velocity over cycle ``k`` (0 after the horizon)."""
        j = bisect.bisect_right(self.boundaries, k)
        if j >= len(self.boundaries):
            return 0.0, 0.0
        return self._v_ref[j]

    def jerk(self, k: int) -> tuple[float, float]:
        """Planned jerk over cycle ``k`` (0 after the horizon)."""
        j = bisect.bisect_right(self.boundaries, k)
        if j >= len(self.boundaries):
            return 0.0, 0.0
        return self._jerks[j]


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
        row = self._xy[i]
        x, y = float(xy[0]), float(xy[1])
        self._sum[0] += x - float(row[0])
        self._sum[1] += y - float(row[1])
        row[0] = x
        row[1] = y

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
        row = self._xy[i]
        row[0] = x
        row[1] = y

    def back_many(self, cycles: np.ndarray) -> np.ndarray:
        """Points (K, 2) ``cycles[i]`` cycles ago, each at most ``size - 1``."""
        return self._xy.take(self._i - cycles, axis=0, mode="wrap")
