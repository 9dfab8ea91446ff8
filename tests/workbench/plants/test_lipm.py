"""Tests of the reduced-model plant: exact integration, ZMP clipping, fall criteria."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers import build_locomotion
from controllers.geometry import contains, support_polygon
from controllers.types import Command, Phase, Pose2
from workbench.plants.lipm import LipmParams, LipmPlant


def _plant(mighty):
    plant = LipmPlant(LipmParams(), mighty, 0.001)
    w = mighty.rail_half_width
    return plant, plant.reset(Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0))


def _hold(obs, zmp):
    return Command(Phase.DOUBLE, obs.p_world_com, obs.v_world_com, zmp, obs.T_world_left, obs.T_world_right)


def test_integration_is_exact(mighty):
    """With a constant ZMP the COM follows x_Z + (x0 - x_Z) cosh(zeta t)."""
    plant, obs = _plant(mighty)
    x0 = obs.p_world_com[0]
    zmp = (x0 - 0.01, obs.p_world_com[1])
    for _ in range(300):
        obs = plant.step(_hold(obs, zmp), None)
    expected = zmp[0] + (x0 - zmp[0]) * math.cosh(mighty.zeta * 0.3)
    assert obs.p_world_com[0] == pytest.approx(expected, abs=1e-9)


def test_zmp_is_clipped_to_support(mighty):
    """A commanded ZMP outside the soles is applied at the nearest point of the hull."""
    plant, obs = _plant(mighty)
    obs = plant.step(_hold(obs, (1.0, 0.0)), None)
    assert obs.p_world_zmp == pytest.approx((mighty.sole.x_max, 0.0))


def test_push_changes_velocity_by_impulse_over_mass(mighty):
    """A push of J N s adds J / m to the COM velocity."""
    plant, obs = _plant(mighty)
    plant.push((1.1, -0.55), 0.1)
    obs = plant.step(_hold(obs, obs.p_world_zmp), None)
    assert obs.v_world_com[0] == pytest.approx(1.1 / mighty.mass, rel=1e-2)
    assert obs.v_world_com[1] == pytest.approx(-0.55 / mighty.mass, rel=1e-2)


def test_standing_still_does_not_fall(mighty):
    """Holding the ZMP under the COM for 3 s is no fall."""
    plant, obs = _plant(mighty)
    for _ in range(3000):
        obs = plant.step(_hold(obs, obs.p_world_com[:2]), None)
    assert not plant.fall.fell


def test_big_push_without_stepping_falls(mighty):
    """A push the ZMP cannot absorb makes the capture point leave: a stated fall."""
    plant, obs = _plant(mighty)
    plant.push((4.0, 0.0), 0.1)
    for _ in range(3000):
        obs = plant.step(_hold(obs, (obs.p_world_com[0], obs.p_world_com[1])), None)
        if plant.fall.fell:
            break
    assert plant.fall.fell
    assert plant.fall.reason == "capture_point_unrecoverable"


def test_small_push_is_absorbed_while_standing(mighty):
    """A small push with the paper's controller standing is absorbed without a fall."""
    from tests.conftest import goals_toml, run_lipm

    _, _, summary = run_lipm(
        "scenario.duration=3", goals_toml((0, 0, 0, 0)), "scenario.pushes=[{t=0.5,impulse=[0.3,0.0]}]"
    )
    assert not summary["fell"]


@settings(max_examples=12, deadline=None)
@given(
    st.floats(-0.8, 0.8),
    st.floats(-0.8, 0.8),
    st.floats(-180, 180),
    st.floats(-1.0, 1.0),
    st.floats(-1.0, 1.0),
)
def test_applied_zmp_always_in_support_polygon(mighty, gx, gy, gyaw, jx, jy):
    """Property: with any goal and push, every applied ZMP lies in the contact soles' hull."""
    dt = 0.001
    plant, obs = _plant(mighty)
    loco = build_locomotion("rail-zmp", {}, mighty, dt)
    loco.reset(obs)
    goal = Pose2(gx, gy, math.radians(gyaw))
    for k in range(2500):
        if k == 700:
            plant.push((jx, jy), 0.1)
        command = loco.step(obs, goal)
        left = plant.left if plant.contact_left else None
        right = plant.right if plant.contact_right else None
        if command.phase is Phase.LEFT_SUPPORT:
            right = None
        elif command.phase is Phase.RIGHT_SUPPORT:
            left = None
        poly = support_polygon(left, right, mighty.sole)
        obs = plant.step(command, None)
        assert contains(poly, *obs.p_world_zmp, margin=-1e-9)
        if plant.fall.fell:
            break
    assert plant.fall.reason != "feet_overlap"


@pytest.mark.parametrize(
    ("viability", "speed", "fell"), [("reach", 0.6, False), ("strict", 0.6, True), ("strict", 0.1, False)]
)
def test_strict_viability_fails_a_touchdown_with_the_capture_point_outside_both_soles(
    mighty, viability, speed, fell
):
    """With viability = strict a touchdown whose capture point is outside both soles is a fall."""
    plant = LipmPlant(LipmParams(viability=viability, viability_margin=0.005), mighty, 0.001)
    w = mighty.rail_half_width
    obs = plant.reset(Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0))
    plant.push((speed * mighty.mass, 0.0), 0.1)  # capture point moved forward by speed / zeta
    left = Pose2(0.0, w, 0.0)
    swing = Command(Phase.RIGHT_SUPPORT, obs.p_world_com, obs.v_world_com, obs.p_world_com[:2], left, left)
    obs = plant.step(swing, None)
    land = Command(
        Phase.RIGHT_SUPPORT, obs.p_world_com, obs.v_world_com, obs.p_world_com[:2], left, obs.T_world_right,
        touchdown=True,
    )  # fmt: skip
    plant.step(land, None)
    assert plant.fall.fell is fell
    if fell:
        assert plant.fall.reason == "capture_point_outside_at_touchdown"
