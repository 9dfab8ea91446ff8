"""Executing a suite: skip the runs already done, keep a few in flight, write rows as they end.

The same loop serves every :class:`~workbench.suites.executors.Backend` (in-process, local
processes, Dask). Each finished run's kept files, then its row, are written by this process
as soon as the run ends, so an interrupted bench loses at most the runs in flight, and the
next invocation of the same command runs only what is missing.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import time
from collections.abc import Callable, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from workbench.suites.environment import environment
from workbench.suites.executors import Backend
from workbench.suites.results import (
    ResultsWriter,
    append_jsonl,
    done_keys,
    read_json,
    write_json,
    write_trace_files,
)
from workbench.suites.suite import Expansion, RunSpec, suite_record
from workbench.suites.worker import FAILED_OUTCOMES, RunOutput, execute_run, failure_row

MAX_ATTEMPTS = 2  # a run in flight when a worker process dies is tried once more


@dataclass
class Progress:
    """Counts of a bench invocation, updated after every run."""

    planned: int  # runs in the suite
    skipped: int  # already in the results file
    to_run: int
    done: int = 0
    failed: int = 0  # error, timeout, diverged
    started: float = field(default_factory=time.monotonic)

    @property
    def left(self) -> int:
        """Runs not finished yet."""
        return self.to_run - self.done

    @property
    def elapsed(self) -> float:
        """Wall-clock time since the start [s]."""
        return time.monotonic() - self.started


@dataclass(frozen=True)
class BenchResult:
    """What a bench invocation did."""

    progress: Progress
    rows: tuple[dict[str, Any], ...]  # the rows written by this invocation
    results_dir: Path


def pending_runs(expansion: Expansion, out: Path) -> tuple[list[RunSpec], int]:
    """Runs of the expansion not yet in ``out``'s results file, and how many are."""
    done = done_keys(out)
    todo = [r for r in expansion.runs if (r.suite, r.run_id) not in done]
    return todo, len(expansion.runs) - len(todo)


def _store(out: Path, writer: ResultsWriter, output: RunOutput) -> None:
    write_trace_files(out, output.row["run_id"], output.trace, output.sidecar, output.timing)
    writer.append(output.row)


def run_suite(
    expansion: Expansion,
    out: Path,
    backend: Backend,
    on_start: Callable[[Progress], None] | None = None,
    on_row: Callable[[Progress, dict[str, Any]], None] | None = None,
    command: Sequence[str] = (),
    run: Callable[[RunSpec], RunOutput] = execute_run,
) -> BenchResult:
    """Run every run of ``expansion`` missing from ``out`` on ``backend``.

    Args:
        expansion: the suite's runs.
        out: results folder (created when missing).
        backend: where the runs execute.
        on_start: called once with the counts before the first run.
        on_row: called after each row is written, with the counts and the row.
        command: the command line, for ``sessions.jsonl``.
        run: the function executing one run (module-level, picklable).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    todo, skipped = pending_runs(expansion, out)
    record_path = out / "suites" / f"{expansion.suite.name}.json"
    record = suite_record(expansion)
    earlier = read_json(record_path)
    if earlier:  # the same suite run with other overrides: the planned runs are the union
        record["run_ids"] = list(dict.fromkeys([*earlier.get("run_ids", []), *record["run_ids"]]))
        record["runs"] = len(record["run_ids"])
        for key in ("stacks", "plants", "scenarios"):
            record[key] = list(dict.fromkeys([*earlier.get(key, []), *record[key]]))
    write_json(record_path, record)
    append_jsonl(
        out / "sessions.jsonl",
        {
            "suite": expansion.suite.name,
            "command": list(command),
            "backend": backend.description,
            "runs": len(expansion.runs),
            "skipped": skipped,
            "environment": environment(),
        },
    )
    progress = Progress(planned=len(expansion.runs), skipped=skipped, to_run=len(todo))
    if on_start is not None:
        on_start(progress)
    queue = collections.deque((spec, 1) for spec in todo)
    inflight: dict[cf.Future, tuple[RunSpec, int]] = {}
    written: list[dict[str, Any]] = []
    with ResultsWriter(out) as writer:
        while queue or inflight:
            while queue and len(inflight) < backend.capacity:
                spec, attempt = queue.popleft()
                inflight[backend.submit(run, spec)] = (spec, attempt)
            finished, _ = cf.wait(list(inflight), timeout=1.0, return_when=cf.FIRST_COMPLETED)
            broken = False
            for future in finished:
                spec, attempt = inflight.pop(future)
                try:
                    output = future.result()
                except BrokenProcessPool:
                    broken = True
                    if attempt < MAX_ATTEMPTS:
                        queue.append((spec, attempt + 1))
                        continue
                    output = RunOutput(
                        failure_row(spec, "error", "worker process died during the run (twice)")
                    )
                except Exception as exc:  # e.g. Dask KilledWorker, unpicklable result
                    output = RunOutput(failure_row(spec, "error", f"{type(exc).__name__}: {exc}"))
                _store(out, writer, output)
                written.append(output.row)
                progress.done += 1
                progress.failed += output.row["outcome"] in FAILED_OUTCOMES
                if on_row is not None:
                    on_row(progress, output.row)
            if broken:
                for future, (spec, attempt) in list(inflight.items()):
                    inflight.pop(future)
                    queue.appendleft((spec, attempt))
                backend.restart()
    return BenchResult(progress, tuple(written), out)
