"""One run of a suite, as executed on a worker: configuration in, result row out.

:func:`execute_run` never raises for a failing run: an exception, a non-finite state
(diverged) or the wall-clock limit (timeout) becomes a failure row with its reason. It is a
module-level function of plain data, so that process pools and Dask workers can call it.
The wall-clock limit is checked about every simulated second through the loop's progress
hook, and, where the run executes in a process's main thread, also by ``SIGALRM``.
"""

from __future__ import annotations

import contextlib
import math
import os
import random
import signal
import socket
import threading
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from workbench import __version__
from workbench.config import RunConfig, build_config
from workbench.errors import ConfigError
from workbench.loop import RunResult, simulate
from workbench.metrics import first_non_finite, push_context, responsiveness, summarize, timing_percentiles
from workbench.suites.suite import RunSpec


class RunTimeoutError(Exception):
    """The run exceeded its wall-clock limit."""


@dataclass(frozen=True)
class RunOutput:
    """What a worker sends back: the row, and the per-run files the suite keeps."""

    row: dict[str, Any]
    trace: np.ndarray | None = None  # decimated
    sidecar: dict[str, Any] | None = None  # footsteps, goals
    timing: dict[str, Any] | None = None  # stage -> percentiles [us]


@contextlib.contextmanager
def _alarm(seconds: float) -> Iterator[None]:
    """Raise RunTimeout after ``seconds`` when running in a main thread, else do nothing."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "setitimer"):
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise RunTimeoutError(f"exceeded the wall-clock limit of {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, handler)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


def _base_row(spec: RunSpec, config: RunConfig | None) -> dict[str, Any]:
    return {
        "run_id": spec.run_id,
        "suite": spec.suite,
        "stack": spec.stack,
        "stabilizer": config.stabilizer.kind if config is not None else None,
        "profile": config.profile if config is not None else None,
        "plant": spec.plant,
        "ik": config.ik.kind if config is not None else spec.tables.get("ik", {}).get("kind"),
        "robot": spec.robot,
        "scenario": spec.scenario,
        "seed": spec.seed,
        "params": dict(spec.params),
        "duration_s": float(spec.tables["scenario"]["duration"]),
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "workbench_version": __version__,
    }


def _without_last_goal(config: RunConfig) -> RunConfig:
    scenario = config.scenario
    return replace(config, scenario=replace(scenario, goals=scenario.goals[:-1], stop_when_settled=0.0))


def _simulate(config: RunConfig, deadline: float, limit: float) -> RunResult:
    def progress(t: float) -> None:
        if time.monotonic() > deadline:
            raise RunTimeoutError(
                f"exceeded the wall-clock limit of {limit:g} s (at t = {t:.1f} s simulated)"
            )

    return simulate(config, progress=progress)


def _run(spec: RunSpec, config: RunConfig, deadline: float) -> RunOutput:
    options = spec.options
    result = _simulate(config, deadline, options.timeout)
    row: dict[str, Any] = {}
    bad = first_non_finite(result.trace)
    summary = summarize(result, config)
    if bad is not None:
        row.update(outcome="diverged", reason=f"non-finite {bad[1]} at t = {bad[0]:.3f} s")
    else:
        row.update(outcome=summary["outcome"], reason=summary["outcome_reason"])
    timing = summary["timing_us"]
    row.update(
        fell=summary["fell"],
        fall_time_s=summary["fall_time_s"],
        fall_reason=summary["fall_reason"],
        stall_time_s=summary["stall_time_s"],
        goal_reached=summary["goal_reached"],
        time_to_reach_s=summary["time_to_reach_s"],
        steps=summary["steps"],
        goal_error_m=summary["goal_error_m"],
        goal_error_deg=summary["goal_error_deg"],
        zmp_tracking_rms_m=summary["zmp_tracking_rms_m"],
        touchdown_cp_error_max_m=summary["touchdown_cp_error_max_m"],
        touchdown_cp_error_rms_m=summary["touchdown_cp_error_rms_m"],
        touchdown_cp_outside_max_m=summary["touchdown_cp_outside_max_m"],
        sim_time_s=summary["sim_time_s"],
        wall_time_s=summary["wall_time_s"],
        real_time_factor=summary["real_time_factor"],
        cycle_median_us=timing["cycle"]["median"],
        locomotion_median_us=timing["locomotion"]["median"],
        timing_us=timing,
        stats=summary["stats"],
    )
    if "responsiveness" in options.metrics and len(config.scenario.goals) >= 2:
        reference = _simulate(_without_last_goal(config), deadline, options.timeout)
        delays = responsiveness(result.trace, config.scenario.last_goal.t, reference.trace)
        row.update(target_delay_s=delays["target_delay_s"], zmp_delay_s=delays["zmp_delay_s"])
    if "push" in options.metrics and config.scenario.pushes:
        row.update(push_context(result.trace, config.scenario.pushes[0].t))
    if len(config.scenario.goals) >= 2:
        context = push_context(result.trace, config.scenario.last_goal.t)
        row.update(
            change_phase=context["push_phase"], change_time_to_touchdown_s=context["push_time_to_touchdown_s"]
        )
    output = RunOutput(row)
    if options.keep_trace:
        step = max(1, int(round(options.trace_period / config.dt)))
        keep = result.trace[::step]
        if result.trace.shape[0] and (result.trace.shape[0] - 1) % step:
            keep = np.vstack([keep, result.trace[-1:]])
        sidecar = {
            "footsteps": summary["footsteps"],
            "goals": [
                {"t": g.t, "x": g.pose.x, "y": g.pose.y, "yaw_deg": math.degrees(g.pose.yaw)}
                for g in config.scenario.goals
            ],
            "summary": {k: v for k, v in summary.items() if k not in ("footsteps", "stats")},
        }
        output = replace(output, trace=keep, sidecar=sidecar)
    if options.timing_samples:
        percentiles = {name: timing_percentiles(ns) for name, ns in result.timings_ns.items()}
        output = replace(output, timing={"cycles": int(result.trace.shape[0]), "percentiles_us": percentiles})
    return output


def execute_run(spec: RunSpec) -> RunOutput:
    """Run ``spec`` and return its row; failures (exception, divergence, timeout) are rows too."""
    started = time.monotonic()
    deadline = started + spec.options.timeout
    config: RunConfig | None = None
    np.random.seed(spec.seed)
    random.seed(spec.seed)
    try:
        with _alarm(spec.options.timeout):
            config = build_config(spec.tables, source=spec.suite)
            output = _run(spec, config, deadline)
        row = {**_base_row(spec, config), **output.row}
    except RunTimeoutError as exc:
        row = {**_base_row(spec, config), "outcome": "timeout", "reason": str(exc)}
        output = RunOutput(row)
    except ConfigError as exc:  # refused by a stage (a cross-field check): the one-line message
        row = {**_base_row(spec, config), "outcome": "invalid", "reason": str(exc)}
        output = RunOutput(row)
    except Exception as exc:  # a failing run is a row, never a crash of the suite
        frame = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        where = f" ({os.path.basename(frame.filename)}:{frame.lineno})" if frame else ""
        row = {**_base_row(spec, config), "outcome": "error", "reason": f"{type(exc).__name__}: {exc}{where}"}
        output = RunOutput(row)
    row["success"] = _success(row.get("outcome"), spec.options.success)
    if row.get("wall_time_s") is None or row["outcome"] in ("timeout", "error", "invalid"):
        row["wall_time_s"] = round(time.monotonic() - started, 4)
    row["finished_at"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    return replace(output, row=row)


def _success(outcome: str | None, criterion: str) -> bool:
    if criterion == "survived":
        return outcome in ("reached", "walked")
    return outcome == "reached"


FAILED_OUTCOMES = ("error", "invalid", "timeout", "diverged")


def failure_row(spec: RunSpec, outcome: str, reason: str) -> dict[str, Any]:
    """A failure row written by the runner itself (e.g. the worker process died)."""
    return {
        **_base_row(spec, None),
        "worker": "",
        "outcome": outcome,
        "reason": reason,
        "success": False,
        "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
