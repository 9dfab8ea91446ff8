"""Fixtures of the suite tests: tiny suite files on the lipm plant, a faulty test stage."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from controllers.base import LocomotionStage
from controllers.params import param
from controllers.registry import LOCOMOTION_STAGES
from controllers.stacks import build_locomotion

FAULTY = "test-faulty"


@dataclass(frozen=True)
class FaultyParams:
    """Parameters of the faulty test stage."""

    mode: str = param("raise", "-", "raise, sleep or nan after 0.2 s", choices=("raise", "sleep", "nan"))


class FaultyLocomotion(LocomotionStage):
    """rail-zmp that, after 0.2 s, raises, sleeps 20 ms a cycle or commands a NaN ZMP."""

    Params = FaultyParams
    summary = "test stage that fails on purpose"

    def __init__(self, params, robot, dt):
        super().__init__(params, robot, dt)
        self.inner = build_locomotion("rail-zmp", {}, robot, dt)

    def reset(self, obs):
        self.inner.reset(obs)

    def step(self, obs, goal, com=None):
        command = self.inner.step(obs, goal, com)
        if obs.t > 0.2:
            if self.params.mode == "raise":
                raise RuntimeError("boom on purpose")
            if self.params.mode == "sleep":
                time.sleep(0.02)
            if self.params.mode == "nan":
                command.p_world_zmp = (math.nan, math.nan)
        return command


@pytest.fixture
def faulty_stage():
    """Register the faulty stage for one test (in this process and forked workers)."""
    if FAULTY not in LOCOMOTION_STAGES:
        LOCOMOTION_STAGES.add(FAULTY, FaultyLocomotion)
    yield FAULTY
    LOCOMOTION_STAGES._entries.pop(FAULTY, None)


TINY_SUITE = """
[suite]
name = "{name}"
description = "tiny test suite"
stacks = ["{stack}"]
plants = ["lipm"]
timeout = {timeout}
success = "{success}"
{extra}

[base.scenario]
name = "tiny"
duration = {duration}
goals = [{{ t = 0.0, x = 0.1, y = 0.0, yaw = 0.0 }}, {{ t = 0.5, x = 0.1, y = -0.05, yaw = -30.0 }}]

[grid]
{grid}
"""


def write_suite(
    folder: Path,
    name: str = "tiny",
    *,
    duration: float = 1.0,
    timeout: float = 60.0,
    grid: str = '"scenario.goals[1].t" = { from = 0.3, to = 0.5, step = 0.1 }',
    extra: str = "",
    report: str = "",
    stack: str = "rail-zmp",
    success: str = "reached",
) -> Path:
    """Write a tiny suite file and return its path."""
    path = folder / f"{name}.toml"
    text = TINY_SUITE.format(
        name=name, duration=duration, timeout=timeout, grid=grid, extra=extra, stack=stack, success=success
    )
    path.write_text(text + ("\n[report]\n" + report if report else ""))
    return path
