"""Tests of the stabilizer kinds: the state each plans from, and the correction each makes."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from controllers.params import ParameterError
from controllers.registry import STABILIZERS
from controllers.types import Command, Observation, Phase, Pose2


def _obs(mighty, t=0.0, com=(0.0, 0.0), vel=(0.0, 0.0), zmp=None, left=None, right=None):
    w = mighty.rail_half_width
    left = left or Pose2(0.0, w, 0.0)
    right = right or Pose2(0.0, -w, 0.0)
    return Observation(
        t, (com[0], com[1], mighty.com_height), (vel[0], vel[1], 0.0), left, right, 0.0, 0.0, True, True, zmp
    )


def _command(mighty, com=(0.0, 0.0), vel=(0.0, 0.0), zmp=(0.0, 0.0), phase=Phase.DOUBLE):
    w = mighty.rail_half_width
    return Command(
        phase, (com[0], com[1], mighty.com_height), (vel[0], vel[1], 0.0), zmp, Pose2(0.0, w, 0.0),
        Pose2(0.0, -w, 0.0),
    )  # fmt: skip


def _stabilizer(kind, mighty, **params):
    cls = STABILIZERS.get(kind)
    return cls(cls.Params(**params), mighty, 0.001)


def test_measured_plans_from_the_measured_state_and_passes_the_command(mighty):
    """measured: the plan starts from the observation; the command reaches the IK unchanged."""
    s = _stabilizer("measured", mighty)
    s.reset(_obs(mighty))
    state = s.planning_state(_obs(mighty, com=(0.01, -0.002), vel=(0.1, 0.02)))
    assert (state.x, state.y, state.vx, state.vy, state.measured) == (0.01, -0.002, 0.1, 0.02, True)
    out = s.step(_command(mighty, com=(0.0101, -0.002), zmp=(0.004, 0.001)), _obs(mighty, com=(0.01, -0.002)))
    assert out.p_world_com[:2] == (0.0101, -0.002) and out.p_world_zmp == (0.004, 0.001)


def test_reference_plans_from_the_last_command_whatever_is_measured(mighty):
    """reference: the state to plan from is the last command's COM state, not the observation."""
    s = _stabilizer("reference", mighty)
    s.reset(_obs(mighty))
    s.planning_state(_obs(mighty))
    s.step(_command(mighty, com=(0.003, 0.001), vel=(0.05, 0.0)), _obs(mighty))
    state = s.planning_state(_obs(mighty, com=(0.5, 0.5), vel=(1.0, 1.0)))
    assert (state.x, state.y, state.vx, state.vy, state.measured) == (0.003, 0.001, 0.05, 0.0, False)


def test_blend_pulls_the_reference_by_its_gain(mighty):
    """blend: the planning state moves blend_gain of the way from the reference to the measured state."""
    s = _stabilizer("blend", mighty, blend_gain=0.1)
    s.reset(_obs(mighty))
    s.planning_state(_obs(mighty))
    s.step(_command(mighty, com=(0.0, 0.0)), _obs(mighty))
    state = s.planning_state(_obs(mighty, com=(0.02, -0.01), vel=(0.2, 0.0)))
    assert (
        state.x == pytest.approx(0.002)
        and state.y == pytest.approx(-0.001)
        and state.vx == pytest.approx(0.02)
    )


def test_admittance_moves_the_com_target_against_the_zmp_error(mighty):
    """admittance: a desired ZMP ahead of the measured CoP moves the COM target back, at k dt per cycle."""
    s = _stabilizer("admittance", mighty, admittance_gain=0.5, admittance_leak=0.0)
    s.reset(_obs(mighty))
    s.planning_state(_obs(mighty))
    s.step(_command(mighty, zmp=(0.01, 0.0)), _obs(mighty))  # desired 1 cm ahead
    s.planning_state(_obs(mighty, zmp=(0.0, 0.0)))
    out = s.step(_command(mighty, zmp=(0.01, 0.0)), _obs(mighty))
    assert out.p_world_com[0] == pytest.approx(-0.5 * 0.001 * 0.01)
    assert out.p_world_com[1] == pytest.approx(0.0)


