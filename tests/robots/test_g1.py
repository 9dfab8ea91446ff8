"""Tests of the derived URDFs and of the optional Unitree G1 (example-robot-data)."""

from __future__ import annotations

import importlib.metadata
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import robots
from robots import RobotError, get_robot
from robots.derived_urdf import FrameLink, derived_urdf_text
from robots.mighty_model import URDF_PATH
from tests.conftest import needs_example_robot_data

G1_MASS = 33.3412  # [kg] the URDF's links plus the tiny inertials of the added frames


@pytest.fixture(scope="module")
def g1():
    """The G1 description (its derived URDF written to the cache)."""
    return get_robot("g1")


# --------------------------------------------------------------------------- derived URDFs
def test_frozen_joint_keeps_the_kinematics(tmp_path):
    """A joint frozen at an angle puts the links below where the movable joint at that angle does."""
    pin = pytest.importorskip("pinocchio")
    keep = tuple(j for j in robots.MIGHTY.joint_names if j != "left_knee")
    text = derived_urdf_text(URDF_PATH, URDF_PATH.parent, keep, {"left_knee": 0.7}, ())
    derived = tmp_path / "derived.urdf"
    derived.write_text(text)
    original = pin.buildModelFromUrdf(str(URDF_PATH))
    frozen = pin.buildModelFromUrdf(str(derived))
    assert frozen.nq == original.nq - 1
    q = pin.neutral(original)
    q[original.joints[original.getJointId("left_knee")].idx_q] = 0.7
    q[original.joints[original.getJointId("left_hip_pitch")].idx_q] = -0.3
    qf = pin.neutral(frozen)
    qf[frozen.joints[frozen.getJointId("left_hip_pitch")].idx_q] = -0.3
    d, df = original.createData(), frozen.createData()
    pin.framesForwardKinematics(original, d, q)
    pin.framesForwardKinematics(frozen, df, qf)
    M, Mf = d.oMf[original.getFrameId("left_foot")], df.oMf[frozen.getFrameId("left_foot")]
    np.testing.assert_allclose(Mf.homogeneous, M.homogeneous, atol=1e-9)
    assert sum(i.mass for i in frozen.inertias) == pytest.approx(sum(i.mass for i in original.inertias))


def test_added_frames_get_tiny_inertials_and_bad_parents_are_refused():
    """Added frame links carry a tiny inertial; a frame on a missing link is an error."""
    frames = (FrameLink("extra", "trunk", (0.0, 0.0, 0.1)),)
    root = ET.fromstring(
        derived_urdf_text(URDF_PATH, URDF_PATH.parent, robots.MIGHTY.joint_names, {}, frames)
    )
    link = next(link for link in root.findall("link") if link.get("name") == "extra")
    assert float(link.find("inertial/mass").get("value")) < 1e-3
    with pytest.raises(RobotError, match="no parent link"):
        derived_urdf_text(URDF_PATH, URDF_PATH.parent, (), {}, (FrameLink("x", "nope", (0, 0, 0)),))
    with pytest.raises(RobotError, match="not frozen"):
        derived_urdf_text(URDF_PATH, URDF_PATH.parent, robots.MIGHTY.joint_names, {"left_knee": 0.1}, ())


