"""The forward-dynamics plant ``pybullet``: the robot's URDF in PyBullet at 1 kHz.

The joints are position-servoed (PyBullet's ``POSITION_CONTROL``, gains ``position_gain``
and ``velocity_gain``, torque limited to the URDF efforts) towards the IK's targets. The
robot starts on the floor in its knee-bent posture, its feet at the poses given to
:meth:`reset` (the posture is solved with the same PlaCo model as the ``placo`` IK).

What the controllers read comes from the simulator:

- the trunk pose: the *link* frame, computed from the base's inertial frame that
  ``getBasePositionAndOrientation`` returns and the URDF's inertial offset;
- the joint states (``getJointStates``);
- the COM and its velocity: the robot model (pinocchio, on the same URDF) evaluated at the
  measured base and joint state, which is cheaper than summing PyBullet's link states;
- the feet poses and sole heights: the same model's ``left_foot`` / ``right_foot`` frames;
- the measured ZMP: the centre of pressure, the normal-force-weighted mean of the contact
  points between the robot and the floor;
- the feet in contact: those carrying more than ``contact_force`` of normal force.

Fall criterion, checked every cycle (the first one met ends the walk):

- ``trunk_low``: the trunk frame's origin (the mid-hip point) is below ``min_trunk_height``;
- ``trunk_tilted``: the trunk's z axis is more than ``max_trunk_tilt`` from the vertical;
- ``link_on_ground:<link>``: a link other than the feet touches the floor.

A push applies a constant horizontal force ``impulse / duration`` at the trunk's COM for
``duration``. All PyBullet console output (the ``pybullet build time`` line at import, the
``b3Warning`` lines of loading) is redirected away from the CLI's output.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from controllers.ik.placo_ik import PlacoIkParams, WholeBodyKinematics
from controllers.params import param
from controllers.types import Command, Observation, Pose2
from robots import GRAVITY, RobotDescription
from workbench.errors import RunError
from workbench.plants.base import PLANTS, FallStatus, Plant
from workbench.quiet import silenced_fds

with silenced_fds():
    import pybullet as pb


@dataclass(frozen=True)
class PybulletParams:
    """Parameters of the PyBullet plant."""

    dt: float = param(0.001, "s", "simulation step, equal to the control cycle", ge=1e-4, le=0.01)
    gui: bool = param(False, "-", "open PyBullet's window (DIRECT, headless, when false)")
    position_gain: float = param(0.3, "-", "PyBullet POSITION_CONTROL position gain", gt=0.0, le=1.0)
    velocity_gain: float = param(1.0, "-", "PyBullet POSITION_CONTROL velocity gain", ge=0.0, le=1.0)
    feedforward_velocity: bool = param(
        True, "-", "servo towards the targets' finite-difference velocity, else towards rest"
    )
    lateral_friction: float = param(1.0, "-", "friction coefficient of the floor and soles", gt=0.0)
    solver_iterations: int = param(50, "-", "PyBullet constraint solver iterations per step", gt=0)
    contact_force: float = param(1.0, "N", "a foot is in contact above this normal force", ge=0.0)
    min_trunk_height: float = param(0.17, "m", "fall when the trunk origin is lower", gt=0.0)
    max_trunk_tilt: float = param(35.0, "deg", "fall when the trunk tilts more", gt=0.0, le=90.0)
    keyframe_period: float = param(0.05, "s", "period of the recorded poses (for snapshots)", gt=0.0)


class _Bullet:
    """One PyBullet connection; every call carries its client id."""

    def __init__(self, gui: bool) -> None:
        with silenced_fds():
            self.cid = pb.connect(pb.GUI if gui else pb.DIRECT)
        if self.cid < 0:
            raise RunError("PyBullet: could not connect" + (" a GUI (no display?)" if gui else ""))

    def close(self) -> None:
        if self.cid >= 0:
            with silenced_fds():
                pb.disconnect(physicsClientId=self.cid)
            self.cid = -1


def load_floor(cid: int, friction: float) -> int:
    """A static floor at z = 0: a collision plane and a thin visual box."""
    shape = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
    visual = pb.createVisualShape(
        pb.GEOM_BOX, halfExtents=[3.0, 3.0, 0.005], visualFramePosition=[0, 0, -0.005],
        rgbaColor=[0.82, 0.84, 0.8, 1.0], physicsClientId=cid,
    )  # fmt: skip
    floor = pb.createMultiBody(0.0, shape, visual, physicsClientId=cid)
    pb.changeDynamics(floor, -1, lateralFriction=friction, physicsClientId=cid)
    return floor


def load_robot(cid: int, robot: RobotDescription) -> tuple[int, dict[str, int]]:
    """Load the robot's URDF; returns its body id and link name -> link index."""
    if robot.urdf is None:
        raise RunError(f"robot {robot.name!r} has no URDF; the pybullet plant needs one")
    with silenced_fds():
        body = pb.loadURDF(
            str(robot.urdf), flags=pb.URDF_USE_INERTIA_FROM_FILE, useFixedBase=False, physicsClientId=cid
        )
    links = {}
    for j in range(pb.getNumJoints(body, physicsClientId=cid)):
        info = pb.getJointInfo(body, j, physicsClientId=cid)
        links[info[12].decode()] = j
        links["joint:" + info[1].decode()] = j
    links[pb.getBodyInfo(body, physicsClientId=cid)[0].decode()] = -1
    return body, links


