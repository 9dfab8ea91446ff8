"""The results folder: one long CSV of runs, plus per-suite records and per-run traces.

Layout of a results folder::

    results.csv            one row per finished run (see COLUMNS), appended and fsync'ed
    sessions.jsonl         one line per `workbench bench` invocation: command, environment
    suites/<suite>.json    what each suite expanded to (runs, axes, notes, report hints)
    traces/<run_id>.csv    decimated trace (suites that keep traces), TRACE_COLUMNS
    traces/<run_id>.json   footsteps and goals of that run
    traces/<run_id>.timing.json   per-stage timing percentiles (suites that keep them)

A row is written with one ``write`` call and flushed to disk before the next, so a killed
process loses at most the runs in flight; a partial last line (killed mid-write) is cut off
when the file is opened again. Runs are keyed by (suite, run_id): a key already present is
not run again.
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import os
import shutil
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from workbench.errors import ConfigError
from workbench.loop import TRACE_COLUMNS

RESULTS_NAME = "results.csv"
COLUMNS = (
    "run_id", "suite", "stack", "stabilizer", "profile", "plant", "ik", "robot", "scenario", "seed", "params",
    "outcome", "success", "reason",
    "fell", "fall_time_s", "fall_reason", "stall_time_s", "goal_reached", "time_to_reach_s", "steps",
    "goal_error_m", "goal_error_deg", "zmp_tracking_rms_m",
    "touchdown_cp_error_max_m", "touchdown_cp_error_rms_m", "touchdown_cp_outside_max_m",
    "target_delay_s", "zmp_delay_s", "push_phase", "push_time_to_touchdown_s",
    "change_phase", "change_time_to_touchdown_s",
    "sim_time_s", "duration_s", "wall_time_s", "real_time_factor",
    "cycle_median_us", "locomotion_median_us",
    "timing_us", "stats", "worker", "finished_at", "workbench_version",
)  # fmt: skip
JSON_COLUMNS = ("params", "timing_us", "stats")
BOOL_COLUMNS = ("success", "fell", "goal_reached")
INT_COLUMNS = ("seed", "steps", "push_phase", "change_phase")
TEXT_COLUMNS = (
    "run_id", "suite", "stack", "stabilizer", "profile", "plant", "ik", "robot", "scenario", "outcome",
    "reason", "fall_reason", "worker", "finished_at", "workbench_version",
)  # fmt: skip


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)
    if isinstance(value, float):
        return repr(value)
    return " ".join(str(value).split())  # one line


def _parse(column: str, text: str) -> Any:
    if column in TEXT_COLUMNS:
        return text
    if text == "":
        return None
    if column in JSON_COLUMNS:
        return json.loads(text)
    if column in BOOL_COLUMNS:
        return text == "1"
    if column in INT_COLUMNS:
        return int(text)
    return float(text)


def _cut_partial_line(path: Path) -> None:
    """Truncate a file that does not end with a newline back to its last complete line."""
    size = path.stat().st_size
    if size == 0:
        return
    with open(path, "rb+") as f:
        f.seek(size - 1)
        if f.read(1) == b"\n":
            return
        f.seek(0)
        data = f.read()
        f.truncate(data.rfind(b"\n") + 1)


class ResultsWriter:
    """Appends rows to ``results.csv``, one complete line per run, flushed and fsync'ed."""

    def __init__(self, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        self.path = folder / RESULTS_NAME
        compressed = folder / (RESULTS_NAME + ".gz")
        if not self.path.exists() and compressed.exists():
            # a published folder holds only the compressed file: continue it, not a new one
            # that would hide its rows from every reader (results_file prefers results.csv)
            with gzip.open(compressed, "rb") as source, open(self.path, "wb") as target:
                shutil.copyfileobj(source, target)
        if self.path.exists():
            _cut_partial_line(self.path)
            with open(self.path, newline="") as f:
                header = next(csv.reader(f), None)
            if header is not None and tuple(header) != COLUMNS:
                raise ConfigError(
                    f"{self.path}: written by another version (different columns); use another --out"
                )
        new = not self.path.exists() or self.path.stat().st_size == 0
        self._file = open(self.path, "a", newline="")
        if new:
            self._write_line(COLUMNS)

    def _write_line(self, cells: Iterable[str]) -> None:
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow(list(cells))
        self._file.write(buffer.getvalue())
        self._file.flush()
        os.fsync(self._file.fileno())

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one row (missing columns empty, unknown keys rejected)."""
        unknown = set(row) - set(COLUMNS)
        if unknown:
            raise ValueError(f"unknown result columns: {', '.join(sorted(unknown))}")
        self._write_line(_cell(row.get(column)) for column in COLUMNS)

    def close(self) -> None:
        """Close the file."""
        self._file.close()

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def results_file(folder: Path) -> Path | None:
    """``folder/results.csv``, else its compressed copy ``results.csv.gz`` (committed results), else None."""
    for name in (RESULTS_NAME, RESULTS_NAME + ".gz"):
        path = Path(folder) / name
        if path.exists():
            return path
    return None


def read_rows(folder: Path) -> list[dict[str, Any]]:
    """Every complete row of ``folder/results.csv`` (or ``.gz``), typed; a (suite, run_id) seen
    twice keeps its last row. A malformed line (a run killed while writing) is skipped."""
    path = results_file(folder)
    if path is None:
        return []
    rows: dict[tuple[str, str], dict[str, Any]] = {}
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt", newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            return []
        for cells in reader:
            if len(cells) != len(header):
                continue
            try:
                row = {column: _parse(column, text) for column, text in zip(header, cells, strict=False)}
            except (ValueError, json.JSONDecodeError):
                continue
            rows[(row["suite"], row["run_id"])] = row
    return list(rows.values())


def done_keys(folder: Path) -> set[tuple[str, str]]:
    """(suite, run_id) of every run already in the results file."""
    return {(row["suite"], row["run_id"]) for row in read_rows(folder)}


def count_lines(folder: Path) -> dict[tuple[str, str], int]:
    """How many times each (suite, run_id) appears in the results file (checks for duplicates)."""
    counts: dict[tuple[str, str], int] = {}
    path = Path(folder) / RESULTS_NAME
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        for row in reader:
            key = (row["suite"], row["run_id"])
            counts[key] = counts.get(key, 0) + 1
    return counts


def write_json(path: Path, data: Any) -> None:
    """Write JSON atomically (temporary file, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str) + "\n")
    os.replace(tmp, path)