def test_unavailable_robot_names_the_install_command(monkeypatch):
    """Without example-robot-data, g1 is refused with the `pip install -e ".[robots]"` hint."""
    from robots import g1 as g1_module

    def missing(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(g1_module.importlib.metadata, "distribution", missing)
    with pytest.raises(RobotError, match=r'pip install -e "\.\[robots\]"'):
        g1_module.load_g1()
    monkeypatch.delitem(robots.ROBOTS, "g1", raising=False)
    monkeypatch.setitem(
        robots.UNAVAILABLE_ROBOTS, "g1", "needs example-robot-data: " + g1_module.INSTALL_HINT
    )
    with pytest.raises(RobotError, match=r"unavailable.*pip install"):
        get_robot("g1")


# --------------------------------------------------------------------------- G1
@needs_example_robot_data
def test_g1_derived_urdf(g1):
    """The derived URDF: 12 movable leg joints, the PlaCo frames, absolute meshes, inertial everywhere."""
    root = ET.parse(g1.urdf).getroot()
    movable = [j.get("name") for j in root.findall("joint") if j.get("type") != "fixed"]
    assert sorted(movable) == sorted(g1.joint_names) and len(movable) == 12
    links = {link.get("name"): link for link in root.findall("link")}
    for frame in ("trunk", "left_foot", "right_foot"):
        assert frame in links
    assert all(link.find("inertial") is not None for link in links.values())
    meshes = [m.get("filename") for m in root.iter("mesh")]
    assert meshes and all(not m.startswith("package://") for m in meshes)
    from pathlib import Path

    assert all(Path(m).is_file() for m in meshes)
    assert g1.urdf.parent != URDF_PATH.parent  # written to the cache, the package untouched


@needs_example_robot_data
def test_g1_in_pinocchio_mass_frames_and_posture(g1):
    """pinocchio: mass 33.34 kg, soles 0.035 m below the ankles, the bent posture near com_height."""
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(str(g1.urdf), pin.JointModelFreeFlyer())
    assert sum(i.mass for i in model.inertias) == pytest.approx(G1_MASS, abs=1e-3)
    assert g1.mass == pytest.approx(G1_MASS, abs=1e-3)
    data = model.createData()
    q = pin.neutral(model)
    for name, value in zip(g1.joint_names, g1.q_initial, strict=True):
        q[model.joints[model.getJointId(name)].idx_q] = value
    pin.framesForwardKinematics(model, data, q)
    com = pin.centerOfMass(model, data, q)
    left = data.oMf[model.getFrameId("left_foot")]
    ankle = data.oMi[model.getJointId("left_ankle_roll_joint")]
    assert ankle.translation[2] - left.translation[2] == pytest.approx(0.035, abs=1e-9)
    assert com[2] - left.translation[2] == pytest.approx(g1.com_height, abs=0.02)
    # the scale figures of the module: hip-pitch axis to sole with the legs straight
    q0 = pin.neutral(model)
    pin.framesForwardKinematics(model, data, q0)
    hip = data.oMi[model.getJointId("left_hip_pitch_joint")].translation
    assert hip[2] - data.oMf[model.getFrameId("left_foot")].translation[2] == pytest.approx(0.689, abs=1e-3)


@needs_example_robot_data
def test_g1_in_placo_and_pybullet(g1):
    """PlaCo loads it as a humanoid (trunk and feet frames) and PyBullet finds its meshes and its mass."""
    placo = pytest.importorskip("placo")
    pb = pytest.importorskip("pybullet")
    from workbench.quiet import silenced_fds as silenced

    with silenced():
        robot = placo.HumanoidRobot(str(g1.urdf))
    for frame in ("trunk", "left_foot", "right_foot"):
        T = robot.get_T_world_frame(frame)
        assert T.shape == (4, 4)
    assert robot.total_mass() == pytest.approx(G1_MASS, abs=1e-3)
    with silenced():
        cid = pb.connect(pb.DIRECT)
        try:
            body = pb.loadURDF(str(g1.urdf), flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
            masses = [pb.getDynamicsInfo(body, -1, physicsClientId=cid)[0]]
            names = set()
            for j in range(pb.getNumJoints(body, physicsClientId=cid)):
                masses.append(pb.getDynamicsInfo(body, j, physicsClientId=cid)[0])
                names.add(pb.getJointInfo(body, j, physicsClientId=cid)[12].decode())
        finally:
            pb.disconnect(physicsClientId=cid)
    assert sum(masses) == pytest.approx(G1_MASS, abs=1e-3)  # no link got PyBullet's default 1 kg
    assert {"left_foot", "right_foot", "trunk"} <= names
