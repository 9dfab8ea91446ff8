"""Reading a results folder into what the report needs: rows by suite, suite records, sessions."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from workbench.errors import ConfigError
from workbench.suites.results import RESULTS_NAME, read_json, read_rows, read_sessions, results_file


@dataclass(frozen=True)
class SuiteData:
    """The rows of one suite and what its record says (planned runs, axes, report hints)."""

    name: str
    record: dict[str, Any]  # suites/<name>.json, {} when missing
    rows: tuple[dict[str, Any], ...]
    superseded: int = 0  # older rows of the same logical run (ids changed with the code's defaults)

    @property
    def report(self) -> dict[str, Any]:
        """The suite file's ``[report]`` table."""
        return self.record.get("report", {})

    @property
    def planned(self) -> int | None:
        """Runs the suite expanded to (last invocation), when known."""
        return self.record.get("runs")

    def pairs(self) -> list[tuple[str, str]]:
        """(stack, plant) pairs in first-seen order."""
        return list(dict.fromkeys((r["stack"], r["plant"]) for r in self.rows))


@dataclass(frozen=True)
class ResultsData:
    """Everything in a results folder."""

    folder: Path
    suites: tuple[SuiteData, ...]
    sessions: tuple[dict[str, Any], ...]

    @property
    def environment(self) -> dict[str, Any] | None:
        """The environment recorded by the last bench invocation."""
        return self.sessions[-1].get("environment") if self.sessions else None


def logical_key(row: dict[str, Any]) -> tuple:
    """What a run is to a reader: suite, stack, plant, robot, scenario, grid levels, seed."""
    params = json.dumps(row.get("params") or {}, sort_keys=True)
    return (row["suite"], row["stack"], row["plant"], row["robot"], row["scenario"], params, row["seed"])


def latest_per_run(rows: list[dict[str, Any]]) -> tuple[list[dict[str, Any]], int]:
    """The last row of each logical run, and how many older rows it supersedes.

    A run's id hashes every parameter, defaults included, so a change of a stage's defaults
    in the code gives the same logical run a new id; the report keeps the latest row."""
    latest: dict[tuple, dict[str, Any]] = {}
    for row in rows:
        latest[logical_key(row)] = row
    return list(latest.values()), len(rows) - len(latest)


def label_iks(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows of a suite run with several IK stages, their stack labelled ``stack + ik``.

    The report's tables compare rows by stack and plant; a suite sweeping ``ik.kind`` (e.g.
    ``ik-timing``) then compares the IK stages behind one stack. Unchanged when every stack
    and plant has one IK (each plant its own default, e.g. ``placo`` and ``none``).
    """
    iks: dict[tuple, set] = {}
    for r in rows:
        iks.setdefault((r["stack"], r["plant"]), set()).add(r.get("ik"))
    if all(len(kinds) <= 1 for kinds in iks.values()):
        return rows
    return [{**r, "stack": f"{r['stack']} + {r.get('ik')}"} for r in rows]


def load_results(folder: Path) -> ResultsData:
    """Read ``folder`` (a results folder written by ``workbench bench``).

    Raises:
        ConfigError: the folder has no results file.
    """
    folder = Path(folder)
    if results_file(folder) is None:
        raise ConfigError(f"{folder}: no {RESULTS_NAME} here (a folder written by `workbench bench --out`)")
    rows = read_rows(folder)
    names = list(dict.fromkeys(r["suite"] for r in rows))
    suites = []
    for name in names:
        record = read_json(folder / "suites" / f"{name}.json") or {}
        suite_rows, superseded = latest_per_run([r for r in rows if r["suite"] == name])
        suites.append(SuiteData(name, record, tuple(label_iks(suite_rows)), superseded))
    return ResultsData(folder, tuple(suites), tuple(read_sessions(folder)))