def append_jsonl(path: Path, data: Mapping[str, Any]) -> None:
    """Append one JSON line."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as f:
        f.write(json.dumps(data, default=str, separators=(",", ":")) + "\n")


def trace_path(folder: Path, run_id: str, kind: str = "csv") -> Path:
    """``traces/<run_id>.csv``, ``.json`` or ``.timing.json``."""
    return Path(folder) / "traces" / f"{run_id}.{kind}"


def write_trace_files(
    folder: Path,
    run_id: str,
    trace: np.ndarray | None,
    sidecar: Mapping[str, Any] | None,
    timing: Mapping[str, Any] | None,
) -> None:
    """Write the kept per-run files of a run (before its row, so a row implies its files)."""
    if trace is not None:
        path = trace_path(folder, run_id, "csv")
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        np.savetxt(tmp, trace, delimiter=",", header=",".join(TRACE_COLUMNS), comments="", fmt="%.6g")
        os.replace(tmp, path)
    if sidecar is not None:
        write_json(trace_path(folder, run_id, "json"), sidecar)
    if timing is not None:
        write_json(trace_path(folder, run_id, "timing.json"), timing)


def read_trace_file(folder: Path, run_id: str) -> np.ndarray | None:
    """The kept trace of a run, or None."""
    path = trace_path(folder, run_id, "csv")
    if not path.exists():
        return None
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def read_json(path: Path) -> Any:
    """Read a JSON file, or None when it is missing."""
    return json.loads(Path(path).read_text()) if Path(path).exists() else None


def read_sessions(folder: Path) -> list[dict[str, Any]]:
    """The bench sessions recorded in ``folder/sessions.jsonl`` (a torn last line skipped)."""
    path = Path(folder) / "sessions.jsonl"
    sessions = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                sessions.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return sessions
