"""The forward-dynamics plant ``mujoco``: the robot's URDF in MuJoCo at 1 kHz (the extra ``mujoco``).

The model is generated from the robot's URDF, untouched: MuJoCo's own URDF compiler reads it
(visual geometry discarded, static bodies kept so that the sole frames stay bodies, inertias
balanced), the compiled model is written out as MJCF, and the root link is given a free
joint; a floor plane and one position servo per actuated joint are added
(:func:`mjcf_from_urdf`). Each servo applies

    tau = kp (q_target - q) + kv (qd_target - qd)

clamped to the URDF effort (MuJoCo's ``actuatorfrcrange`` of the joint), the target velocity
being the targets' finite difference (``feedforward_velocity``), as the ``pybullet`` plant's
servo; ``kp`` and ``kv`` are chosen to give the step response of PyBullet's servo
(``benchmarks/servo_step.py``). The robot starts as on ``pybullet``: the knee-bent posture of
the ``placo`` IK, its feet at the poses given to :meth:`reset`.

What the controllers read comes from the simulator, after each step:

- the trunk pose (the free joint), the joint positions and velocities;
- the COM and its velocity: ``subtree_com`` and ``subtree_linvel`` of the root body;
- the feet poses and sole heights: the ``left_foot`` / ``right_foot`` bodies of the URDF;
- the measured ZMP: the centre of pressure of the contact forces between the robot and the
  floor (``mj_contactForce``, the normal component, at each contact's position);
- the feet in contact: those carrying more than ``contact_force`` of normal force.

Fall criterion, push and keyframes are the ``pybullet`` plant's: ``trunk_low``,
``trunk_tilted``, ``link_on_ground:<body>``; a push is a horizontal force ``impulse /
duration`` at the trunk's COM (``xfrc_applied``); keyframes record the trunk's inertial frame
and the joints every ``keyframe_period``, in the ``pybullet`` plant's convention.
"""

from __future__ import annotations

import math
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controllers.arrays import contiguous_index
from controllers.ik.placo_ik import PlacoIkParams, WholeBodyKinematics
from controllers.params import ParameterError, param
from controllers.types import Command, Observation, Pose2
from robots import GRAVITY, RobotDescription
from workbench.errors import RunError
from workbench.plants.base import PLANTS, FallStatus, Plant
from workbench.quiet import silenced_fds

try:
    import mujoco
except ModuleNotFoundError as exc:  # pragma: no cover - the optional extra
    if exc.name == "mujoco":
        raise ModuleNotFoundError(
            'the mujoco plant needs MuJoCo: pip install -e ".[mujoco]"', name="mujoco"
        ) from None
    raise

COMPILER = '<mujoco><compiler discardvisual="true" fusestatic="false" balanceinertia="true"/></mujoco>'


@dataclass(frozen=True)
class MujocoParams:
    """Parameters of the MuJoCo plant."""

    dt: float = param(0.001, "s", "simulation step, equal to the control cycle", ge=1e-4, le=0.01)
    position_gain: float = param(3000.0, "N m/rad", "stiffness kp of the joints' position servos", gt=0.0)
    velocity_gain: float = param(10.0, "N m s/rad", "damping kv of the servos on the velocity error", ge=0.0)
    feedforward_velocity: bool = param(
        True, "-", "servo towards the targets' finite-difference velocity, else towards rest"
    )
    lateral_friction: float = param(1.0, "-", "friction coefficient of the floor and soles", gt=0.0)
    contact_time_constant: float = param(
        0.02, "s", "time constant of the contacts' spring-damper (MuJoCo's solref[0]; its default)", gt=0.0
    )
    contact_damping_ratio: float = param(
        1.0, "-", "damping ratio of the contacts' spring-damper (MuJoCo's solref[1])", gt=0.0
    )
    torsional_friction: float = param(
        0.0,
        "m",
        "torsional friction of a contact about its normal (0: none, MuJoCo's condim 3; > 0: condim 4)",
        ge=0.0,
    )
    solver_iterations: int = param(100, "-", "MuJoCo constraint solver iterations per step", gt=0)
    armature: float = param(
        0.005, "kg m^2", "rotor inertia added to every actuated joint (a geared servo's)", ge=0.0
    )
    cone: str = param("pyramidal", "-", "MuJoCo friction cone", choices=("pyramidal", "elliptic"))
    contact_force: float = param(1.0, "N", "a foot is in contact above this normal force", ge=0.0)
    min_trunk_height: float = param(0.17, "m", "fall when the trunk origin is lower", gt=0.0)
    max_trunk_tilt: float = param(35.0, "deg", "fall when the trunk tilts more", gt=0.0, le=90.0)
    keyframe_period: float = param(0.05, "s", "period of the recorded poses (for snapshots)", gt=0.0)


