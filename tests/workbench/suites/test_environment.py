"""Tests of the recorded environment: the BLAS kernels a run's numerics depend on."""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest

from workbench.suites.environment import environment


def test_the_environment_names_numpys_blas_and_its_kernels():
    """The record names numpy's BLAS, its version and the kernels it took for this CPU."""
    blas = environment()["blas"]
    assert "kernels" in blas and "unknown" not in blas, blas


def test_the_environment_and_a_run_summary_say_whether_the_cycle_ran_compiled(tmp_path):
    """A bench session's environment and a run's summary.json record the control cycle's state."""
    import json

    from controllers import compiled
    from workbench.cli import main

    assert environment()["control_cycle"] == compiled.STATE
    out = tmp_path / "run"
    args = ["run", "paper_a", "--set", "plant.kind=lipm", "--set", "scenario.duration=0.2", "--no-plots"]
    assert main([*args, "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["control_cycle"] == compiled.STATE


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="x86-64 OpenBLAS kernel names")
def test_forced_kernels_are_the_ones_recorded():
    """With OPENBLAS_CORETYPE set (to compare outcomes across machines point by point), the record
    shows the kernels OpenBLAS took, which are the forced ones, and that they were forced."""
    code = "from workbench.suites.environment import blas; print(blas())"
    env = {**os.environ, "OPENBLAS_CORETYPE": "Nehalem"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert "Nehalem kernels (OPENBLAS_CORETYPE=Nehalem)" in out.stdout, out.stdout


def test_the_tests_run_on_the_pinned_kernels():
    """tests/conftest.py pins OpenBLAS's kernels before numpy loads (on x86-64 with AVX2): numpy's
    BLAS reports them, whatever the machine's own choice or the caller's OPENBLAS_CORETYPE."""
    from tests.conftest import PINNED_BLAS_KERNELS

    if os.environ.get("OPENBLAS_CORETYPE") != PINNED_BLAS_KERNELS:
        pytest.skip("no AVX2 and FMA: the machine's own kernels")
    assert f"{PINNED_BLAS_KERNELS} kernels" in environment()["blas"]
