"""Shared fixtures: the bundled robot and small helpers to run the lipm plant.

The tests run on the same numerical kernels on every x86-64 machine with AVX2: OpenBLAS's
Haswell kernels and numpy's loops without AVX-512, set here before anything imports numpy.
A test of a servoed walk asserts an outcome at one point, and some points are marginal: the
kernels OpenBLAS picks for the CPU change the round-off, which a walk near its limit turns
into another outcome (README, limitations: preview's change-step-3 on pybullet reached on a
Xeon and fell on an AMD EPYC; herdt-mpc's forward walk to 0.6-0.9 m falls in 4 of 16
kernel and goal variations).
"""

from __future__ import annotations

import os
import platform

PINNED_BLAS_KERNELS = "Haswell"
# numpy's dispatched loops left out (the AVX-512 ones; unknown to a machine without them, ignored)
NUMPY_WITHOUT = " ".join(
    (
        "AVX512F",
        "AVX512CD",
        "AVX512_KNL",
        "AVX512_KNM",
        "AVX512_SKX",
        "AVX512_CLX",
        "AVX512_CNL",
        "AVX512_ICL",
        "AVX512_SPR",
    )
)


def _pin_numerical_kernels() -> None:
    """Pin OpenBLAS's kernels and numpy's SIMD loops (x86-64 with AVX2 and FMA only)."""
    if platform.machine() not in ("x86_64", "AMD64"):
        return
    try:
        with open("/proc/cpuinfo") as f:
            flags = next((line for line in f if line.startswith("flags")), "").split()
    except OSError:
        return
    if "avx2" in flags and "fma" in flags:
        os.environ["OPENBLAS_CORETYPE"] = PINNED_BLAS_KERNELS
        os.environ["NPY_DISABLE_CPU_FEATURES"] = NUMPY_WITHOUT


_pin_numerical_kernels()

import importlib.metadata  # noqa: E402

import pytest  # noqa: E402

from robots import get_robot  # noqa: E402
from workbench.config import load_config  # noqa: E402
from workbench.loop import simulate  # noqa: E402
from workbench.metrics import summarize  # noqa: E402


def _has_example_robot_data() -> bool:
    try:
        importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return False
    return True


needs_example_robot_data = pytest.mark.skipif(
    not _has_example_robot_data(), reason='example-robot-data not installed (pip install -e ".[robots]")'
)
"""Skip a test of the Unitree G1 without its description package (the extra ``robots``)."""


@pytest.fixture(scope="session")
def mighty():
    """The bundled robot description."""
    return get_robot("mighty")


def run_lipm(*overrides: str, path=None):
    """Run a configuration on the lipm plant; returns (config, result, summary)."""
    config = load_config(path, ["plant.kind=lipm", *overrides])
    result = simulate(config)
    return config, result, summarize(result, config)


def goals_toml(*goals: tuple[float, float, float, float]) -> str:
    """A scenario.goals override from (t, x, y, yaw_deg) tuples."""
    items = ",".join(f"{{t={t},x={x},y={y},yaw={yaw}}}" for t, x, y, yaw in goals)
    return f"scenario.goals=[{items}]"
