"""Tests of suite execution: rows, failure rows, resume, a killed bench, Dask."""

import dataclasses
import gzip
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from tests.workbench.suites.conftest import write_suite
from workbench.cli import main
from workbench.suites.executors import InProcess, LocalProcesses
from workbench.suites.results import count_lines, read_rows
from workbench.suites.runner import run_suite
from workbench.suites.suite import expand, load_suite


def _bench(tmp_path, backend, **kwargs):
    expansion = expand(load_suite(write_suite(tmp_path, **kwargs)))
    return expansion, run_suite(expansion, tmp_path / "out", backend)


def test_rows_are_written_and_a_second_bench_skips_them(tmp_path):
    """Each run gives one row with its outcome; running again runs nothing and adds nothing."""
    expansion, result = _bench(tmp_path, InProcess())
    rows = read_rows(tmp_path / "out")
    assert len(rows) == 3 and {r["run_id"] for r in rows} == {r.run_id for r in expansion.runs}
    assert all(r["outcome"] in ("reached", "walked", "fell") and r["sim_time_s"] > 0 for r in rows)
    again = run_suite(expansion, tmp_path / "out", InProcess())
    assert again.progress.to_run == 0 and again.progress.skipped == 3
    assert set(count_lines(tmp_path / "out").values()) == {1}


def test_a_bench_into_a_published_folder_extends_its_compressed_results(tmp_path):
    """A folder that holds only ``results.csv.gz`` (as published) and a suite grown by new runs:
    the bench skips the published runs and adds the new ones, and every reader sees them all."""
    path = write_suite(tmp_path)
    expansion = expand(load_suite(path))
    out = tmp_path / "out"
    run_suite(dataclasses.replace(expansion, runs=expansion.runs[:2]), out, InProcess())
    with open(out / "results.csv", "rb") as plain, gzip.open(out / "results.csv.gz", "wb") as packed:
        shutil.copyfileobj(plain, packed)
    (out / "results.csv").unlink()
    again = run_suite(expansion, out, InProcess())
    assert again.progress.skipped == 2 and again.progress.to_run == 1
    rows = read_rows(out)
    assert {r["run_id"] for r in rows} == {r.run_id for r in expansion.runs}
    assert set(count_lines(out).values()) == {1}


def test_raising_run_becomes_a_failure_row(tmp_path, faulty_stage):
    """A stage that raises gives an 'error' row with the exception, and the suite goes on."""
    path = write_suite(
        tmp_path, name="faulty", grid='"locomotion.mode" = ["raise", "nan"]', stack=faulty_stage
    )
    expansion = expand(load_suite(path))
    run_suite(expansion, tmp_path / "faulty", InProcess())
    rows = {r["params"]["locomotion.mode"]: r for r in read_rows(tmp_path / "faulty")}
    assert rows["raise"]["outcome"] == "error" and "RuntimeError: boom on purpose" in rows["raise"]["reason"]
    assert rows["nan"]["outcome"] in ("diverged", "error") and not rows["nan"]["success"]
    assert rows["nan"]["outcome"] == "diverged" or "nan" in rows["nan"]["reason"].lower()


def test_slow_run_times_out_in_a_worker_process(tmp_path, faulty_stage):
    """A run slower than the suite's wall-clock limit becomes a 'timeout' row (local pool)."""
    path = write_suite(
        tmp_path,
        name="slow",
        timeout=0.5,
        duration=3.0,
        grid='"locomotion.mode" = ["sleep"]',
        stack=faulty_stage,
    )
    backend = LocalProcesses(1)
    try:
        started = time.monotonic()
        run_suite(expand(load_suite(path)), tmp_path / "slow", backend)
        elapsed = time.monotonic() - started
    finally:
        backend.close()
    (row,) = read_rows(tmp_path / "slow")
    assert row["outcome"] == "timeout" and "wall-clock limit of 0.5 s" in row["reason"]
    # left to run, the 2.8 s of sleeping cycles take 56 s; a worker's start (imports) takes
    # several seconds on a loaded two-core machine
    assert elapsed < 30.0


def test_killed_bench_resumes_without_duplicates(tmp_path):
    """SIGKILL of a running `workbench bench`, then the same command: every run exactly once."""
    path = write_suite(
        tmp_path, duration=3.0, grid='"scenario.goals[1].t" = { from = 0.3, to = 1.8, step = 0.05 }'
    )
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "workbench.cli",
        "bench",
        str(path),
        "--out",
        str(out),
        "--workers",
        "2",
        "--no-progress",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    results = out / "results.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if results.exists() and len(results.read_text().splitlines()) > 6:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = len(read_rows(out))
    assert 5 <= partial < 31, "the kill did not land part way"
    assert subprocess.run(cmd, capture_output=True).returncode == 0
    counts = count_lines(out)
    assert len(counts) == 31 and set(counts.values()) == {1}


def test_small_suite_on_a_dask_cluster(tmp_path):
    """`workbench bench --scheduler ADDRESS` runs a suite on a Dask LocalCluster."""
    distributed = pytest.importorskip("distributed")
    path = write_suite(tmp_path)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None
    ) as cluster:
        code = main(
            [
                "bench",
                str(path),
                "--out",
                str(tmp_path / "out"),
                "--scheduler",
                cluster.scheduler_address,
                "--no-progress",
            ]
        )
    assert code == 0
    rows = read_rows(tmp_path / "out")
    assert len(rows) == 3 and all(r["outcome"] in ("reached", "walked", "fell") for r in rows)
    assert all(r["worker"] and not r["worker"].endswith(f":{os.getpid()}") for r in rows)


def test_grid_point_whose_stage_refuses_its_parameters_is_an_invalid_row(tmp_path):
    """A grid level that a stage refuses when built gives an 'invalid' row with the message; the rest runs."""
    path = write_suite(
        tmp_path,
        name="refused",
        stack="preview",
        grid='"plant.dt" = [0.001, 0.002]',
    )
    expansion = expand(load_suite(path))
    result = run_suite(expansion, tmp_path / "refused", InProcess())
    rows = {float(r["params"]["plant.dt"]): r for r in read_rows(tmp_path / "refused")}
    assert result.progress.done == 2 and result.progress.failed == 1
    assert rows[0.002]["outcome"] == "invalid" and not rows[0.002]["success"]
    assert "preview_period" in rows[0.002]["reason"] and "plant.dt = 0.002" in rows[0.002]["reason"]
    assert "Traceback" not in rows[0.002]["reason"] and "\n" not in rows[0.002]["reason"]
    assert rows[0.001]["outcome"] in ("reached", "walked")
