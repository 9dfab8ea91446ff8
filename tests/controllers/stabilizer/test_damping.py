"""Tests of the stabilizer's foot damping: each loaded sole tilts towards its desired CoP."""

from __future__ import annotations

import math

import pytest

from controllers.ik.common import tilted
from controllers.params import ParameterError
from controllers.registry import STABILIZERS
from controllers.types import Command, Observation, Phase, Pose2
from robots import GRAVITY


def _obs(mighty, cop_left=None, cop_right=None, f_left=0.0, f_right=0.0, yaw=0.0):
    w = mighty.rail_half_width
    left, right = Pose2(0.0, w, yaw), Pose2(0.0, -w, yaw)
    return Observation(
        0.0, (0.0, 0.0, mighty.com_height), (0.0, 0.0, 0.0), left, right, 0.0, 0.0, f_left > 0, f_right > 0,
        None, None, None, f_left, f_right, cop_left, cop_right,
    )  # fmt: skip


def _command(mighty, zmp, phase=Phase.LEFT_SUPPORT):
    w = mighty.rail_half_width
    return Command(
        phase, (0.0, 0.0, mighty.com_height), (0.0, 0.0, 0.0), zmp, Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0)
    )


def _blend(mighty, **params):
    cls = STABILIZERS.get("blend")
    params = {"stance_relative": False, "foot_damping_filter_time": 0.0, **params}
    s = cls(cls.Params(**params), mighty, 0.001)
    return s


def _cycle(s, mighty, zmp, obs, phase=Phase.LEFT_SUPPORT):
    s.planning_state(obs)
    return s.step(_command(mighty, zmp, phase), obs)


def test_a_cop_behind_the_desired_one_tilts_the_support_toe_down_by_the_gain(mighty):
    """pitch' = K w e_x: 10 mm behind at full weight, K = 2 -> 0.02 rad/s, toe down; no roll."""
    s = _blend(mighty, foot_damping_gain=2.0, foot_damping_time=1e9)
    w = mighty.rail_half_width
    weight = mighty.mass * GRAVITY
    s.reset(_obs(mighty))
    obs = _obs(mighty, cop_left=(-0.01, w), f_left=weight)
    out = _cycle(s, mighty, (0.0, w), obs)
    roll, pitch = out.tilt_left
    assert pitch == pytest.approx(2.0 * 0.01 * 0.001)
    assert roll == pytest.approx(0.0, abs=1e-15)
    assert out.tilt_right == (0.0, 0.0)  # unloaded: flat


def test_a_cop_outside_the_desired_one_rolls_that_edge_down(mighty):
    """roll' = -K w e_y: the CoP 10 mm left of the desired one at half weight rolls the right edge down."""
    s = _blend(mighty, foot_damping_gain=2.0, foot_damping_time=1e9)
    w = mighty.rail_half_width
    weight = mighty.mass * GRAVITY
    s.reset(_obs(mighty))
    out = _cycle(s, mighty, (0.0, w), _obs(mighty, cop_left=(0.0, w + 0.01), f_left=0.5 * weight))
    roll, pitch = out.tilt_left
    assert roll == pytest.approx(2.0 * 0.5 * 0.01 * 0.001)  # +roll lifts the left edge
    assert pitch == pytest.approx(0.0, abs=1e-15)


def test_the_error_is_taken_in_the_sole_frame(mighty):
    """A sole yawed by 90 deg: a world-x error is a lateral error of the sole (roll, not pitch)."""
    s = _blend(mighty, foot_damping_gain=2.0, foot_damping_time=1e9)
    w = mighty.rail_half_width
    weight = mighty.mass * GRAVITY
    s.reset(_obs(mighty))
    obs = _obs(mighty, cop_left=(-0.01, w), f_left=weight, yaw=math.pi / 2)
    out = _cycle(s, mighty, (0.0, w), obs)
    roll, pitch = out.tilt_left
    assert pitch == pytest.approx(0.0, abs=1e-12)
    assert roll == pytest.approx(2.0 * 0.01 * 0.001)  # desired on the sole's right (-y local)


def test_the_desired_cop_is_the_zmp_clipped_into_the_shrunk_sole_and_the_tilt_saturates(mighty):
    """A ZMP far outside the sole is aimed at its edge less the margin; the tilt stops at its limit."""
    s = _blend(mighty, foot_damping_gain=1e4, foot_damping_margin=0.01, foot_tilt_limit=math.radians(2.0))
    w = mighty.rail_half_width
    weight = mighty.mass * GRAVITY
    s.reset(_obs(mighty))
    edge = mighty.sole.x_max - 0.01
    obs = _obs(mighty, cop_left=(edge, w), f_left=weight)
    out = _cycle(s, mighty, (1.0, w), obs)  # 1 m ahead: clipped to the edge, where the CoP is
    assert out.tilt_left[1] == pytest.approx(0.0, abs=1e-12)
    for _ in range(50):
        out = _cycle(s, mighty, (1.0, w), _obs(mighty, cop_left=(0.0, w), f_left=weight))
    assert out.tilt_left[1] == pytest.approx(math.radians(2.0))


def test_an_unloaded_sole_returns_flat_at_its_time_constant(mighty):
    """With no force the tilt decays by dt / T a cycle."""
    s = _blend(mighty, foot_damping_gain=5.0, foot_damping_time=0.1)
    w = mighty.rail_half_width
    weight = mighty.mass * GRAVITY
    s.reset(_obs(mighty))
    for _ in range(20):
        _cycle(s, mighty, (0.02, w), _obs(mighty, cop_left=(0.0, w), f_left=weight))
    before = s.step(_command(mighty, (0.02, w)), _obs(mighty)).tilt_left[1]
    after = s.step(_command(mighty, (0.02, w)), _obs(mighty)).tilt_left[1]
    assert before > 0.0 and after == pytest.approx(before * (1.0 - 0.001 / 0.1))


def test_off_by_default_and_a_margin_larger_than_the_sole_is_an_error(mighty):
    """Gain 0 leaves the soles flat; a margin eating the whole sole is refused by name."""
    s = _blend(mighty)
    w = mighty.rail_half_width
    s.reset(_obs(mighty))
    out = _cycle(s, mighty, (0.03, w), _obs(mighty, cop_left=(0.0, w), f_left=50.0))
    assert out.tilt_left == (0.0, 0.0) and out.tilt_right == (0.0, 0.0)
    with pytest.raises(ParameterError, match="foot_damping_margin"):
        _blend(mighty, foot_damping_gain=1.0, foot_damping_margin=0.1)


def test_a_tilted_sole_pose_is_the_yaw_then_pitch_then_roll_rotation():
    """tilted(): Rz(yaw) Ry(pitch) Rx(roll), orthonormal; untilted it is the yaw rotation."""
    import numpy as np

    T = np.eye(4)
    tilted(Pose2(0.1, 0.2, 0.3), 0.05, (0.02, -0.04), T)
    R = T[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    c, s = math.cos(0.3), math.sin(0.3)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    cp, sp = math.cos(-0.04), math.sin(-0.04)
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    cr, sr = math.cos(0.02), math.sin(0.02)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    assert np.allclose(R, Rz @ Ry @ Rx) and tuple(T[:3, 3]) == (0.1, 0.2, 0.05)
    tilted(Pose2(0.0, 0.0, 0.3), 0.0, (0.0, 0.0), T)
    assert np.array_equal(T[:3, :3], Rz)
