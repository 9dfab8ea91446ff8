"""Writing a run's results: summary.json, trace.csv and plots."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from workbench.config import RunConfig
from workbench.loop import TRACE_COLUMNS, RunResult


def fresh_run_dir(root: Path, name: str) -> Path:
    """A new folder ``root/<date-time>-<name>[-n]``."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = root / f"{stamp}-{name}"
    path, n = base, 1
    while path.exists():
        n += 1
        path = Path(f"{base}-{n}")
    path.mkdir(parents=True)
    return path


def write_trace(path: Path, trace: np.ndarray) -> None:
    """Trace as CSV with a header row."""
    np.savetxt(path, trace, delimiter=",", header=",".join(TRACE_COLUMNS), comments="", fmt="%.6g")


def read_trace(path: Path) -> np.ndarray:
    """Read a trace written by :func:`write_trace`."""
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def write_run(
    out: Path, config: RunConfig, result: RunResult, summary: dict[str, Any], plots: bool = True
) -> dict[str, Path]:
    """Write everything of one run into ``out``; returns the files written."""
    out.mkdir(parents=True, exist_ok=True)
    files = {"summary": out / "summary.json", "trace": out / "trace.csv"}
    record = {**summary, "config": config.to_dict()}
    files["summary"].write_text(json.dumps(record, indent=2, default=str) + "\n")
    write_trace(files["trace"], result.trace)
    if plots:
        from workbench.report.plots import plot_xy, plot_zmp

        goals = list(config.scenario.goals)
        files["xy"] = plot_xy(result.trace, summary, goals, config.robot.sole, out / "xy.png")
        files["zmp"] = plot_zmp(result.trace, summary, out / "zmp.png")
    return files
