"""Figures computed from a run: timing statistics, goal errors, ZMP tracking."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from controllers import compiled
from controllers.types import Pose2, wrap_angle
from workbench.loop import REACH_TOLERANCE_DEG, REACH_TOLERANCE_M, TRACE_COLUMNS, RunResult

COL = {name: i for i, name in enumerate(TRACE_COLUMNS)}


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
        trace[:, COL["zmp_des_x"]] - trace[:, COL["zmp_x"]],
        trace[:, COL["zmp_des_y"]] - trace[:, COL["zmp_y"]],
    )
    d = d[np.isfinite(d)]
    return float(np.sqrt(np.mean(d * d))) if d.size else math.nan


OUTCOMES = ("reached", "walked", "stalled", "fell")
"""Outcomes of a run: the goal reached; still making progress when the time ran out; no
progress (:mod:`workbench.loop`'s stall watchdog); a fall (the plant's criterion)."""


def run_outcome(result: RunResult, reached: bool) -> tuple[str, str]:
    """The outcome of a run and its reason (empty for reached and walked)."""
    if result.fell:
        return "fell", result.fall_reason
    if result.stalled:
        return "stalled", result.stall_reason
    return ("reached" if reached else "walked"), ""


def summarize(result: RunResult, config: Any) -> dict[str, Any]:
    """The ``summary.json`` content of a run."""
    scenario = config.scenario
    last = scenario.last_goal
    err_m, err_deg = body_error(result.final_body, last.pose)
    reach = None if result.fell or result.stalled else time_to_reach(result.trace, last.pose, last.t)
    reached = bool(
        not result.fell
        and not result.stalled
        and err_m <= REACH_TOLERANCE_M
        and err_deg <= REACH_TOLERANCE_DEG
    )
    outcome, reason = run_outcome(result, reached)
    stages = {name: timing_stats(ns) for name, ns in result.timings_ns.items()}
    if "footstep" in result.timings_ns and "com" in result.timings_ns:
        both = result.timings_ns["footstep"] + result.timings_ns["com"]
        stages["footstep+com"] = timing_stats(both)
    cp = np.array([f["cp_error_m"] for f in result.footsteps], dtype=float)
    outside = np.array([f["cp_outside_m"] for f in result.footsteps], dtype=float)
    return {
        "outcome": outcome,
        "outcome_reason": reason,
        "locomotion": config.locomotion_kind,
        "stabilizer": config.stabilizer.kind,
        "profile": config.profile,
        "control_cycle": compiled.STATE,  # compiled (workbench compile) or from the sources
        "plant": config.plant.kind,
        "ik": config.ik.kind,
        "robot": config.robot.name,
        "scenario": scenario.name,
        "fell": bool(result.fell),
        "fall_time_s": result.fall_time_s,
        "fall_reason": result.fall_reason,
        "goal_error_m": round(err_m, 6),
        "goal_error_deg": round(err_deg, 4),
        "goal_reached": reached,
        "stalled": bool(result.stalled),
        "stall_time_s": result.stall_time_s,
        "stall_reason": result.stall_reason,
        "time_to_reach_s": None if reach is None else round(reach, 4),
        "steps": len(result.footsteps),
        "footsteps": result.footsteps,
        "zmp_tracking_rms_m": round(zmp_tracking_rms(result.trace), 6),
        # the capture point at touchdown: distance to the landed sole's centre, and outside both soles
        "touchdown_cp_error_max_m": round(float(cp.max()), 6) if cp.size else None,
        "touchdown_cp_error_rms_m": round(float(np.sqrt(np.mean(cp * cp))), 6) if cp.size else None,
        "touchdown_cp_outside_max_m": round(float(outside.max()), 6) if outside.size else None,
        "timing_us": stages,
        "sim_time_s": round(result.sim_time_s, 6),
        "wall_time_s": round(result.wall_time_s, 4),
        "real_time_factor": round(result.sim_time_s / result.wall_time_s, 2)
        if result.wall_time_s > 0
        else None,
        "stats": result.stats,
    }


# --- suite metrics: divergence, reaction to a goal change, push context, timing percentiles ---

REACTION_TOLERANCE_M = 1e-6  # [m] a footstep target or ZMP command "reacted" beyond this change
REACTION_TOLERANCE_RAD = 1e-6  # [rad] same, for the target yaw
FINITE_COLUMNS = ("com_x", "com_y", "com_vx", "com_vy", "zmp_des_x", "zmp_des_y")


def first_non_finite(trace: np.ndarray) -> tuple[float, str] | None:
    """Time and column of the first NaN or infinity in the COM state or ZMP command, if any."""
    if trace.size == 0:
        return None
    cols = [COL[name] for name in FINITE_COLUMNS]
    bad = ~np.isfinite(trace[:, cols])
    rows = np.flatnonzero(bad.any(axis=1))
    if rows.size == 0:
        return None
    k = int(rows[0])
    return float(trace[k, COL["t"]]), FINITE_COLUMNS[int(np.flatnonzero(bad[k])[0])]


def _differs(a: np.ndarray, b: np.ndarray, tol: float, angle: bool = False) -> np.ndarray:
    d = np.angle(np.exp(1j * (a - b))) if angle else a - b
    return (np.isnan(a) != np.isnan(b)) | (np.abs(np.nan_to_num(d)) > tol)


def _reference_rows(trace: np.ndarray, reference: np.ndarray | None, k0: int) -> np.ndarray:
    """Rows to compare ``trace[k0:]`` with: the reference run's, or the row before ``k0`` held."""
    n = trace.shape[0] - k0
    if reference is None:
        return np.repeat(trace[max(k0 - 1, 0)][None, :], n, axis=0)
    ref = reference[k0 : k0 + n]
    if ref.shape[0] < n:  # the reference run ended (fell) earlier: compare over the common part
        pad = np.full((n - ref.shape[0], trace.shape[1]), np.nan)
        ref = np.vstack([ref, pad])
    return ref


