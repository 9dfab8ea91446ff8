"""Tests of the lm IK stage (Levenberg-Marquardt) in the kinematic model and in PyBullet."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from controllers.ik.lm_ik import LmIk, LmIkParams  # noqa: E402
from controllers.params import ParameterError, build_params  # noqa: E402
from controllers.registry import IK_STAGES  # noqa: E402
from controllers.types import Command, Observation, Phase, Pose2  # noqa: E402

DT = 0.001
LEFT, RIGHT = Pose2(0.0, 0.06, 0.0), Pose2(0.0, -0.06, 0.0)


def _obs(left: Pose2 = LEFT, right: Pose2 = RIGHT, com=(0.0065, 0.0)) -> Observation:
    return Observation(0.0, (com[0], com[1], 0.26), (0.0, 0.0, 0.0), left, right, 0.0, 0.0, True, True)


@pytest.fixture
def ik(mighty):
    """An lm IK standing with the feet at +-w."""
    stage = IK_STAGES.get("lm")(LmIkParams(), mighty, DT)
    stage.reset(_obs())
    return stage


def _feet_com(ik):
    kin = ik.kinematics
    return kin.p_world_com, kin.T_world_frame("left_foot"), kin.T_world_frame("right_foot")


def test_registered():
    """The stage is registered as `lm` and produces joint targets."""
    assert IK_STAGES.get("lm") is LmIk and LmIk.produces_joint_targets


def test_params_checked():
    """Iterations must be positive; unknown keys are refused."""
    assert build_params(LmIkParams, {"iterations": 3}, "ik").iterations == 3
    with pytest.raises(ParameterError, match="iterations"):
        build_params(LmIkParams, {"iterations": 0}, "ik")
    with pytest.raises(ParameterError, match="unknown key"):
        build_params(LmIkParams, {"damping": 1.0}, "ik")


def test_reset_stands_on_the_feet_with_bent_knees(ik, mighty):
    """After reset the COM is at com_height over the feet, the feet on the floor, the knees bent."""
    com, T_left, T_right = _feet_com(ik)
    assert com[2] == pytest.approx(mighty.com_height, abs=1e-6)
    assert ik.reset_error < 1e-5
    np.testing.assert_allclose(T_left[:3, 3], [0.0, 0.06, 0.0], atol=1e-6)
    np.testing.assert_allclose(T_right[:3, 3], [0.0, -0.06, 0.0], atol=1e-6)
    q = dict(zip(mighty.joint_names, ik.kinematics.q_joints, strict=True))
    assert q["left_knee"] > 0.3 and q["right_knee"] > 0.3


def test_follows_com_and_swing_foot_within_1_mm(ik):
    """A COM moved over the left foot and the right foot lifted 2 cm and moved are followed within 1 mm."""
    obs = _obs()
    errors = []
    for k in range(1500):
        s = 0.5 - 0.5 * math.cos(math.pi * min(k / 1000.0, 1.0))
        com = (0.0065 + 0.02 * s, 0.05 * s)
        right = Pose2(0.03 * s, -0.06 - 0.01 * s, math.radians(-10.0) * s)
        phase = Phase.LEFT_SUPPORT if k > 0 else Phase.DOUBLE
        command = Command(phase, (com[0], com[1], 0.26), (0, 0, 0), com, LEFT, right, z_right=0.02 * s)
        q = ik.solve(command, obs)
        assert q.shape == (12,) and np.isfinite(q).all()
        p_com, T_left, T_right = _feet_com(ik)
        errors.append((
            math.hypot(p_com[0] - com[0], p_com[1] - com[1]),
            abs(p_com[2] - 0.26),
            np.linalg.norm(T_left[:3, 3] - [0.0, 0.06, 0.0]),
            np.linalg.norm(T_right[:3, 3] - [right.x, right.y, 0.02 * s]),
            abs(math.atan2(T_right[1, 0], T_right[0, 0]) - right.yaw),
        ))  # fmt: skip
    errors = np.array(errors)
    assert errors[:, :4].max() < 1e-3
    assert errors[-1, :4].max() < 1e-6  # converged once the targets stop
    assert errors[:, 4].max() < math.radians(0.5)


def test_trunk_stays_upright_and_yaws_with_the_feet(ik):
    """The trunk is upright and yawed as the mean of the feet yaws."""
    left = Pose2(0.0, 0.06, 0.2)
    command = Command(Phase.DOUBLE, (0.0065, 0.0, 0.26), (0, 0, 0), (0.0065, 0.0), left, RIGHT)
    for _ in range(600):
        ik.solve(command, _obs(left))
    T = ik.kinematics.T_world_frame("trunk")
    assert T[2, 2] > math.cos(math.radians(0.5))
    assert math.atan2(T[1, 0], T[0, 0]) == pytest.approx(0.1, abs=0.01)


@pytest.mark.parametrize(
    "com, right, phase",
    [
        ((0.5065, 0.0), (RIGHT, 0.0), Phase.DOUBLE),  # the COM 0.5 m ahead of the feet
        ((0.0065, 0.06), (Pose2(1.0, -0.06, 0.0), 0.0), Phase.LEFT_SUPPORT),  # a foot 1 m away
        ((0.0065, 0.06), (RIGHT, 1.0), Phase.LEFT_SUPPORT),  # a foot 1 m up
    ],
    ids=["com-0.5m", "foot-1m-ahead", "foot-1m-up"],
)
def test_unreachable_target_bounded_and_monotone(ik, mighty, com, right, phase):
    """An unreachable target: finite joints within limits, E never increases, no exception."""
    kin = ik.kinematics
    command = Command(phase, (com[0], com[1], 0.26), (0, 0, 0), com, LEFT, right[0], z_right=right[1])
    obs = _obs()
    costs = []
    for _ in range(2000):
        q = ik.solve(command, obs)
        assert np.isfinite(q).all()
        costs.append(kin.error)
    costs = np.array(costs)
    assert np.isfinite(costs).all()
    assert (np.diff(costs) <= 1e-12).all()  # monotone in E
    assert costs[-1] < 0.8 * costs[0]  # and it did make progress
    assert costs[-1] > 1.0  # the target really is out of reach
    model = kin.model
    assert (q >= model.lowerPositionLimit[7:] - 1e-9).all() and (
        q <= model.upperPositionLimit[7:] + 1e-9
    ).all()
    p_com, T_left, _ = _feet_com(ik)
    assert np.isfinite(p_com).all() and abs(p_com[0]) < 1.0  # bounded
    # the heavily weighted support foot stays close while the rest gives way
    assert np.linalg.norm(T_left[:3, 3] - [0.0, 0.06, 0.0]) < 0.05


def test_recovers_after_an_unreachable_target(ik):
    """After an out-of-reach COM target is withdrawn, the reachable one is tracked again within 1 mm."""
    obs = _obs()
    far = Command(Phase.DOUBLE, (0.5, 0.0, 0.26), (0, 0, 0), (0.5, 0.0), LEFT, RIGHT)
    near = Command(Phase.DOUBLE, (0.0065, 0.0, 0.26), (0, 0, 0), (0.0065, 0.0), LEFT, RIGHT)
    for _ in range(500):
        ik.solve(far, obs)
    for _ in range(1000):
        ik.solve(near, obs)
    com, T_left, T_right = _feet_com(ik)
    assert np.linalg.norm(com - [0.0065, 0.0, 0.26]) < 1e-3
    assert np.linalg.norm(T_right[:3, 3] - [0.0, -0.06, 0.0]) < 1e-3


def test_more_iterations_converge_faster(mighty):
    """Three iterations per cycle reach a step change of target with a smaller error after one cycle."""
    errors = []
    for iterations in (1, 3):
        stage = LmIk(LmIkParams(iterations=iterations, velocity_limits=False), mighty, DT)
        stage.reset(_obs())
        command = Command(Phase.DOUBLE, (0.0165, 0.0, 0.26), (0, 0, 0), (0.0165, 0.0), LEFT, RIGHT)
        stage.solve(command, _obs())
        errors.append(stage.kinematics.errors()[0])
    assert errors[1] < 0.1 * errors[0]


def test_needs_a_full_model(mighty):
    """A description without a URDF is refused with a clear error."""
    import dataclasses

    with pytest.raises(ParameterError, match="no full model"):
        LmIk(LmIkParams(), dataclasses.replace(mighty, urdf=None), DT)


def test_short_walk_in_pybullet_does_not_fall():
    """ik.kind = lm walks two steps forward in PyBullet (2.5 s simulated) without falling."""
    pytest.importorskip("pybullet")
    pytest.importorskip("placo")  # the plant solves its initial posture with PlaCo
    from workbench.config import load_config
    from workbench.loop import simulate
    from workbench.metrics import summarize

    config = load_config(
        None,
        [
            "plant.kind=pybullet",
            "ik.kind=lm",
            "scenario.duration=2.5",
            "scenario.goals=[{t=0.0,x=0.1,y=0.0,yaw=0.0}]",
        ],
    )
    result = simulate(config)
    summary = summarize(result, config)
    assert not result.fell, result.fall_reason
    assert summary["steps"] >= 2
    assert result.stats["ik_rejected_steps"] < 50
    assert result.final_body.x > 0.03  # it moved towards the goal