def mjcf_from_urdf(robot: RobotDescription, params: MujocoParams, fixed_base: bool = False) -> str:
    """The MJCF of the robot's URDF (MuJoCo's compiler), with a free joint, a floor and servos.

    Args:
        robot: description with a URDF and ``joint_names``.
        params: the plant's parameters (time step, friction, servo gains).
        fixed_base: keep the root link fixed to the world (for a servo's step response).
    """
    assert robot.urdf is not None, f"robot {robot.name!r} has no URDF"
    text = Path(robot.urdf).read_text()
    start = text.index("<robot")
    end = text.index(">", start) + 1
    # a folder of this call's own: a fixed name under /tmp was shared by the processes of a
    # parallel bench (or test run), which read each other's models
    with silenced_fds(), tempfile.TemporaryDirectory(prefix="workbench-mjcf-") as folder:
        compiled = mujoco.MjModel.from_xml_string(text[:end] + COMPILER + text[end:])
        path = Path(folder) / f"{robot.name}.xml"
        mujoco.mj_saveLastXML(str(path), compiled)
        root = ET.fromstring(path.read_text())
    option = ET.SubElement(root, "option")
    option.set("timestep", repr(params.dt))
    option.set("iterations", str(params.solver_iterations))
    option.set("integrator", "implicitfast")
    option.set("cone", params.cone)
    world = root.find("worldbody")
    assert world is not None, "MuJoCo's URDF compiler wrote no worldbody"
    trunk = world.find("body")
    assert trunk is not None, "MuJoCo's URDF compiler wrote no body"
    if not fixed_base:
        free = ET.Element("freejoint", {"name": "root"})
        trunk.insert(0, free)
    torsion = params.torsional_friction
    friction = f"{params.lateral_friction:g} {torsion if torsion > 0.0 else 0.005:g} 0.0001"
    contact = {
        "friction": friction,
        "condim": "4" if torsion > 0.0 else "3",
        "solref": f"{params.contact_time_constant:g} {params.contact_damping_ratio:g}",
    }
    for geom in root.iter("geom"):
        for key, value in contact.items():
            geom.set(key, value)
    floor = ET.Element("geom", {"name": "floor", "type": "plane", "size": "5 5 0.1", **contact})
    world.insert(0, floor)
    for joint in root.iter("joint"):
        if joint.get("name") in robot.joint_names and params.armature > 0.0:
            joint.set("armature", repr(params.armature))
    actuators = ET.SubElement(root, "actuator")
    for name in robot.joint_names:
        ET.SubElement(
            actuators, "position", {"name": f"{name}_pos", "joint": name, "kp": repr(params.position_gain)}
        )
        ET.SubElement(
            actuators, "velocity", {"name": f"{name}_vel", "joint": name, "kv": repr(params.velocity_gain)}
        )
    return ET.tostring(root, encoding="unicode")


def root_body(model: Any) -> int:
    """The body of the URDF's root link in a model from :func:`mjcf_from_urdf` (the world's child)."""
    return next(b for b in range(1, model.nbody) if model.body_parentid[b] == 0)


