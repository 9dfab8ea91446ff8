"""The COM-ZMP model (7)-(9): x'' = zeta^2 (x - x_Z), integrated exactly per cycle."""

from __future__ import annotations

import math


class LipmStepper:
    """Exact one-cycle integration of the COM-ZMP model with the ZMP held constant.

    Args:
        zeta: natural frequency sqrt(g / (z - z_Z)) [1/s].
        dt: cycle [s].
    """

    __slots__ = ("zeta", "dt", "_ch", "_sh")

    def __init__(self, zeta: float, dt: float) -> None:
        self.zeta = zeta
        self.dt = dt
        self._ch = math.cosh(zeta * dt)
        self._sh = math.sinh(zeta * dt)

    def step(self, x: float, v: float, x_zmp: float) -> tuple[float, float]:
        """State (position [m], velocity [m/s]) after one cycle with ZMP ``x_zmp``."""
        e = x - x_zmp
        zeta = self.zeta
        return (
            x_zmp + e * self._ch + v / zeta * self._sh,
            e * zeta * self._sh + v * self._ch,
        )


def capture_point(x: float, v: float, zeta: float) -> float:
    """Capture point x + v / zeta [m]."""
    return x + v / zeta