def goal_change_index(trace: np.ndarray, t_change: float, reference: np.ndarray | None = None) -> int | None:
    """First cycle whose goal differs from the reference run's (or, without one, that starts
    at or after ``t_change``): the cycle in which the controller first sees the new goal."""
    if trace.size == 0:
        return None
    if reference is not None:
        n = min(trace.shape[0], reference.shape[0])
        cols = [COL["goal_x"], COL["goal_y"], COL["goal_yaw"]]
        changed = np.flatnonzero(np.any(trace[:n, cols] != reference[:n, cols], axis=1))
        if changed.size:
            return int(changed[0])
    ks = np.flatnonzero(trace[:, COL["t"]] >= t_change - 1e-9)
    return int(ks[0]) if ks.size else None


def reaction_delay(
    trace: np.ndarray, t_change: float, columns: tuple[str, ...], reference: np.ndarray | None = None
) -> float | None:
    """Delay [s] from the goal change until any of ``columns`` first leaves its reference value.

    The reference is the same run without the goal change (``reference``, compared cycle by
    cycle), or, without one, the columns' values in the cycle before the change. The delay
    is measured from the first cycle that sees the new goal, so 0.0 means "reacted in the
    same cycle". Columns ending in ``yaw`` are compared as angles. None: no reaction until
    the end of the run.
    """
    k0 = goal_change_index(trace, t_change, reference)
    if k0 is None:
        return None
    ref = _reference_rows(trace, reference, k0)
    moved = np.zeros(trace.shape[0] - k0, dtype=bool)
    for name in columns:
        angle = name.endswith("yaw")
        tol = REACTION_TOLERANCE_RAD if angle else REACTION_TOLERANCE_M
        moved |= _differs(trace[k0:, COL[name]], ref[:, COL[name]], tol, angle)
    hits = np.flatnonzero(moved)
    if hits.size == 0:
        return None
    return round(float(trace[k0 + hits[0], COL["t"]] - trace[k0, COL["t"]]), 6)


def responsiveness(trace: np.ndarray, t_change: float, reference: np.ndarray | None = None) -> dict[str, Any]:
    """Reaction delays [s] of the footstep target and of the ZMP command to a goal change."""
    dt = float(trace[1, COL["t"]] - trace[0, COL["t"]]) if trace.shape[0] > 1 else math.nan
    target = reaction_delay(trace, t_change, ("target_x", "target_y", "target_yaw"), reference)
    zmp = reaction_delay(trace, t_change, ("zmp_des_x", "zmp_des_y"), reference)
    return {
        "target_delay_s": target,
        "zmp_delay_s": zmp,
        "target_delay_cycles": None if target is None else int(round(target / dt)),
        "zmp_delay_cycles": None if zmp is None else int(round(zmp / dt)),
        "reference": "run without the change" if reference is not None else "values before the change",
    }


def push_context(trace: np.ndarray, t_push: float) -> dict[str, Any]:
    """Support phase and time left before touchdown in the cycle a push starts."""
    ks = np.flatnonzero(trace[:, COL["t"]] >= t_push - 1e-9) if trace.size else np.array([])
    if ks.size == 0:
        return {"push_phase": None, "push_time_to_touchdown_s": None}
    row = trace[int(ks[0])]
    ttd = float(row[COL["time_to_touchdown"]])
    return {
        "push_phase": int(row[COL["phase"]]),
        "push_time_to_touchdown_s": None if math.isnan(ttd) else round(ttd, 6),
    }


def timing_percentiles(ns: np.ndarray, points: int = 101) -> list[float]:
    """Per-cycle durations [us] at ``points`` evenly spaced percentiles (0 to 100)."""
    if ns.size == 0:
        return []
    return [round(float(v), 3) for v in np.percentile(ns.astype(float) / 1e3, np.linspace(0, 100, points))]