def quat_to_matrix(quat: tuple[float, float, float, float]) -> tuple[float, ...]:
    """Rotation matrix of a unit quaternion (x, y, z, w), row-major as 9 floats.

    Plain floats: the observation works on 3-vectors, where numpy's per-call overhead
    (about 1 us an operation) costs more than the arithmetic.
    """
    x, y, z, w = quat
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return (
        1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy),
        2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx),
        2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy),
    )  # fmt: skip


class PybulletPlant(Plant):
    """The robot's URDF in PyBullet: position-servoed joints, measured COM, CoP and contacts."""

    Params = PybulletParams
    summary = "PyBullet forward dynamics, position-servoed joints, measured COM/CoP/contacts"
    takes_joint_targets = True
    default_ik = "placo"
    records_poses = True

    def __init__(self, params: PybulletParams, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        if robot.urdf is None or not robot.joint_names:
            raise RunError(f"robot {robot.name!r} has no full model; the pybullet plant needs a URDF")
        self._max_tilt = params.max_trunk_tilt
        self._bullet = _Bullet(params.gui)
        cid = self._bullet.cid
        self.cid = cid
        pb.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=cid)
        pb.setTimeStep(dt, physicsClientId=cid)
        pb.setPhysicsEngineParameter(numSolverIterations=params.solver_iterations, physicsClientId=cid)
        self.floor = load_floor(cid, params.lateral_friction)
        self.body, links = load_robot(cid, robot)
        self._joints = [links["joint:" + name] for name in robot.joint_names]
        # the robot model for COM and feet from the measured state
        self._model = pin.buildModelFromUrdf(str(robot.urdf), pin.JointModelFreeFlyer())
        self._data = self._model.createData()
        self._foot_frames = [self._model.getFrameId(f) for f in robot.foot_frames]
        # the links carrying the soles: the children of the joints the sole frames hang on
        self._foot_links = {}
        for side, frame in enumerate(self._foot_frames):
            joint_name = self._model.names[self._model.frames[frame].parentJoint]
            self._foot_links[links["joint:" + joint_name]] = side
        self._link_names = {index: name for name, index in links.items() if not name.startswith("joint:")}
        for link in self._foot_links:
            pb.changeDynamics(
                self.body,
                link,
                lateralFriction=params.lateral_friction,
                frictionAnchor=True,
                physicsClientId=cid,
            )
        n = len(self._joints)
        pb.setJointMotorControlArray(
            self.body, self._joints, pb.VELOCITY_CONTROL, targetVelocities=[0.0] * n, forces=[0.0] * n,
            physicsClientId=cid,
        )  # fmt: skip
        self._efforts = [pb.getJointInfo(self.body, j, physicsClientId=cid)[10] for j in self._joints]
        self._kp = [params.position_gain] * n
        self._zeros = [0.0] * n
        self._kd = [params.velocity_gain] * n
        dyn = pb.getDynamicsInfo(self.body, -1, physicsClientId=cid)
        self._p_trunk_inertial = tuple(map(float, dyn[3]))  # inertial frame origin in the trunk link frame
        self._q_trunk_inertial = dyn[4]
        self._pin_q_index = np.array(
            [self._model.joints[self._model.getJointId(n)].idx_q for n in robot.joint_names]
        )
        self._pin_v_index = np.array(
            [self._model.joints[self._model.getJointId(n)].idx_v for n in robot.joint_names]
        )
        self._q = pin.neutral(self._model)
        self._v = np.zeros(self._model.nv)
        # the joints fill q and v after the base, in joint_names order (mighty): q and v are
        # then built in one go each
        n = len(robot.joint_names)
        self._pin_joints_last = (
            self._model.nq == 7 + n
            and self._pin_q_index.tolist() == list(range(7, 7 + n))
            and self._pin_v_index.tolist() == list(range(6, 6 + n))
        )
        self._vcom = self._data.vcom  # a live view of data.vcom, cheaper than the attribute
        self._kinematics: WholeBodyKinematics | None = None
        # physics: the step; sim_io: the PyBullet calls of the cycle outside it (the motor
        # command, the state and contact reads), what no Python-side leanness removes
        self.sub_timings_ns = {"physics": 0, "sim_io": 0}
        self._push_force: tuple[float, float, float] | None = None
        self._push_end = 0.0
        self.t = 0.0
        self._q_target_prev: list[float] = []
        self.max_tilt_rad = 0.0
        self.weight_n = float(sum(i.mass for i in self._model.inertias)) * GRAVITY

    # ------------------------------------------------------------------ reset
    def reset(self, T_world_left: Pose2, T_world_right: Pose2) -> Observation:
        cid = self.cid
        if self._kinematics is None:
            with silenced_fds():
                self._kinematics = WholeBodyKinematics(self.robot, PlacoIkParams(), self.dt)
        kin = self._kinematics
        err = kin.stand(T_world_left, T_world_right)
        if err > 1e-4:
            raise RunError(f"pybullet plant: no standing posture for the feet given (error {err:.2e} m)")
        T_trunk = kin.T_world_trunk
        q_joints = kin.q_joints
        R = T_trunk[:3, :3]
        quat = pin.Quaternion(R).coeffs()  # x, y, z, w
        p_inertial = T_trunk[:3, 3] + R @ np.array(self._p_trunk_inertial)
        pb.resetBasePositionAndOrientation(self.body, p_inertial.tolist(), quat.tolist(), physicsClientId=cid)
        pb.resetBaseVelocity(self.body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=cid)
        for j, q in zip(self._joints, q_joints, strict=True):
            pb.resetJointState(self.body, j, float(q), 0.0, physicsClientId=cid)
        self._q_target_prev = list(map(float, q_joints))
        self.t = 0.0
        self.fall = FallStatus()
        self.keyframes = []
        self._push_force = None
        self.max_tilt_rad = 0.0
        self._next_keyframe = 0.0
        return self._observe()

    # ------------------------------------------------------------------ stepping
    def push(self, impulse: tuple[float, float], duration: float) -> None:
        self._push_force = (impulse[0] / duration, impulse[1] / duration, 0.0)
        self._push_end = self.t + duration

    def step(self, command: Command, q_targets: np.ndarray | None) -> Observation:
        cid = self.cid
        if q_targets is None:
            raise RunError("pybullet plant: needs joint targets (an IK stage such as 'placo')")
        targets = q_targets.tolist()
        if self.params.feedforward_velocity:
            dt = self.dt
            velocities = [(q - q_prev) / dt for q, q_prev in zip(targets, self._q_target_prev, strict=True)]
            self._q_target_prev = targets
        else:
            velocities = self._zeros
        clock = time.perf_counter_ns
        t_io = clock()
        pb.setJointMotorControlArray(
            self.body, self._joints, pb.POSITION_CONTROL,
            targetPositions=targets, targetVelocities=velocities, forces=self._efforts,
            positionGains=self._kp, velocityGains=self._kd, physicsClientId=cid,
        )  # fmt: skip
        t_io = clock() - t_io
        if self._push_force is not None:
            if self.t < self._push_end - 1e-12:
                pos, _ = pb.getBasePositionAndOrientation(self.body, physicsClientId=cid)
                pb.applyExternalForce(
                    self.body, -1, self._push_force, pos, pb.WORLD_FRAME, physicsClientId=cid
                )
            else:
                self._push_force = None
        t0 = clock()
        pb.stepSimulation(cid)
        self.sub_timings_ns["physics"] = clock() - t0
        self.t += self.dt
        if self.params.gui:
            time.sleep(self.dt)
        obs = self._observe()
        self.sub_timings_ns["sim_io"] += t_io
        return obs

    # ------------------------------------------------------------------ observation
    def _observe(self) -> Observation:
        # Plain floats and positional arguments throughout: this runs every cycle, where
        # numpy's per-call overhead on 3-vectors and keyword parsing cost more than the maths.
        cid = self.cid
        body = self.body
        clock = time.perf_counter_ns
        t0 = clock()
        p_inertial, quat = pb.getBasePositionAndOrientation(body, cid)
        v_inertial, omega = pb.getBaseVelocity(body, cid)
        states = pb.getJointStates(body, self._joints, cid)
        contacts = pb.getContactPoints(body, self.floor, -2, -2, cid)
        self.sub_timings_ns["sim_io"] = clock() - t0
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = quat_to_matrix(quat)
        # trunk link frame = inertial frame minus R times the inertial offset; its velocity
        # v_inertial - omega x offset
        bx, by, bz = self._p_trunk_inertial
        ox = r00 * bx + r01 * by + r02 * bz
        oy = r10 * bx + r11 * by + r12 * bz
        oz = r20 * bx + r21 * by + r22 * bz
        wx, wy, wz = omega
        vx = v_inertial[0] - (wy * oz - wz * oy)
        vy = v_inertial[1] - (wz * ox - wx * oz)
        vz = v_inertial[2] - (wx * oy - wy * ox)
        trunk_z = p_inertial[2] - oz
        q_list = [s[0] for s in states]
        # pinocchio's free flyer: x, y, z, qx, qy, qz, qw; base velocities in the local
        # frame (R^T times the world ones)
        x, y = p_inertial[0] - ox, p_inertial[1] - oy
        v_base = (
            r00 * vx + r10 * vy + r20 * vz,
            r01 * vx + r11 * vy + r21 * vz,
            r02 * vx + r12 * vy + r22 * vz,
            r00 * wx + r10 * wy + r20 * wz,
            r01 * wx + r11 * wy + r21 * wz,
            r02 * wx + r12 * wy + r22 * wz,
        )
        if self._pin_joints_last:  # one array each, the joints' a view of it
            q = np.array((x, y, trunk_z, *quat, *q_list))
            v = np.array((*v_base, *[s[1] for s in states]))
            q_joints, dq_joints = q[7:], v[6:]
        else:
            q, v = self._q, self._v
            q_joints = np.array(q_list)
            dq_joints = np.array([s[1] for s in states])
            q[0], q[1], q[2] = x, y, trunk_z
            q[3], q[4], q[5], q[6] = quat
            q[self._pin_q_index] = q_joints
            v[:6] = v_base
            v[self._pin_v_index] = dq_joints
        model, data = self._model, self._data
        cx, cy, cz = pin.centerOfMass(model, data, q, v).tolist()
        vcx, vcy, vcz = self._vcom[0].tolist()
        left, right = self._foot_frames
        (l0, _, _, lx), (l1, _, _, ly), (_, _, _, lz), _ = pin.updateFramePlacement(
            model, data, left
        ).homogeneous.tolist()
        (r0, _, _, rx), (r1, _, _, ry), (_, _, _, rz), _ = pin.updateFramePlacement(
            model, data, right
        ).homogeneous.tolist()
        # contacts: CoP and feet in contact; any other link on the floor is a fall. Plain float
        # sums per foot (normal force, its moments fn x and fn y) and over both, in contact order
        fl = fr = mlx = mly = mrx = mry = 0.0
        fx = fy = ftot = 0.0
        other = None
        foot_links = self._foot_links
        for c in contacts:
            fn: float = c[9]
            if fn <= 0.0:
                continue
            link: int = c[3]
            foot = foot_links.get(link)
            if foot is None:
                other = link
                continue
            position = c[6]
            px: float = position[0]
            py: float = position[1]
            if foot == 0:
                fl += fn
                mlx += fn * px
                mly += fn * py
            else:
                fr += fn
                mrx += fn * px
                mry += fn * py
            fx += fn * px
            fy += fn * py
            ftot += fn
        self.total_normal_force = ftot
        threshold = self.params.contact_force
        t = self.t
        obs = Observation(
            t, (cx, cy, cz), (vcx, vcy, vcz),
            Pose2(lx, ly, math.atan2(l1, l0)), Pose2(rx, ry, math.atan2(r1, r0)), lz, rz,
            fl > threshold, fr > threshold,
            (fx / ftot, fy / ftot) if ftot > 0.0 else None,
            q_joints, dq_joints, fl, fr,
            (mlx / fl, mly / fl) if fl > 0.0 else None,
            (mrx / fr, mry / fr) if fr > 0.0 else None,
        )  # fmt: skip
        tilt = math.acos(min(1.0, max(-1.0, r22)))
        if tilt > self.max_tilt_rad:
            self.max_tilt_rad = tilt
        if not self.fall.fell:
            if trunk_z < self.params.min_trunk_height:
                self._fall(t, "trunk_low")
            elif tilt > self._max_tilt:
                self._fall(t, "trunk_tilted")
            elif other is not None:
                self._fall(t, f"link_on_ground:{self._link_names.get(other, other)}")
        if t >= self._next_keyframe - 1e-9:
            self.keyframes.append((t, tuple(p_inertial), tuple(quat), tuple(q_list)))
            self._next_keyframe += self.params.keyframe_period
        return obs

    def stats(self) -> dict[str, Any]:
        return {"max_trunk_tilt_deg": round(math.degrees(self.max_tilt_rad), 3)}

    def close(self) -> None:
        self._bullet.close()


# registered after their definitions, not by a class decorator: a decorated class is not a native
# class when this module is compiled (workbench compile)
PLANTS.register("pybullet")(PybulletPlant)
