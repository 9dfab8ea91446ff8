"""Figures computed from a run: timing statistics, goal errors, ZMP tracking."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from controllers.types import Pose2, wrap_angle
from workbench.loop import TRACE_COLUMNS, RunResult

COL = {name: i for i, name in enumerate(TRACE_COLUMNS)}
REACH_TOLERANCE_M = 0.02  # [m] the body is "at the goal" within this distance
REACH_TOLERANCE_DEG = 3.0  # [deg] and this yaw error


def timing_stats(ns: np.ndarray) -> dict[str, float]:
    """Median, p99 and max of per-cycle durations, in microseconds."""
    if ns.size == 0:
        return {"median": math.nan, "p99": math.nan, "max": math.nan}
    us = ns.astype(float) / 1e3
    return {
        "median": round(float(np.median(us)), 3),
        "p99": round(float(np.percentile(us, 99)), 3),
        "max": round(float(us.max()), 3),
    }


def body_error(body: Pose2, goal: Pose2) -> tuple[float, float]:
    """Distance [m] and absolute yaw error [deg] of the body configuration to the goal."""
    return math.hypot(body.x - goal.x, body.y - goal.y), abs(math.degrees(wrap_angle(body.yaw - goal.yaw)))


def time_to_reach(trace: np.ndarray, goal: Pose2, since: float) -> float | None:
    """Time after ``since`` from which the mid-feet frame stays within the reach tolerance."""
    if trace.size == 0:
        return None
    t = trace[:, COL["t"]]
    mx = 0.5 * (trace[:, COL["left_x"]] + trace[:, COL["right_x"]])
    my = 0.5 * (trace[:, COL["left_y"]] + trace[:, COL["right_y"]])
    dl = trace[:, COL["left_yaw"]]
    dr = trace[:, COL["right_yaw"]]
    myaw = dr + 0.5 * np.angle(np.exp(1j * (dl - dr)))
    yaw_err = np.degrees(np.abs(np.angle(np.exp(1j * (myaw - goal.yaw)))))
    ok = (np.hypot(mx - goal.x, my - goal.y) <= REACH_TOLERANCE_M) & (yaw_err <= REACH_TOLERANCE_DEG)
    ok &= trace[:, COL["phase"]] == 0
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    first = 0 if bad.size == 0 else int(bad[-1]) + 1
    return max(0.0, float(t[first]) - since)


def zmp_tracking_rms(trace: np.ndarray) -> float:
    """RMS distance between desired and applied/measured ZMP [m]."""
    if trace.size == 0:
        return math.nan
    d = np.hypot(
        trace[:, COL["zmp_des_x"]] - trace[:, COL["zmp_x"]], trace[:, COL["zmp_des_y"]] - trace[:, COL["zmp_y"]]
    )
    d = d[np.isfinite(d)]
    return float(np.sqrt(np.mean(d * d))) if d.size else math.nan


def summarize(result: RunResult, config: Any) -> dict[str, Any]:
    """The ``summary.json`` content of a run."""
    scenario = config.scenario
    last = scenario.last_goal
    err_m, err_deg = body_error(result.final_body, last.pose)
    reach = None if result.fell else time_to_reach(result.trace, last.pose, last.t)
    stages = {name: timing_stats(ns) for name, ns in result.timings_ns.items()}
    if "footstep" in result.timings_ns and "com" in result.timings_ns:
        both = result.timings_ns["footstep"] + result.timings_ns["com"]
        stages["footstep+com"] = timing_stats(both)
    return {
        "locomotion": config.locomotion_kind,
        "plant": config.plant.kind,
        "ik": config.ik.kind,
        "robot": config.robot.name,
        "scenario": scenario.name,
        "fell": bool(result.fell),
        "fall_time_s": result.fall_time_s,
        "fall_reason": result.fall_reason,
        "goal_error_m": round(err_m, 6),
        "goal_error_deg": round(err_deg, 4),
        "goal_reached": bool(
            not result.fell and err_m <= REACH_TOLERANCE_M and err_deg <= REACH_TOLERANCE_DEG
        ),
        "time_to_reach_s": None if reach is None else round(reach, 4),
        "steps": len(result.footsteps),
        "footsteps": result.footsteps,
        "zmp_tracking_rms_m": round(zmp_tracking_rms(result.trace), 6),
        "timing_us": stages,
        "sim_time_s": round(result.sim_time_s, 6),
        "wall_time_s": round(result.wall_time_s, 4),
        "real_time_factor": round(result.sim_time_s / result.wall_time_s, 2) if result.wall_time_s > 0 else None,
        "stats": result.stats,
    }
