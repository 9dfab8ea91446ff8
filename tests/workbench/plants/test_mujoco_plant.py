"""Tests of the mujoco plant: the generated model, standing, a short walk, pushes, a missing install."""

from __future__ import annotations

import math
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("placo")

from controllers.types import Command, Phase  # noqa: E402
from robots import get_robot  # noqa: E402
from tests.conftest import needs_example_robot_data  # noqa: E402
from workbench.config import load_config  # noqa: E402
from workbench.errors import ConfigError  # noqa: E402
from workbench.loop import TRACE_COLUMNS, build_stages, initial_stance, simulate  # noqa: E402
from workbench.metrics import summarize  # noqa: E402
from workbench.paths import resolve_config  # noqa: E402
from workbench.plants.mujoco_plant import MujocoParams, mjcf_from_urdf  # noqa: E402

STAND = ["plant.kind=mujoco", "scenario.duration=2", "scenario.goals=[{t=0,x=0,y=0,yaw=0}]"]


def test_the_model_is_generated_from_the_urdf():
    """The MJCF of the URDF has a free root, a floor, and a position and a velocity servo per joint."""
    robot = get_robot("mighty")
    root = ET.fromstring(mjcf_from_urdf(robot, MujocoParams()))
    assert root.find("worldbody/body/freejoint") is not None
    assert root.find("worldbody/geom[@type='plane']") is not None
    assert (
        len(root.findall("actuator/position"))
        == len(robot.joint_names)
        == len(root.findall("actuator/velocity"))
    )
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    assert model.nq == 7 + len(robot.joint_names) and model.opt.timestep == pytest.approx(0.001)
    assert sum(model.body_mass) == pytest.approx(robot.mass, rel=0.02)


def test_the_contact_parameters_reach_every_geom_of_the_model():
    """The contact time constant and damping ratio set every geom's solref; a torsional friction
    makes every contact condim 4, none keeps MuJoCo's condim 3."""
    robot = get_robot("mighty")
    default = mujoco.MjModel.from_xml_string(mjcf_from_urdf(robot, MujocoParams()))
    assert set(default.geom_condim.tolist()) == {3}
    assert default.geom_solref.tolist() == [[0.02, 1.0]] * default.ngeom  # MuJoCo's own default
    params = MujocoParams(contact_time_constant=0.005, contact_damping_ratio=0.8, torsional_friction=0.004)
    model = mujoco.MjModel.from_xml_string(mjcf_from_urdf(robot, params))
    assert set(model.geom_condim.tolist()) == {4}
    assert model.geom_solref.ravel() == pytest.approx([0.005, 0.8] * model.ngeom)
    assert model.geom_friction[:, 1] == pytest.approx([0.004] * model.ngeom)


def test_a_contact_time_constant_below_twice_the_step_is_refused():
    """MuJoCo would raise a time constant below 2 dt to 2 dt without a word: the plant refuses it,
    naming the value and the bound."""
    named = r"contact_time_constant = 0.0015 s is below twice the step \(2 x dt = 0.002 s\)"
    with pytest.raises(ConfigError, match=named):
        build_stages(load_config(None, [*STAND, "plant.contact_time_constant=0.0015"]))


def _standing(obs) -> Command:
    """The command of a robot standing where ``obs`` has it (the plants read only the joint targets)."""
    return Command(
        Phase.DOUBLE,
        obs.p_world_com,
        (0.0, 0.0, 0.0),
        obs.p_world_com[:2],
        obs.T_world_left,
        obs.T_world_right,
    )


def test_standing_the_cop_is_under_the_com_and_the_force_is_the_weight():
    """Holding the standing posture 1 s: the measured CoP sits under the COM, the feet carry the weight."""
    config = load_config(None, STAND)
    plant, _, _, _ = build_stages(config)
    try:
        obs = plant.reset(*initial_stance(config))
        targets = plant._q_target_prev.copy()
        for _ in range(1000):
            obs = plant.step(_standing(obs), targets)
        assert not plant.fall.fell
        assert obs.contact_left and obs.contact_right
        assert plant.total_normal_force == pytest.approx(plant.weight_n, rel=0.02)
        assert math.dist(obs.p_world_zmp, obs.p_world_com[:2]) < 0.003
    finally:
        plant.close()


@pytest.mark.parametrize("robot", ["mighty", pytest.param("g1", marks=needs_example_robot_data)])
def test_the_measured_com_is_the_whole_robots(robot):
    """At reset the measured COM is the kinematic model's (pinocchio's, through PlaCo) and the feet
    sit where they were asked, on a robot whose trunk frame is the root link (mighty) and on one
    where it is a massless frame fixed on the pelvis (G1: it measured that frame's own subtree,
    the pelvis origin, 57 mm behind and 68 mm above the COM, and fell at once)."""
    config = load_config(None, [*STAND, f"robot.kind={robot}"])
    plant, _, _, _ = build_stages(config)
    try:
        left, right = initial_stance(config)
        obs = plant.reset(left, right)
        p_model = plant._kinematics.model.com_world()
        assert math.dist(obs.p_world_com, p_model) < 1e-4
        assert math.dist(obs.T_world_left[:2], left[:2]) < 1e-4
        assert math.dist(obs.T_world_right[:2], right[:2]) < 1e-4
    finally:
        plant.close()


