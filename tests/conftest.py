"""Shared fixtures: the bundled robot and small helpers to run the lipm plant."""

from __future__ import annotations

import importlib.metadata

import pytest

from robots import get_robot
from workbench.config import load_config
from workbench.loop import simulate
from workbench.metrics import summarize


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
