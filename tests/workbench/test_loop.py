"""Tests of whole runs on the lipm plant: the paper's scenarios, goal spreads, determinism."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest

from controllers.registry import STABILIZERS
from controllers.stacks import locomotion_names
from tests.conftest import goals_toml, needs_example_robot_data, run_lipm
from workbench.paths import resolve_config


@pytest.mark.parametrize("name", ["paper_a", "paper_b"])
def test_paper_scenarios_reach_their_goal(name):
    """Experiments A and B: no fall, final body within 2 cm and 3 deg of the last goal."""
    _, _, summary = run_lipm(path=resolve_config(name))
    assert not summary["fell"]
    assert summary["goal_error_m"] <= 0.02
    assert summary["goal_error_deg"] <= 3.0


def test_paper_c_outcome_is_reported():
    """Experiment C runs to the end and reports its outcome and footsteps."""
    _, result, summary = run_lipm(path=resolve_config("paper_c"))
    assert summary["fell"] in (True, False)
    assert summary["steps"] == len(summary["footsteps"]) > 3


def test_paper_b_turns_during_the_third_step():
    """In B the goal changes during the 3rd step, whose target turns towards the new heading."""
    _, _, summary = run_lipm(path=resolve_config("paper_b"))
    third = summary["footsteps"][2]
    assert third["t_s"] > 2.0
    assert third["yaw_deg"] < -1.0


def test_stands_still_once_the_goal_is_reached():
    """After reaching the goal the robot stops stepping (no stepping in place forever)."""
    _, _, summary = run_lipm("scenario.duration=12", goals_toml((0, 0.2, 0.0, 0.0)))
    assert summary["goal_reached"]
    assert summary["footsteps"][-1]["t_s"] < 6.0
    assert summary["steps"] <= 6


def test_two_runs_give_identical_traces():
    """Determinism: the same configuration gives the same trace, bit for bit."""
    _, first, _ = run_lipm(path=resolve_config("paper_a"))
    _, second, _ = run_lipm(path=resolve_config("paper_a"))
    np.testing.assert_array_equal(first.trace, second.trace)


SPREAD = [
    (r * math.cos(math.radians(a)), r * math.sin(math.radians(a)), yaw)
    for r, a, yaw in [
        (1.0, 0, 0), (1.0, 180, 0), (1.0, 90, 0), (1.0, -90, 0), (0.7, 45, 135), (0.7, -135, -90),
        (1.0, 150, 180), (0.5, -60, 90), (0.0, 0, 180), (0.0, 0, -90), (0.3, 90, -180), (1.0, -30, -45),
    ]
]  # fmt: skip


@pytest.mark.parametrize("goal", SPREAD)
def test_goal_given_standing_is_reached(goal):
    """Any goal within 1 m, any heading, given while standing: reached without a fall."""
    x, y, yaw = goal
    _, _, summary = run_lipm("scenario.duration=25", goals_toml((0, x, y, yaw)))
    assert not summary["fell"] and summary["goal_reached"], summary["goal_error_m"]


@pytest.mark.parametrize("goal", SPREAD[::2])
@pytest.mark.parametrize("change_time", [1.2, 2.0])
def test_goal_given_during_a_step_is_reached(goal, change_time):
    """A goal given mid-step with 0.4 s or more before touchdown is reached without a fall."""
    x, y, yaw = goal
    _, result, summary = run_lipm(
        "scenario.duration=25", goals_toml((0, 0.3, 0, 0), (change_time, x, y, yaw))
    )
    from workbench.metrics import COL

    row = result.trace[int(round(change_time / 0.001))]
    assert row[COL["time_to_touchdown"]] >= 0.4 - 1e-9
    assert not summary["fell"] and summary["goal_reached"]


def test_goal_change_just_before_touchdown_falls():
    """The paper's limit: the B/C goal change 40 ms before the 3rd touchdown cannot be met."""
    _, _, summary = run_lipm("scenario.duration=12", goals_toml((0, 0.25, 0, 0), (2.36, 0.25, -0.25, -90)))
    assert summary["fell"]
    assert summary["fall_time_s"] > 2.36


def test_run_stops_once_settled_at_the_last_goal():
    """With stop_when_settled, a run ends after standing that long at its last goal."""
    _, _, full = run_lipm("scenario.duration=12", goals_toml((0, 0.1, 0.0, 0.0)))
    _, _, short = run_lipm(
        "scenario.duration=12", "scenario.stop_when_settled=0.5", goals_toml((0, 0.1, 0.0, 0.0))
    )
    assert short["goal_reached"] and short["steps"] == full["steps"]
    assert short["sim_time_s"] == pytest.approx(full["time_to_reach_s"] + 0.5, abs=0.01)
    assert short["sim_time_s"] < 6.0


class _NoProgress:
    """A locomotion stage that never lands a step (``due``) or never starts one, standing still."""

    summary = "test stage that makes no progress"

    def __init__(self, due: bool):
        self.due = due

    def __call__(self, params, robot, dt):
        from controllers.base import LocomotionStage
        from controllers.types import Command, Foot, Phase

        due = self.due

        class Stand(LocomotionStage):
            def step(self, obs, goal, state=None):
                com = obs.p_world_com
                return Command(
                    Phase.DOUBLE, com, (0.0, 0.0, 0.0), (com[0], com[1]),
                    obs.T_world_left, obs.T_world_right, swing=Foot.LEFT if due else None,
                )  # fmt: skip

        return Stand(params, robot, dt)