class MujocoPlant(Plant):
    """The robot's URDF in MuJoCo: position-servoed joints, measured COM, CoP and contacts."""

    Params = MujocoParams
    summary = "MuJoCo forward dynamics, position-servoed joints, measured COM/CoP/contacts (extra mujoco)"
    takes_joint_targets = True
    default_ik = "placo"
    records_poses = True

    def __init__(self, params: MujocoParams, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        if robot.urdf is None or not robot.joint_names:
            raise RunError(f"robot {robot.name!r} has no full model; the mujoco plant needs a URDF")
        if params.contact_time_constant < 2.0 * params.dt:
            raise ParameterError(
                f"contact_time_constant = {params.contact_time_constant} s is below twice the step "
                f"(2 x dt = {2.0 * params.dt:g} s), which MuJoCo would silently raise it to"
            )
        self.model = mujoco.MjModel.from_xml_string(mjcf_from_urdf(robot, params))
        self.data = mujoco.MjData(self.model)
        model = self.model
        # the floating base (the URDF's root link, the free joint's body): the robot's COM is its
        # subtree's, pushes act on it; the trunk frame's body, for the fall criteria (on mighty
        # the same body; on G1 a massless frame fixed on the pelvis, its own subtree)
        self._base = root_body(model)
        names = {model.body(b).name for b in range(model.nbody)}
        self._trunk = model.body(robot.trunk_frame).id if robot.trunk_frame in names else self._base
        self._floor = model.geom("floor").id
        joints = [model.joint(name) for name in robot.joint_names]
        self._qpos = contiguous_index([int(j.qposadr[0]) for j in joints])
        self._qvel = contiguous_index([int(j.dofadr[0]) for j in joints])
        n = len(joints)
        self._ctrl_pos = np.arange(0, 2 * n, 2)
        self._ctrl_vel = np.arange(1, 2 * n, 2)
        # views of the simulator's arrays, read and written in place every cycle
        data = self.data
        self._ctrl_q = data.ctrl[0 : 2 * n : 2]
        self._ctrl_dq = data.ctrl[1 : 2 * n : 2]
        self._dq_target = np.zeros(n)
        self._xpos, self._xmat, self._qpos_all, self._qvel_all = data.xpos, data.xmat, data.qpos, data.qvel
        self._subtree_com, self._subtree_linvel = data.subtree_com, data.subtree_linvel
        self._feet = [model.body(name).id for name in robot.foot_frames]
        # the bodies carrying the soles: the parents of the sole-frame bodies
        self._foot_bodies = {int(model.body_parentid[b]): side for side, b in enumerate(self._feet)}
        self._geom_body = model.geom_bodyid.tolist()
        # per geom: the foot whose sole it carries (0 left, 1 right), -1 for any other body
        self._geom_foot = [self._foot_bodies.get(b, -1) for b in self._geom_body]
        self._body_names = {b: model.body(b).name for b in range(model.nbody)}
        self._p_base_inertial = model.body_ipos[self._base].copy()  # inertial frame in the base frame
        self._max_tilt = params.max_trunk_tilt
        # a contact's rows summed into its normal force: its pyramid edges, or the elliptic cone's first
        condim = 4 if params.torsional_friction > 0.0 else 3
        self._pyramid_edges = 2 * (condim - 1) if params.cone == "pyramidal" else 1
        self._kinematics: WholeBodyKinematics | None = None
        self.sub_timings_ns = {"physics": 0}
        self._push_end = 0.0
        self._pushing = False
        self.t = 0.0
        self.max_tilt_rad = 0.0
        self._q_target_prev = np.zeros(n)
        self.weight_n = float(np.sum(model.body_mass)) * GRAVITY

    # ------------------------------------------------------------------ reset
    def reset(self, T_world_left: Pose2, T_world_right: Pose2) -> Observation:
        if self._kinematics is None:
            with silenced_fds():
                self._kinematics = WholeBodyKinematics(self.robot, PlacoIkParams(), self.dt)
        kin = self._kinematics
        err = kin.stand(T_world_left, T_world_right)
        if err > 1e-4:
            raise RunError(f"mujoco plant: no standing posture for the feet given (error {err:.2e} m)")
        model, data = self.model, self.data
        T_base = kin.model.get_T_world_frame(model.body(self._base).name)  # the free joint's pose
        q_joints = np.array(kin.q_joints)
        mujoco.mj_resetData(model, data)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T_base[:3, :3]).ravel())  # w, x, y, z
        data.qpos[0:3] = T_base[:3, 3]
        data.qpos[3:7] = quat
        data.qpos[self._qpos] = q_joints
        data.ctrl[self._ctrl_pos] = q_joints
        data.ctrl[self._ctrl_vel] = 0.0
        mujoco.mj_forward(model, data)
        self._q_target_prev[:] = q_joints
        self.t = 0.0
        self.fall = FallStatus()
        self.keyframes = []
        self._pushing = False
        data.xfrc_applied[:] = 0.0
        self.max_tilt_rad = 0.0
        self._next_keyframe = 0.0
        contacts = self._contacts()
        mujoco.mj_step1(model, data)
        return self._observe(contacts)

    # ------------------------------------------------------------------ stepping
    def push(self, impulse: tuple[float, float], duration: float) -> None:
        self.data.xfrc_applied[self._base, 0:3] = (impulse[0] / duration, impulse[1] / duration, 0.0)
        self._pushing = True
        self._push_end = self.t + duration

    def step(self, command: Command, q_targets: np.ndarray | None) -> Observation:
        """One ``mj_step``, split: its second half (actuation, constraints, integration) now, and
        the first half of the next one (kinematics, COM, collisions) once the contacts of this
        one are read, so that the observation reads the kinematics of the new state computed
        once. Both halves count as physics."""
        if q_targets is None:
            raise RunError("mujoco plant: needs joint targets (an IK stage such as 'placo')")
        model, data = self.model, self.data
        self._ctrl_q[:] = q_targets
        if self.params.feedforward_velocity:
            previous = self._q_target_prev
            np.divide(np.subtract(q_targets, previous, out=self._dq_target), self.dt, out=self._ctrl_dq)
            previous[:] = q_targets
        if self._pushing and self.t >= self._push_end - 1e-12:
            data.xfrc_applied[self._base] = 0.0
            self._pushing = False
        clock = time.perf_counter_ns
        t0 = clock()
        mujoco.mj_step2(model, data)
        t1 = clock()
        contacts = self._contacts()
        t2 = clock()
        mujoco.mj_step1(model, data)
        self.sub_timings_ns["physics"] = (t1 - t0) + (clock() - t2)
        self.t += self.dt
        return self._observe(contacts)

    # ------------------------------------------------------------------ observation
    def _contacts(self) -> tuple:
        """Normal force on each foot, CoP (None without contact), a body other than the feet on the
        floor, and each foot's CoP (None without contact).

        From the contacts of the last step, with its forces (before the next step's
        collision detection replaces them).
        """
        data = self.data
        fl = fr = lx = ly = rx = ry = 0.0  # per foot: sum fn, fn x, fn y
        fx = fy = ftot = 0.0
        other = None
        if data.ncon:
            floor, geom_foot = self._floor, self._geom_foot
            contact = data.contact
            geom1, geom2, positions = contact.geom1.tolist(), contact.geom2.tolist(), contact.pos.tolist()
            normals = self._normal_forces(contact)
            for g1, g2, fn, (px, py, _) in zip(geom1, geom2, normals, positions, strict=True):
                if g1 == floor:
                    geom = g2
                elif g2 == floor:
                    geom = g1
                else:
                    continue
                if fn <= 0.0:
                    continue
                foot = geom_foot[geom]
                if foot < 0:
                    other = self._geom_body[geom]
                    continue
                if foot == 0:
                    fl += fn
                    lx += fn * px
                    ly += fn * py
                else:
                    fr += fn
                    rx += fn * px
                    ry += fn * py
                fx += fn * px
                fy += fn * py
                ftot += fn
        self.total_normal_force = ftot
        return (
            fl,
            fr,
            (fx / ftot, fy / ftot) if ftot > 0.0 else None,
            other,
            (lx / fl, ly / fl) if fl > 0.0 else None,
            (rx / fr, ry / fr) if fr > 0.0 else None,
        )

    def _normal_forces(self, contact: Any) -> list[float]:
        """The normal force of every contact [N], what ``mj_contactForce`` gives in its first entry.

        Read from the constraint forces: in a pyramidal cone the sum of the contact's
        ``2 (condim - 1)`` pyramid-edge forces, in the order MuJoCo sums them; in an elliptic
        cone its first row. Every geom has the same ``condim`` (:func:`mjcf_from_urdf`); a
        contact without constraint rows (``efc_address < 0``) carries none. Plain floats: on a
        handful of contacts, fewer calls than one ``mj_contactForce`` per contact or numpy's indexing.
        """
        forces = self.data.efc_force.tolist()
        edges = self._pyramid_edges
        # sum() adds from 0 in order, as MuJoCo does: the same float, not a close one
        return [0.0 if a < 0 else sum(forces[a : a + edges]) for a in contact.efc_address.tolist()]

    def _observe(self, contacts: tuple) -> Observation:
        """The observation of the state after the step, its kinematics computed (``mj_step1``).

        ``q_joints`` and ``dq_joints`` are views of ``data.qpos`` and ``data.qvel`` where the
        joints are contiguous in them: valid until the next step.
        """
        model, data = self.model, self.data
        mujoco.mj_subtreeVel(model, data)
        base, trunk = self._base, self._trunk
        com = tuple(self._subtree_com[base].tolist())
        vcom = tuple(self._subtree_linvel[base].tolist())
        xpos, xmat = self._xpos, self._xmat
        left, right = self._feet
        lx, ly, lz = xpos[left].tolist()
        l0, _, _, l1 = xmat[left][:4].tolist()
        rx, ry, rz = xpos[right].tolist()
        r0, _, _, r1 = xmat[right][:4].tolist()
        force_left, force_right, zmp, other, cop_left, cop_right = contacts
        threshold = self.params.contact_force
        q_joints = self._qpos_all[self._qpos]
        dq_joints = self._qvel_all[self._qvel]
        obs = Observation(
            self.t, com, vcom, Pose2(lx, ly, math.atan2(l1, l0)), Pose2(rx, ry, math.atan2(r1, r0)), lz, rz,
            force_left > threshold, force_right > threshold, zmp, q_joints, dq_joints,
            force_left, force_right, cop_left, cop_right,
        )  # fmt: skip
        trunk_z = xpos[trunk][2]
        tilt = math.acos(min(1.0, max(-1.0, xmat[trunk][8])))
        if tilt > self.max_tilt_rad:
            self.max_tilt_rad = tilt
        if not self.fall.fell:
            if trunk_z < self.params.min_trunk_height:
                self._fall(self.t, "trunk_low")
            elif tilt > self._max_tilt:
                self._fall(self.t, "trunk_tilted")
            elif other is not None:
                self._fall(self.t, f"link_on_ground:{self._body_names.get(other, other)}")
        if self.t >= self._next_keyframe - 1e-9:
            w, x, y, z = data.qpos[3:7].tolist()
            R = data.xmat[base].reshape(3, 3)
            p_inertial = data.xpos[base] + R @ self._p_base_inertial
            self.keyframes.append(
                (self.t, tuple(p_inertial.tolist()), (x, y, z, w), tuple(q_joints.tolist()))
            )
            self._next_keyframe += self.params.keyframe_period
        return obs

    def stats(self) -> dict[str, Any]:
        return {"max_trunk_tilt_deg": round(math.degrees(self.max_tilt_rad), 3)}


# registered after their definitions, not by a class decorator: a decorated class is not a native
# class when this module is compiled (workbench compile)
PLANTS.register("mujoco")(MujocoPlant)
