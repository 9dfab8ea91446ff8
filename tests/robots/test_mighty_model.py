"""Tests of the bundled robot's full model: the generated URDF and its consistency."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import pytest

from robots import get_robot
from robots.mighty_model import DIMENSIONS, JOINT_NAMES, URDF_PATH, box_inertia, cylinder_inertia, urdf_text


@pytest.fixture(scope="module")
def urdf():
    """The committed URDF, parsed."""
    return ET.parse(URDF_PATH).getroot()


def test_committed_urdf_is_the_generator_output():
    """robots/data/mighty.urdf equals what robots/mighty_model.py writes (regenerate it)."""
    assert URDF_PATH.read_text() == urdf_text(DIMENSIONS)


def test_every_link_has_an_inertial_and_the_mass_is_the_robots(urdf, mighty):
    """Every link carries an <inertial>, and the masses add up to the description's mass."""
    links = urdf.findall("link")
    assert all(link.find("inertial") is not None for link in links)
    total = sum(float(link.find("inertial/mass").get("value")) for link in links)
    assert total == pytest.approx(mighty.mass, abs=1e-3)
    assert mighty.mass == pytest.approx(5.5, abs=1e-9)


def test_legs_are_not_massless(urdf):
    """Each leg weighs a realistic share (over 20 %) of the robot."""
    masses = {
        link.get("name"): float(link.find("inertial/mass").get("value")) for link in urdf.findall("link")
    }
    left = sum(m for name, m in masses.items() if name.startswith("left_"))
    assert 0.2 < left / sum(masses.values()) < 0.35


def test_joints_have_position_torque_and_velocity_limits(urdf):
    """The 12 actuated joints are revolute with lower < upper, effort and velocity > 0."""
    joints = {j.get("name"): j for j in urdf.findall("joint") if j.get("type") == "revolute"}
    assert sorted(joints) == sorted(JOINT_NAMES)
    for joint in joints.values():
        limit = joint.find("limit")
        assert float(limit.get("lower")) < float(limit.get("upper"))
        assert float(limit.get("effort")) > 0 and float(limit.get("velocity")) > 0


def test_foot_frames_lie_on_the_soles_below_the_ankles():
    """With the legs straight, the foot frames are ankle_height below the ankle, the trunk on top."""
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(str(URDF_PATH), pin.JointModelFreeFlyer())
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    for side, sign in (("left", 1.0), ("right", -1.0)):
        foot = data.oMf[model.getFrameId(f"{side}_foot")].translation
        ankle = data.oMi[model.getJointId(f"{side}_ankle_roll")].translation
        assert foot[0] == pytest.approx(ankle[0]) and foot[1] == pytest.approx(ankle[1])
        assert ankle[2] - foot[2] == pytest.approx(DIMENSIONS.ankle_height)
        assert foot[1] == pytest.approx(sign * DIMENSIONS.hip_half_width)
        assert -foot[2] == pytest.approx(DIMENSIONS.leg_length)
    assert model.existFrame("trunk")


def test_reduced_model_parameters_come_from_the_dimensions(mighty):
    """COM height, sole, rail half-width and reach of the description are the model's."""
    assert mighty.com_height == DIMENSIONS.com_height
    assert (mighty.sole.x_min, mighty.sole.x_max) == (DIMENSIONS.sole_x_min, DIMENSIONS.sole_x_max)
    assert mighty.sole.width == pytest.approx(2 * DIMENSIONS.sole_half_width)
    assert mighty.rail_half_width == DIMENSIONS.rail_half_width
    assert mighty.leg_reach == pytest.approx(math.sqrt(0.312**2 - 0.26**2))
    assert mighty.urdf == URDF_PATH and mighty.joint_names == JOINT_NAMES
    assert len(mighty.q_initial) == 12 and mighty.q_initial[3] > 0.3  # knees bent


def test_shape_inertias():
    """Box and cylinder inertias match the closed forms."""
    assert box_inertia(12.0, (1.0, 2.0, 3.0)) == pytest.approx((13.0, 10.0, 5.0))
    assert cylinder_inertia(2.0, 1.0, 3.0) == pytest.approx((2.0, 2.0, 1.0))


def test_description_rejects_a_posture_of_the_wrong_size():
    """q_initial must have one value per joint."""
    import dataclasses

    from robots import RobotError

    with pytest.raises(RobotError, match="q_initial"):
        dataclasses.replace(get_robot("mighty"), q_initial=(0.0,))
