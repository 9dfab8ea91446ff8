"""A run of a results folder rebuilt: its suite expanded again as its last bench session did.

A results folder (``workbench bench --out``) records, per suite, the suite file it came from
(``suites/<name>.json``) and, per bench session, the command line (``sessions.jsonl``). The
suite file and the ``--set`` overrides of the suite's last session give back every run's
configuration, so a row of ``results.csv`` can be simulated again: for its animation in a
report, or as a single ``workbench run --results DIR --run-id ID`` with its trace and plots.
A run whose id the suite no longer expands to (the suite file, or a default of the code,
changed since the bench) cannot be rebuilt, and says so.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from workbench.errors import ConfigError
from workbench.paths import benchmarks_dir
from workbench.suites.results import RESULTS_NAME, read_json, read_rows, read_sessions, results_file
from workbench.suites.suite import RunSpec, expand, load_suite


def recorded_overrides(command: Sequence[str]) -> list[str]:
    """The ``--set`` values of a recorded command line."""
    out = []
    for i, word in enumerate(command):
        if word == "--set" and i + 1 < len(command):
            out.append(command[i + 1])
        elif word.startswith("--set="):
            out.append(word.removeprefix("--set="))
    return out


def suite_file(record: Mapping[str, Any], name: str) -> Path:
    """The suite file a record came from: its recorded path, else a bundled one of that name."""
    source = Path(str(record.get("source", "")))
    for path in (source, benchmarks_dir() / "suites" / "published" / source.name,
                 benchmarks_dir() / "suites" / f"{name}.toml"):  # fmt: skip
        if path.is_file():
            return path
    raise ConfigError(f"suite {name}: its suite file {source} is not here, nor a bundled {name}.toml")


def expand_recorded(
    record: Mapping[str, Any], name: str, sessions: Sequence[Mapping[str, Any]]
) -> dict[str, RunSpec]:
    """The runs of suite ``name`` by id, expanded with the overrides of its last session in ``sessions``."""
    mine = [s for s in sessions if s.get("suite") == name]
    overrides = recorded_overrides(mine[-1].get("command", [])) if mine else []
    expansion = expand(load_suite(suite_file(record, name), overrides), overrides)
    return {spec.run_id: spec for spec in expansion.runs}


def find_run(folder: Path, run_id: str) -> tuple[RunSpec, dict[str, Any]]:
    """The run of ``folder`` whose id is or starts with ``run_id``, and its latest results row.

    Raises:
        ConfigError: no results file, no run or several runs with that id, or a run the suite
            no longer expands to.
    """
    folder = Path(folder)
    if results_file(folder) is None:
        raise ConfigError(f"{folder}: no {RESULTS_NAME} here (a folder written by `workbench bench --out`)")
    if not run_id:
        raise ConfigError("--run-id: empty (a run id is the first column of results.csv)")
    rows = read_rows(folder)
    matches = sorted({r["run_id"] for r in rows if str(r["run_id"]).startswith(run_id)})
    if not matches:
        raise ConfigError(
            f"run id {run_id!r}: no run of {folder} has it ({len(rows)} rows; the ids are the first "
            f"column of {RESULTS_NAME})"
        )
    if len(matches) > 1:
        shown = ", ".join(matches[:4]) + (", ..." if len(matches) > 4 else "")
        raise ConfigError(f"run id {run_id!r}: {len(matches)} runs of {folder} start with it ({shown})")
    rid = matches[0]
    row = [r for r in rows if r["run_id"] == rid][-1]
    name = row["suite"]
    record = read_json(folder / "suites" / f"{name}.json") or {}
    specs = expand_recorded(record, name, read_sessions(folder))
    if rid not in specs:
        raise ConfigError(
            f"run {rid} of suite {name}: {suite_file(record, name)} no longer expands to it (the suite "
            "or a default of the code changed since the bench)"
        )
    return specs[rid], row
