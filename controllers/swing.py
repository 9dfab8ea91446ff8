"""The swing foot: the minimum-acceleration law (16) in x, y and yaw, and a lift profile."""

from __future__ import annotations

import math

from controllers.types import Pose2, wrap_angle


def min_acceleration_step(
    x: float, v: float, target: float, remaining: float, h: float
) -> tuple[float, float]:
    """Advance by ``h`` along the minimum-acceleration cubic reaching ``target`` at rest.

    The cubic's initial acceleration is eq. (16), ``6/T ((x_d - x)/T - 2 v / 3)``.
    """
    if remaining <= h:
        return target, 0.0
    T = remaining
    e = target - x
    a0 = 6.0 * e / (T * T) - 4.0 * v / T
    jerk = -12.0 * e / (T * T * T) + 6.0 * v / (T * T)
    return (
        x + v * h + 0.5 * a0 * h * h + jerk * h * h * h / 6.0,
        v + a0 * h + 0.5 * jerk * h * h,
    )


def reach_interval(x: float, v: float, remaining: float, max_acceleration: float) -> tuple[float, float]:
    """Targets the cubic of (16) can land on from ``(x, v)`` with ``|acceleration| <= A``.

    The cubic from ``(x, v)`` to ``x + e`` at rest in ``T`` has its acceleration linear in
    time, ``6 e / T^2 - 4 v / T`` at the start and ``-6 e / T^2 + 2 v / T`` at the end,
    so ``|a| <= A`` over the motion holds exactly when ``e`` lies in::

        [max(4 v T, 2 v T) / 6 - A T^2 / 6,  min(4 v T, 2 v T) / 6 + A T^2 / 6]

    When that is empty (``|v| > A T``: the foot cannot stop in time) the interval collapses
    to its midpoint ``x + v T / 2``, the landing point of the least-acceleration cubic.
    """
    T = max(remaining, 0.0)
    vt = v * T
    half = max_acceleration * T * T / 6.0
    lo = max(4.0 * vt, 2.0 * vt) / 6.0 - half
    hi = min(4.0 * vt, 2.0 * vt) / 6.0 + half
    if lo > hi:
        lo = hi = 0.5 * vt
    return x + lo, x + hi


class SwingFoot:
    """Planar state of a swing foot moved by eq. (16), with a ``h sin^2(pi u)`` lift.

    Each cycle the foot moves along the cubic whose initial acceleration is (16), so that
    the sampled motion lands exactly on the (possibly moving) target with zero velocity.

    Args:
        height: apex h of the vertical profile [m].
        dt: control cycle [s].
    """

    __slots__ = ("height", "dt", "_state")

    def __init__(self, height: float, dt: float) -> None:
        self.height = height
        self.dt = dt
        self._state = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # x, y, yaw and their rates

    def start(self, pose: Pose2) -> None:
        """Lift-off from ``pose``, at rest."""
        self._state = (pose.x, pose.y, pose.yaw, 0.0, 0.0, 0.0)

    def state(self) -> tuple[Pose2, tuple[float, float, float]]:
        """The commanded planar pose and its rates (x, y [m/s], yaw [rad/s])."""
        x, y, yaw, vx, vy, vyaw = self._state
        return Pose2(x, y, yaw), (vx, vy, vyaw)

    def advance(self, target: Pose2, time_left: float, progress: float) -> tuple[Pose2, float, bool]:
        """Move one cycle towards ``target``, due in ``time_left`` [s].

        Args:
            target: landing pose.
            time_left: time to touchdown at the start of this cycle [s].
            progress: share of the swing done at the end of this cycle (clipped to [0, 1]).

        Returns:
            The pose and sole height after the cycle, and whether the foot lands in it.
        """
        x0, y0, yaw0, vx0, vy0, vyaw0 = self._state
        h = self.dt
        x, vx = min_acceleration_step(x0, vx0, target.x, time_left, h)
        y, vy = min_acceleration_step(y0, vy0, target.y, time_left, h)
        yaw, vyaw = min_acceleration_step(yaw0, vyaw0, yaw0 + wrap_angle(target.yaw - yaw0), time_left, h)
        self._state = (x, y, yaw, vx, vy, vyaw)
        touchdown = time_left <= h + 1e-9
        u = min(max(progress, 0.0), 1.0)
        z = 0.0 if touchdown else self.height * math.sin(math.pi * u) ** 2
        return Pose2(x, y, yaw), z, touchdown