@pytest.mark.parametrize(
    "settings",
    [[], ["plant.torsional_friction=0.004"], ['plant.cone="elliptic"']],
    ids=["pyramidal-condim3", "pyramidal-condim4", "elliptic"],
)
def test_the_normal_forces_read_at_once_are_mujocos_own(settings):
    """Every contact's normal force, read from the constraint forces in one go, equals the first
    entry of ``mj_contactForce``, contact by contact, while the robot rocks on its feet."""
    config = load_config(None, [*STAND, *settings])
    plant, _, _, _ = build_stages(config)
    try:
        command = _standing(plant.reset(*initial_stance(config)))
        targets = plant._q_target_prev.copy()
        f6 = np.zeros(6)
        compared = 0
        for k in range(300):
            targets[0] = plant._q_target_prev[0] + 0.05 * math.sin(0.05 * k)  # a hip sways
            plant.step(command, targets)
            data = plant.data
            if not data.ncon:
                continue
            normals = plant._normal_forces(data.contact)
            for i in range(data.ncon):
                mujoco.mj_contactForce(plant.model, data, i, f6)
                assert normals[i] == f6[0]  # the same sum, in the same order: equal, not close
                compared += 1
        assert compared > 300
    finally:
        plant.close()


def test_rail_zmp_walks_forward_and_turns():
    """rail-zmp with the mujoco profile walks 0.3 m forward with a 15 deg turn and stops at the goal."""
    config = load_config(
        None, ["plant.kind=mujoco", "scenario.duration=5", "scenario.goals=[{t=0,x=0.3,y=0.05,yaw=15}]"]
    )
    assert config.profile == "mujoco-mighty" and config.ik.kind == "placo"
    summary = summarize(simulate(config), config)
    assert summary["outcome"] == "reached", summary["outcome_reason"]
    assert summary["stats"]["max_trunk_tilt_deg"] < 5.0
    assert summary["zmp_tracking_rms_m"] < 0.04


def test_a_hard_push_topples_the_robot():
    """A 4 N s sideways push on the standing robot ends in a fall, detected as on pybullet."""
    config = load_config(
        None, [*STAND, "scenario.duration=3", "scenario.pushes=[{t=0.5,impulse=[0,4],duration=0.1}]"]
    )
    summary = summarize(simulate(config), config)
    assert summary["fell"] and summary["fall_reason"].split(":")[0] in (
        "trunk_tilted",
        "trunk_low",
        "link_on_ground",
    )


def test_without_mujoco_the_plant_is_unavailable_with_the_install_hint():
    """With the mujoco package hidden, plant.kind=mujoco is a one-line error naming the extra."""
    code = (
        "import sys; sys.modules['mujoco'] = None\n"
        "from workbench.cli import main\n"
        "sys.exit(main(['run', '--set', 'plant.kind=mujoco', '--no-plots']))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "mujoco" in lines[0] and ".[mujoco]" in lines[0], proc.stderr


def test_herdt_mpc_stands_at_its_goal_without_drifting():
    """herdt-mpc on mujoco, 5 s standing after a 0.1 m walk: the COM stays between the soles (0.7 mm
    from their middle; a zero standing velocity reference let it drift 106 mm away by then)."""
    config = load_config(
        None,
        [
            "plant.kind=mujoco", "locomotion.kind=herdt-mpc", "scenario.duration=7",
            "scenario.stop_when_settled=0", "scenario.goals=[{t=0,x=0.1,y=0,yaw=0}]",
        ],
    )  # fmt: skip
    result = simulate(config)
    summary = summarize(result, config)
    assert summary["outcome"] == "reached", summary["outcome_reason"]
    sole = get_robot("mighty").sole
    trace = result.trace
    col = {name: i for i, name in enumerate(TRACE_COLUMNS)}
    last = trace[-1]
    middle_x = 0.5 * (last[col["left_x"]] + last[col["right_x"]]) + 0.5 * (sole.x_min + sole.x_max)
    middle_y = 0.5 * (last[col["left_y"]] + last[col["right_y"]])
    assert math.hypot(last[col["com_x"]] - middle_x, last[col["com_y"]] - middle_y) < 0.005


@needs_example_robot_data
def test_g1_walks_paper_a_under_its_profile():
    """G1 on mujoco takes mujoco-g1 (its servo and a stiffer contact) and reaches paper_a without
    a fall (under mighty's servo and MuJoCo's contact it fell at the first or second step)."""
    config = load_config(resolve_config("paper_a"), ["plant.kind=mujoco", "robot.kind=g1"])
    assert config.profile == "mujoco-g1" and config.plant.params.position_gain == 10000.0
    summary = summarize(simulate(config), config)
    assert summary["outcome"] == "reached", summary["outcome_reason"]
    assert summary["stats"]["max_trunk_tilt_deg"] < 10.0
