"""Tests of the placo IK stage in the kinematic model (no simulator)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("placo")

from controllers.ik.placo_ik import PlacoIk, PlacoIkParams  # noqa: E402
from controllers.registry import IK_STAGES  # noqa: E402
from controllers.types import Command, Observation, Phase, Pose2  # noqa: E402

DT = 0.001


def _obs(left: Pose2, right: Pose2, com=(0.0065, 0.0)) -> Observation:
    return Observation(0.0, (com[0], com[1], 0.26), (0.0, 0.0, 0.0), left, right, 0.0, 0.0, True, True)


@pytest.fixture
def ik(mighty):
    """A placo IK standing with the feet at +-w."""
    stage = IK_STAGES.get("placo")(PlacoIkParams(), mighty, DT)
    stage.reset(_obs(Pose2(0.0, 0.06, 0.0), Pose2(0.0, -0.06, 0.0)))
    return stage


def test_registered():
    """The stage is registered as `placo` and produces joint targets."""
    assert IK_STAGES.get("placo") is PlacoIk and PlacoIk.produces_joint_targets


def test_reset_stands_on_the_feet_with_bent_knees(ik, mighty):
    """After reset the COM is at com_height over the feet and the knees are bent."""
    kin = ik.kinematics
    com = kin.model.com_world()
    assert com[2] == pytest.approx(mighty.com_height, abs=1e-6)
    assert ik.reset_error < 1e-5
    q = dict(zip(mighty.joint_names, kin.q_joints, strict=True))
    assert q["left_knee"] > 0.3 and q["right_knee"] > 0.3


def test_follows_com_and_swing_foot_within_1_mm(ik, mighty):
    """A COM moved 2 cm over the left foot, the right foot lifted 2 cm and moved: followed within 1 mm."""
    left, right0 = Pose2(0.0, 0.06, 0.0), Pose2(0.0, -0.06, 0.0)
    obs = _obs(left, right0)
    errors = []
    for k in range(1500):
        u = min(k / 1000.0, 1.0)
        s = 0.5 - 0.5 * math.cos(math.pi * u)
        com = (0.0065 + 0.02 * s, 0.05 * s)
        right = Pose2(0.03 * s, -0.06 - 0.01 * s, math.radians(-10.0) * s)
        phase = Phase.LEFT_SUPPORT if k > 0 else Phase.DOUBLE
        command = Command(phase, (com[0], com[1], 0.26), (0, 0, 0), com, left, right, z_right=0.02 * s)
        q = ik.solve(command, obs)
        assert q.shape == (12,)
        kin = ik.kinematics
        p_com = kin.model.com_world()
        T_left = kin.model.get_T_world_frame("left_foot")
        T_right = kin.model.get_T_world_frame("right_foot")
        errors.append((
            math.hypot(p_com[0] - com[0], p_com[1] - com[1]),
            abs(p_com[2] - 0.26),
            np.linalg.norm(T_left[:3, 3] - [0.0, 0.06, 0.0]),
            np.linalg.norm(T_right[:3, 3] - [right.x, right.y, 0.02 * s]),
            abs(math.atan2(T_right[1, 0], T_right[0, 0]) - right.yaw),
        ))  # fmt: skip
    errors = np.array(errors)
    assert errors[:, :4].max() < 1e-3
    assert errors[-1, :4].max() < 1e-5  # converged once the targets stop
    assert errors[:, 4].max() < math.radians(0.5)
    assert ik.stats()["ik_failures"] == 0


def test_trunk_stays_upright_and_yaws_with_the_feet(ik):
    """The trunk is upright and yawed as the mean of the feet yaws."""
    left, right = Pose2(0.0, 0.06, 0.2), Pose2(0.0, -0.06, 0.0)
    command = Command(Phase.DOUBLE, (0.0065, 0.0, 0.26), (0, 0, 0), (0.0, 0.0), left, right)
    obs = _obs(left, right)
    for _ in range(600):
        ik.solve(command, obs)
    T = ik.kinematics.T_world_trunk
    assert T[2, 2] > math.cos(math.radians(0.5))
    assert math.atan2(T[1, 0], T[0, 0]) == pytest.approx(0.1, abs=0.01)


def test_needs_a_full_model(mighty):
    """A description without a URDF is refused with a clear error."""
    import dataclasses

    from controllers.params import ParameterError

    with pytest.raises(ParameterError, match="no full model"):
        PlacoIk(PlacoIkParams(), dataclasses.replace(mighty, urdf=None), DT)
