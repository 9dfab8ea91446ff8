"""The velocity and yaw references of the MPC, previewed from the goal over the horizon."""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from controllers.mpc.herdt.params import HerdtMpcParams
from controllers.types import Pose2, wrap_angle

# ---------------------------------------------------------------------------------------
# Velocity and yaw references


def saturate_body(
    vx: float, vy: float, yaw: float, fwd: float, back: float, lat: float
) -> tuple[float, float]:
    """Scale (vx, vy) down, keeping its direction, to the speed limits of the body frame ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    f, l = c * vx + s * vy, -s * vx + c * vy
    scale = 1.0
    limit = fwd if f > 0.0 else back
    if abs(f) > limit:
        scale = limit / abs(f)
    if abs(l) > lat:
        scale = min(scale, lat / abs(l))
    return vx * scale, vy * scale


@dataclass(frozen=True)
class Reference:
    """The previewed body path: velocity at each sample interval and yaw at each sample."""

    v: np.ndarray  # (N, 2) [m/s]
    yaw: np.ndarray  # (N + 1,) [rad], at t0 and the N samples
    times: np.ndarray  # (N + 1,) [s] from t0
    # ``yaw`` and ``times`` as floats, when known
    yaw_values: Sequence[float] | None = field(default=None, repr=False, compare=False)
    time_values: Sequence[float] | None = field(default=None, repr=False, compare=False)

    def yaw_at(self, t: Sequence[float]) -> list[float]:
        """The yaw [rad] at the times ``t`` [s] from t0: ``np.interp(t, times, yaw)`` (the same
        operations, so the same values), linear between the samples and held beyond them."""
        xp = self.times.tolist() if self.time_values is None else self.time_values
        fp = self.yaw.tolist() if self.yaw_values is None else self.yaw_values
        last = len(xp) - 1
        out = []
        for x in t:
            j = bisect.bisect_right(xp, x) - 1
            if j < 0:
                out.append(fp[0])
            elif j >= last:
                out.append(fp[last])
            elif xp[j] == x:
                out.append(fp[j])
            else:
                slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
                out.append(slope * (x - xp[j]) + fp[j])
        return out


@lru_cache(maxsize=512)
def _preview_grid(
    intervals: tuple[float, ...], position_gain: float, yaw_gain: float
) -> tuple[tuple[float, ...], tuple[float, ...], np.ndarray, tuple[float, ...]]:
    """Per interval the decays ``1 - exp(-k d)`` of the position and yaw laws; the sample times,
    as an array and as floats (cached)."""
    decays = tuple(1.0 - math.exp(-position_gain * d) for d in intervals)
    turns = tuple(1.0 - math.exp(-yaw_gain * d) for d in intervals)
    times = [0.0]
    for d in intervals:
        times.append(times[-1] + d)
    array = np.array(times)
    array.flags.writeable = False
    return decays, turns, array, tuple(times)


def preview_reference(body: Pose2, goal: Pose2, intervals: tuple[float, ...], p: HerdtMpcParams) -> Reference:
    """The saturated goal law previewed over the sample intervals (module docstring).

    A recursion over the intervals (each one's velocity depends on where the previous ones
    led and on the previewed yaw, through the saturation), in plain floats with
    :func:`saturate_body` inlined (the same operations, so the same values); what depends
    on the grid only is cached.
    """
    decays, turns, times, time_values = _preview_grid(intervals, p.position_gain, p.yaw_gain)
    fwd, back, lat = p.max_forward_speed, p.max_backward_speed, p.max_lateral_speed
    x, y, yaw = body.x, body.y, body.yaw
    gx, gy = goal.x, goal.y
    goal_yaw = yaw + wrap_angle(goal.yaw - yaw)
    w_max = p.max_turn_rate
    cos, sin = math.cos, math.sin
    v = []
    yaws = [yaw]
    for d, decay, turn in zip(intervals, decays, turns, strict=True):
        vx, vy = (gx - x) * decay / d, (gy - y) * decay / d
        c, s = cos(yaw), sin(yaw)
        f, l = c * vx + s * vy, -s * vx + c * vy
        f_abs, l_abs = abs(f), abs(l)
        limit = fwd if f > 0.0 else back
        scale = limit / f_abs if f_abs > limit else 1.0
        if l_abs > lat and lat / l_abs < scale:
            scale = lat / l_abs
        if scale != 1.0:
            vx, vy = vx * scale, vy * scale
        w = (goal_yaw - yaw) * turn / d
        if w > w_max:
            w = w_max
        elif w < -w_max:
            w = -w_max
        x, y, yaw = x + vx * d, y + vy * d, yaw + w * d
        v.append((vx, vy))
        yaws.append(yaw)
    return Reference(np.array(v), np.array(yaws), times, yaws, time_values)