@pytest.mark.parametrize(("due", "reason"), [(True, "touchdown_postponed"), (False, "no_step")])
def test_a_run_without_progress_ends_stalled(monkeypatch, due, reason):
    """No touchdown for scenario.stall_time away from the goal ends the run as stalled, with its reason."""
    from controllers.base import NoParams
    from controllers.registry import LOCOMOTION_STAGES

    factory = _NoProgress(due)
    factory.Params = NoParams
    monkeypatch.setitem(LOCOMOTION_STAGES._entries, "test-no-progress", factory)
    _, result, summary = run_lipm(
        "locomotion.kind=test-no-progress", "scenario.duration=10", "scenario.stall_time=2.5",
        goals_toml((0, 0.3, 0.0, 0.0)),
    )  # fmt: skip
    assert summary["outcome"] == "stalled" and summary["stalled"] and not summary["fell"]
    assert summary["stall_reason"].startswith(reason) and "300 mm from the goal" in summary["stall_reason"]
    assert summary["stall_time_s"] == pytest.approx(2.5, abs=2e-3)
    assert result.sim_time_s < 2.6  # the run ends there
    assert not summary["goal_reached"]


def test_a_robot_at_its_goal_does_not_stall():
    """Standing at the goal long after the last touchdown is not a stall."""
    _, _, summary = run_lipm("scenario.duration=9", "scenario.stall_time=2", goals_toml((0, 0.1, 0.0, 0.0)))
    assert summary["outcome"] == "reached"


def test_touchdown_capture_point_error_is_recorded_per_step():
    """Each footstep carries its capture-point error; the law (11) unsaturated lands it on the sole centre."""
    _, result, summary = run_lipm(path=resolve_config("paper_a"))
    from workbench.metrics import COL

    errors = [f["cp_error_m"] for f in summary["footsteps"]]
    assert len(errors) == summary["steps"] > 5
    assert max(errors) < 1e-3 and summary["touchdown_cp_error_max_m"] == pytest.approx(max(errors), abs=1e-6)
    column = result.trace[:, COL["touchdown_cp_error"]]
    assert np.isfinite(column).sum() == summary["steps"]


def test_a_late_change_misses_the_capture_point_target():
    """A goal change 80 ms before a touchdown saturates the ZMP: the capture point misses the new sole."""
    _, _, summary = run_lipm(
        "scenario.duration=8", goals_toml((0, 0.25, 0.0, 0.0), (2.32, 0.25, -0.25, -90.0))
    )
    assert summary["touchdown_cp_error_max_m"] > 0.02


needs_mujoco = pytest.mark.skipif(
    importlib.util.find_spec("mujoco") is None, reason="the mujoco extra is not installed"
)


def _cyclic_garbage_of_the_cycles(monkeypatch, overrides: list[str]) -> tuple[int, bool]:
    """Objects in reference cycles the run's cycles left behind, and whether the collector ran then."""
    import gc

    import workbench.loop as loop
    from workbench.config import load_config

    found = []
    cycles = loop._cycles

    def counted(*args, **kwargs):
        result = cycles(*args, **kwargs)
        found.append((gc.collect(), gc.isenabled()))
        return result

    monkeypatch.setattr(loop, "_cycles", counted)
    enabled = gc.isenabled()
    loop.simulate(load_config(resolve_config("paper_b"), ["scenario.duration=4", *overrides]))
    assert gc.isenabled() == enabled  # the collector is back as it was
    return found[0]


@pytest.mark.parametrize(
    "overrides",
    [
        *[["plant.kind=lipm", f"locomotion.kind={kind}"] for kind in locomotion_names()],
        *[["plant.kind=lipm", f"stabilizer.kind={kind}"] for kind in STABILIZERS.names()],
        ["plant.kind=lipm", "locomotion.kind=herdt-mpc", "locomotion.replan_period=0.001"],
        ["plant.kind=pybullet"],
        ["plant.kind=pybullet", "locomotion.kind=herdt-mpc", "ik.kind=lm"],
        pytest.param(["plant.kind=mujoco", "locomotion.kind=placo-walk"], marks=needs_mujoco),
        pytest.param(
            ["plant.kind=lipm", "robot.kind=g1", "locomotion.kind=preview"], marks=needs_example_robot_data
        ),
    ],
    ids=lambda o: ",".join(x.split("=")[1] for x in o),
)
def test_the_cycles_run_without_the_collector_and_leave_no_cyclic_garbage(monkeypatch, overrides):
    """The cycles run with the cyclic collector off, so no stage may make reference cycles:
    what a cycle drops must be freed by reference counting, or memory would grow with the run."""
    garbage, collecting = _cyclic_garbage_of_the_cycles(monkeypatch, overrides)
    assert not collecting
    assert garbage == 0