@pytest.mark.parametrize("gain", [1.5, 3.0])
def test_dcm_corrects_the_zmp_by_its_gain_times_the_dcm_error(mighty, gain):
    """dcm: a measured DCM 2 mm ahead of the reference moves the commanded ZMP K x 2 mm forward,
    and the COM target back by target_gain x 2 mm."""
    s = _stabilizer("dcm", mighty, dcm_gain=gain, dcm_filter_time=0.0, blend_gain=0.0, target_gain=0.1)
    s.reset(_obs(mighty))
    zeta = mighty.zeta
    state = s.planning_state(_obs(mighty, vel=(0.002 * zeta, 0.0)))  # DCM error 2 mm in x
    assert not state.measured and state.vx == 0.0  # the plan starts from the reference
    out = s.step(_command(mighty, com=(0.004, 0.0), zmp=(0.001, 0.0)), _obs(mighty))
    assert out.p_world_zmp[0] == pytest.approx(0.001 + gain * 0.002, abs=1e-12)
    assert out.p_world_zmp[1] == pytest.approx(0.0, abs=1e-12)
    assert out.p_world_com[0] == pytest.approx(0.004 - 0.1 * 0.002, abs=1e-12)
    assert out.p_world_com[1] == pytest.approx(0.0, abs=1e-12)


def test_dcm_blends_its_planning_state_and_bounds_the_target_offset(mighty):
    """dcm: the planning state is pulled towards the measured one by blend_gain; the target offset
    never exceeds correction_limit, however large the error."""
    s = _stabilizer(
        "dcm", mighty, dcm_filter_time=0.0, blend_gain=0.1, target_gain=1.0, correction_limit=0.002
    )
    s.reset(_obs(mighty))
    state = s.planning_state(_obs(mighty, com=(0.02, 0.0), vel=(0.2, 0.0)))
    assert state.x == pytest.approx(0.002) and state.vx == pytest.approx(0.02)
    out = s.step(_command(mighty, com=(0.002, 0.0)), _obs(mighty))
    assert out.p_world_com[0] == pytest.approx(0.002 - 0.002)  # the ZMP moved forward: the target back


def test_dcm_saturates_the_zmp_into_the_support_polygon(mighty):
    """dcm: a large DCM error in single support puts the ZMP on the support sole's edge, minus the margin."""
    s = _stabilizer("dcm", mighty, dcm_gain=3.0, dcm_filter_time=0.0, zmp_margin=0.005)
    w = mighty.rail_half_width
    s.reset(_obs(mighty))
    s.planning_state(_obs(mighty, vel=(0.1 * mighty.zeta, 0.0)))  # 10 cm ahead
    command = _command(mighty, com=(0.0, w), zmp=(0.0, w), phase=Phase.LEFT_SUPPORT)
    out = s.step(command, _obs(mighty))
    assert out.p_world_zmp[0] == pytest.approx(mighty.sole.x_max - 0.005)
    assert out.p_world_zmp[1] == pytest.approx(w)


def test_stance_relative_reads_the_com_relative_to_a_slipped_foot(mighty):
    """A stance seen 1 cm forward of where it was put down reads the COM 1 cm back (the IK's world)."""
    s = _stabilizer("measured", mighty)
    s.reset(_obs(mighty))
    s.planning_state(_obs(mighty))
    s.step(_command(mighty), _obs(mighty))
    w = mighty.rail_half_width
    slipped = _obs(mighty, com=(0.01, 0.0), left=Pose2(0.01, w, 0.0), right=Pose2(0.01, -w, 0.0))
    assert s.planning_state(slipped).x == pytest.approx(0.0, abs=1e-12)
    raw = _stabilizer("measured", mighty, stance_relative=False)
    raw.reset(_obs(mighty))
    assert raw.planning_state(slipped).x == pytest.approx(0.01)


def test_momentum_compensation_needs_measured_joints(mighty):
    """momentum_gain > 0 on a plant without joint states is a clear parameter error."""
    s = _stabilizer("blend", mighty, momentum_gain=1.0)
    s.reset(_obs(mighty))
    with pytest.raises(
        ParameterError, match="momentum_gain > 0 needs a plant that measures the joint states"
    ):
        s.planning_state(_obs(mighty))


def test_momentum_offset_reaches_the_planning_state(mighty):
    """With the legs moving, the planning state carries the CoP offset -dL/dt / (m g), bounded."""
    import numpy as np

    s = _stabilizer("blend", mighty, momentum_gain=1.0, momentum_limit=0.03)
    obs = _obs(mighty)
    n = len(mighty.joint_names)
    q0 = np.array(mighty.q_initial)
    s.reset(replace(obs, q_joints=q0, dq_joints=np.zeros(n)))
    offsets = []
    for k in range(60):  # the right hip swings forward faster and faster
        dq = np.zeros(n)
        dq[mighty.joint_names.index("right_hip_pitch")] = -0.1 * k
        q = q0 + dq * 0.001
        state = s.planning_state(replace(obs, t=k * 0.001, q_joints=q, dq_joints=dq))
        offsets.append(state.zmp_offset)
    assert max(math.hypot(*o) for o in offsets) > 1e-4
    assert all(abs(c) <= 0.03 for o in offsets for c in o)
