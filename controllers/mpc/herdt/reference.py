"""The velocity and yaw references of the MPC, previewed from the goal over the horizon."""

from __future__ import annotations

import math
from dataclasses import dataclass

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


def preview_reference(body: Pose2, goal: Pose2, intervals: tuple[float, ...], p: HerdtMpcParams) -> Reference:
    """The saturated goal law previewed over the sample intervals (module docstring)."""
    n = len(intervals)
    v = np.zeros((n, 2))
    yaws = np.zeros(n + 1)
    times = np.zeros(n + 1)
    x, y, yaw = body.x, body.y, body.yaw
    yaws[0] = yaw
    goal_yaw = yaw + wrap_angle(goal.yaw - yaw)
    w_max = p.max_turn_rate
    t = 0.0
    for j, d in enumerate(intervals):
        decay = 1.0 - math.exp(-p.position_gain * d)
        vx, vy = (goal.x - x) * decay / d, (goal.y - y) * decay / d
        vx, vy = saturate_body(vx, vy, yaw, p.max_forward_speed, p.max_backward_speed, p.max_lateral_speed)
        w = (goal_yaw - yaw) * (1.0 - math.exp(-p.yaw_gain * d)) / d
        w = max(-w_max, min(w_max, w))
        x, y, yaw = x + vx * d, y + vy * d, yaw + w * d
        t += d
        v[j] = (vx, vy)
        yaws[j + 1] = yaw
        times[j + 1] = t
    return Reference(v, yaws, times)
