"""Tests of the two-worlds mapping shared by the COM stages (controllers.com.frames)."""

from __future__ import annotations

import math

import pytest

from controllers.base import PlacedFeet
from controllers.com.frames import TwoWorlds, moved
from controllers.types import Foot, Observation, Pose2


def _obs(left: Pose2, right: Pose2, com=(0.05, -0.02), zmp=(0.04, -0.03)) -> Observation:
    return Observation(
        t=0.0,
        p_world_com=(com[0], com[1], 0.26),
        v_world_com=(0.1, 0.0, 0.0),
        T_world_left=left,
        T_world_right=right,
        z_left=0.0,
        z_right=0.0,
        contact_left=True,
        contact_right=True,
        p_world_zmp=zmp,
    )


def _placed(left: Pose2, right: Pose2) -> PlacedFeet:
    placed = PlacedFeet()
    placed.put(Foot.LEFT, left)
    placed.put(Foot.RIGHT, right)
    return placed


def test_target_is_commanded_relative_to_where_the_support_foot_was_placed():
    """A support foot slipped by (5 mm, 3 deg): the target keeps its pose relative to that foot."""
    placed_right = Pose2(0.1, -0.06, 0.2)
    measured_right = Pose2(0.105, -0.058, 0.2 + math.radians(3.0))
    worlds = TwoWorlds(_placed(Pose2(0.0, 0.06, 0.0), placed_right))
    obs = _obs(Pose2(0.0, 0.06, 0.0), measured_right)
    target = Pose2(0.2, 0.07, 0.3)
    commanded = worlds.target_to_commanded(obs, Foot.RIGHT, target)
    # the same pose in the support foot's frame, in both worlds
    lx, ly = measured_right.inverse_apply(target.x, target.y)
    cx, cy = placed_right.inverse_apply(commanded.x, commanded.y)
    assert (cx, cy) == pytest.approx((lx, ly), abs=1e-12)
    assert commanded.yaw - placed_right.yaw == pytest.approx(target.yaw - measured_right.yaw, abs=1e-12)
    # and back: the capture point and the swing foot reported in the measured world
    assert worlds.point_to_measured((commanded.x, commanded.y)) == pytest.approx((target.x, target.y))
    back, _ = worlds.swing_to_measured(commanded, (0.0, 0.0, 0.0))
    assert tuple(back) == pytest.approx(tuple(target))
    worlds.clear_support()
    assert worlds.point_to_measured((1.0, 2.0)) == (1.0, 2.0)


def test_measured_state_moves_with_the_stance_feet_and_maps_back():
    """Both feet offset by the same rigid shift: COM and CoP move with it; to_measured undoes it."""
    shift = Pose2(0.004, -0.002, 0.0)
    left, right = Pose2(0.0, 0.06, 0.1), Pose2(0.01, -0.06, 0.1)
    worlds = TwoWorlds(_placed(left, right))
    obs = _obs(moved(left, Pose2(0, 0, 0), shift), moved(right, Pose2(0, 0, 0), shift))
    m = worlds.measured_state(obs, swing=None)
    assert m.p_world_com[:2] == pytest.approx((0.05 - 0.004, -0.02 + 0.002), abs=1e-12)
    assert m.p_world_zmp == pytest.approx((0.04 - 0.004, -0.03 + 0.002), abs=1e-12)
    assert m.v_world_com == pytest.approx(obs.v_world_com)
    assert worlds.to_measured(obs, m.p_world_zmp) == pytest.approx(obs.p_world_zmp, abs=1e-12)


def test_measured_state_in_single_support_uses_the_support_foot_only():
    """With the left foot in the air only the right foot's offset moves the COM."""
    left, right = Pose2(0.0, 0.06, 0.0), Pose2(0.0, -0.06, 0.0)
    worlds = TwoWorlds(_placed(left, right))
    obs = _obs(Pose2(0.05, 0.08, 0.0), Pose2(0.003, -0.06, 0.0))
    m = worlds.measured_state(obs, swing=Foot.LEFT)
    assert worlds.stance_feet == (Foot.RIGHT,)
    assert m.p_world_com[0] == pytest.approx(0.05 - 0.003, abs=1e-12)
