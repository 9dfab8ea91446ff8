"""Tests of the placo-walk locomotion stage (PlaCo's naive planner + walk pattern generator)."""

from __future__ import annotations

import dataclasses

import pytest

from controllers.params import ParameterError
from controllers.types import Pose2
from controllers.walk.placo_walk import PlacoWalk, PlacoWalkParams
from tests.conftest import goals_toml, run_lipm
from workbench.plants.lipm import LipmParams, LipmPlant

SCENARIOS = "benchmarks/scenarios"


def test_walks_paper_a_and_replans_on_goal_changes():
    """paper_a on lipm: no fall, the last goal reached, both goal changes re-planned by PlaCo."""
    _, _, summary = run_lipm("locomotion.kind=placo-walk", path=f"{SCENARIOS}/paper_a.toml")
    assert not summary["fell"], summary["fall_reason"]
    assert summary["goal_error_m"] <= 0.03 and summary["goal_error_deg"] <= 5.0
    stats = summary["stats"]
    assert stats["placo_plans"] == 1
    assert stats["placo_replans"] + stats["placo_fresh_plans"] == 2
    assert stats["touchdowns"] == summary["steps"] > 5


def test_refused_replan_in_double_support_is_counted():
    """paper_b's goal change at 2.0 s falls in a double support: refused, counted, done later."""
    _, _, summary = run_lipm("locomotion.kind=placo-walk", path=f"{SCENARIOS}/paper_b.toml")
    stats = summary["stats"]
    assert stats["replan_refused_double_support"] == 1
    assert 0 < stats["replan_refused_cycles"] <= 100  # at most one 0.1 s double support
    assert stats["placo_replans"] == 1
    assert not summary["fell"] and summary["goal_error_m"] <= 0.03


def test_refusal_reasons(mighty):
    """PlaCo refuses in the start support, between steps and before the end; allows single supports."""
    dt = 0.001
    stage = PlacoWalk(PlacoWalkParams(), mighty, dt)
    plant = LipmPlant(LipmParams(), mighty, dt)
    w = mighty.rail_half_width
    obs = plant.reset(Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0))
    stage.reset(obs)
    stage.step(obs, Pose2(0.3, 0.0, 0.0))
    p = stage.params
    t_start = p.startend_double_support_time
    assert stage._refusal(0.5 * t_start) == "start_support"
    assert stage._refusal(t_start + 0.5 * p.single_support_time) is None
    assert stage._refusal(t_start + p.single_support_time + 0.5 * p.double_support_time) == "double_support"
    t_end = stage.trajectory.t_end
    assert stage._refusal(t_end - 0.5 * p.startend_double_support_time) == "end_support"
    assert (
        stage._refusal(t_end - p.startend_double_support_time - 0.5 * p.single_support_time) == "end_support"
    )


def test_standing_at_goal_does_not_plan():
    """Feet already on their targets: no PlaCo plan, no step."""
    _, _, summary = run_lipm(
        "locomotion.kind=placo-walk", goals_toml((0.0, 0.0, 0.0, 0.0)), "scenario.duration=0.5"
    )
    assert summary["steps"] == 0 and summary["stats"]["placo_plans"] == 0 and not summary["fell"]


def test_placo_output_is_silenced(mighty, capfd):
    """Loading the robot prints a C++ warning; the stage keeps it off the console."""
    PlacoWalk(PlacoWalkParams(), mighty, 0.001)
    out, err = capfd.readouterr()
    assert "WARNING" not in out + err


def test_bad_dcm_gain_names_the_value():
    """A DCM gain in (0, 1] would not stabilise: refused, naming the value."""
    with pytest.raises(ParameterError, match="dcm_gain = 0.5"):
        PlacoWalkParams(dcm_gain=0.5)


def test_dcm_gain_moves_the_com_target(mighty):
    """The DCM tracking term acts through the COM target (the only input a servoed robot follows)."""
    dt = 0.001
    targets = []
    for gain in (2.0, 5.0):
        stage = PlacoWalk(PlacoWalkParams(dcm_gain=gain), mighty, dt)
        plant = LipmPlant(LipmParams(), mighty, dt)
        w = mighty.rail_half_width
        obs = plant.reset(Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0))
        stage.reset(obs)
        stage.step(obs, Pose2(0.3, 0.0, 0.0))
        pushed = dataclasses.replace(obs, t=dt, v_world_com=(0.05, 0.02, 0.0))  # off the trajectory
        targets.append(stage.step(pushed, Pose2(0.3, 0.0, 0.0)).p_world_com)
    assert targets[0][0] != pytest.approx(targets[1][0], abs=1e-9)
    assert targets[0][1] != pytest.approx(targets[1][1], abs=1e-9)


def test_walks_on_pybullet_with_the_placo_ik():
    """5 s of paper_a on pybullet: no fall, trunk upright, CoP near the commanded ZMP.

    With PlaCo's COM given to the IK (the DCM term only in the recorded ZMP) the same
    5 s had 43 mm of ZMP RMS and the walk fell at 5.9 s.
    """
    pytest.importorskip("pybullet")
    from workbench.config import load_config
    from workbench.loop import simulate
    from workbench.metrics import summarize

    config = load_config(
        f"{SCENARIOS}/paper_a.toml",
        ["plant.kind=pybullet", "locomotion.kind=placo-walk", "scenario.duration=5.0"],
    )
    assert config.stabilizer.kind == "blend"  # the profile's stabilizer
    result = simulate(config)
    summary = summarize(result, config)
    assert not summary["fell"], summary["fall_reason"]
    assert summary["steps"] >= 4
    assert summary["stats"]["max_trunk_tilt_deg"] < 5.0
    assert summary["zmp_tracking_rms_m"] < 0.025
