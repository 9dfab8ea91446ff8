"""Tests of the pybullet plant: standing, measured CoP and forces, walking, pushes, falls."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pybullet")
pytest.importorskip("placo")

from controllers.ik.placo_ik import PlacoIk, PlacoIkParams  # noqa: E402
from controllers.types import Command, Phase, Pose2  # noqa: E402
from workbench.config import load_config  # noqa: E402
from workbench.loop import simulate  # noqa: E402
from workbench.metrics import summarize  # noqa: E402
from workbench.plants import PLANTS  # noqa: E402

DT = 0.001
LEFT, RIGHT = Pose2(0.0, 0.06, 0.0), Pose2(0.0, -0.06, 0.0)


@pytest.fixture
def plant(mighty):
    """A pybullet plant, closed after the test."""
    p = PLANTS.get("pybullet")(PLANTS.get("pybullet").Params(), mighty, DT)
    yield p
    p.close()


def _stand(plant, mighty, seconds, on_cycle=None):
    obs = plant.reset(LEFT, RIGHT)
    ik = PlacoIk(PlacoIkParams(), mighty, DT)
    ik.reset(obs)
    command = Command(Phase.DOUBLE, obs.p_world_com, (0, 0, 0), obs.p_world_com[:2], LEFT, RIGHT)
    for _ in range(int(round(seconds / DT))):
        obs = plant.step(command, ik.solve(command, obs))
        if on_cycle is not None:
            on_cycle(obs)
    return obs


def test_registered_with_placo_by_default():
    """The plant is registered, takes joint targets and defaults to the placo IK."""
    cls = PLANTS.get("pybullet")
    assert cls.takes_joint_targets and cls.default_ik == "placo" and cls.Params().gui is False


def test_reset_places_the_robot_on_its_feet(plant, mighty):
    """After reset the feet are at the given poses on the floor and the COM at com_height."""
    obs = plant.reset(Pose2(0.1, 0.16, 0.3), Pose2(0.1, 0.04, 0.3))
    assert obs.T_world_left.x == pytest.approx(0.1, abs=1e-6) and obs.T_world_left.yaw == pytest.approx(
        0.3, abs=1e-6
    )
    assert obs.T_world_right.y == pytest.approx(0.04, abs=1e-6)
    assert abs(obs.z_left) < 1e-6 and abs(obs.z_right) < 1e-6
    assert obs.p_world_com[2] == pytest.approx(mighty.com_height, abs=1e-5)
    assert obs.q_joints.shape == (12,) and not plant.fall.fell


def test_standing_5_s_cop_under_com_and_force_equals_weight(plant, mighty):
    """Standing 5 s: no fall, CoP within 2 mm of the COM projection, normal force = weight within 2 %."""
    cop_error, force_ratio = [], []

    def record(obs):
        if obs.t > 0.05:  # the first contacts settle
            cop = obs.p_world_zmp
            cop_error.append(math.hypot(cop[0] - obs.p_world_com[0], cop[1] - obs.p_world_com[1]))
            force_ratio.append(plant.total_normal_force / plant.weight_n)
            assert obs.contact_left and obs.contact_right

    obs = _stand(plant, mighty, 5.0, record)
    assert not plant.fall.fell
    assert max(cop_error) < 0.002
    assert np.abs(np.array(force_ratio) - 1.0).max() < 0.02
    assert plant.weight_n == pytest.approx(mighty.mass * 9.81, rel=1e-3)
    assert obs.t == pytest.approx(5.0)


def test_push_moves_the_com_and_a_hard_push_is_a_fall(plant, mighty):
    """A push on the trunk accelerates the COM; a hard one topples the robot and is detected."""
    obs = plant.reset(LEFT, RIGHT)
    ik = PlacoIk(PlacoIkParams(), mighty, DT)
    ik.reset(obs)
    command = Command(Phase.DOUBLE, obs.p_world_com, (0, 0, 0), obs.p_world_com[:2], LEFT, RIGHT)
    plant.push((0.0, 6.0), 0.1)
    vy = []
    for _ in range(1500):
        obs = plant.step(command, ik.solve(command, obs))
        vy.append(obs.v_world_com[1])
        if plant.fall.fell:
            break
    assert max(vy) > 0.2
    assert plant.fall.fell and plant.fall.reason.split(":")[0] in (
        "trunk_tilted",
        "trunk_low",
        "link_on_ground",
    )


def test_short_walk_forward_does_not_fall():
    """rail-zmp + placo on pybullet walks 0.15 m forward (a few steps) without falling."""
    config = load_config(
        None,
        ["plant.kind=pybullet", "scenario.duration=4.5", "scenario.goals=[{t=0,x=0.15,y=0,yaw=0}]"],
    )
    assert config.ik.kind == "placo" and config.stabilizer.kind == "blend"
    result = simulate(config)
    summary = summarize(result, config)
    assert not summary["fell"], summary["fall_reason"]
    assert summary["steps"] >= 3
    assert summary["goal_error_m"] < 0.03
    assert "physics" in summary["timing_us"] and "control" in summary["timing_us"]
    assert result.keyframes and len(result.keyframes[0][3]) == 12
    # the libraries' calls timed inside the cycle: within the control cycle and the IK's time
    t = result.timings_ns
    assert (t["sim_io"] > 0).all() and (t["ik_placo"] > 0).all()
    assert (t["sim_io"] + t["ik_placo"] <= t["control"]).all()
    assert (t["ik_placo"] <= t["ik"]).all()
