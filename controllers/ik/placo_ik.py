"""The ``placo`` IK stage: PlaCo's QP whole-body kinematics, one solve per control cycle.

A :class:`placo.KinematicsSolver` on the robot's URDF (floating base) carries

- a COM task: horizontal target from the command (``command.p_world_com``), constant
  height ``robot.com_height`` above the ground;
- a frame task per foot (``left_foot``, ``right_foot``, on the soles): the support foot
  held where the command puts it (where it stands), the swing foot following the
  command's pose and sole height; the support feet weigh more than the swing foot;
- a trunk orientation task: upright, yaw the mean of the commanded feet yaws;
- a regularisation task and the URDF joint limits (and velocity limits).

**Which configuration the IK integrates from.** Each cycle's solve starts from the IK's
*own previous solution*, never from the measured joint state. The joints are
position-servoed: a target re-derived from the measured configuration would sit where the
robot already is, leaving the servo no error to act on, and it would feed contact
vibration and servo lag back into the targets every cycle. Integrating from its own
solution, the IK is a kinematic reference model that the servos track, consistent with the
COM reference the locomotion stage integrates; the measured state enters the loop through
the stabilizer (:mod:`controllers.stabilizer`). The feet on the
ground are commanded where they were put down (``zmp-stepping`` holds them), not at their
measured poses: fed back every cycle, a loaded foot's measured pose closes a loop through
the servos that vibrated in double support on ``pybullet`` (``docs/design/ik.md``). One QP
iteration per cycle suffices because the targets move by at most a few millimetres per cycle
from a converged solution.

The posture starts knee-bent (``robot.q_initial``): from the straight-leg pose the COM
cannot be lowered (the Jacobian is singular) and the solver stalls.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import placo

from controllers.base import IkStage
from controllers.ik.common import IkModelError, IkTaskParams, tilted
from controllers.params import param
from controllers.registry import IK_STAGES
from controllers.types import Command, Observation, Phase, Pose2, wrap_angle
from robots import RobotDescription


@dataclass(frozen=True)
class PlacoIkParams(IkTaskParams):
    """Parameters of the PlaCo whole-body IK (task weights from :class:`IkTaskParams`)."""

    regularization: float = param(1e-5, "-", "weight of the regularisation task", gt=0.0)
    momentum_weight: float = param(
        0.0, "-", "weight of a centroidal angular momentum task regulating L to zero (0: none)", ge=0.0
    )
    momentum_mask: str = param(
        "xy", "-", "axes of the angular momentum task (world frame)", choices=("xy", "xyz")
    )


def homogeneous(pose: Pose2, z: float, out: np.ndarray | None = None) -> np.ndarray:
    """4x4 transform of a planar pose lifted by ``z`` (yaw rotation about z)."""
    T = np.eye(4) if out is None else out
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    T[0, 0], T[0, 1], T[1, 0], T[1, 1] = c, -s, s, c
    T[0, 3], T[1, 3], T[2, 3] = pose.x, pose.y, z
    return T


def yaw_rotation(yaw: float, out: np.ndarray | None = None) -> np.ndarray:
    """3x3 rotation about z by ``yaw`` [rad]."""
    R = np.eye(3) if out is None else out
    c, s = math.cos(yaw), math.sin(yaw)
    R[0, 0], R[0, 1], R[1, 0], R[1, 1] = c, -s, s, c
    return R


class WholeBodyKinematics:
    """The PlaCo robot and solver shared by the IK stage and a plant that needs a posture.

    Args:
        robot: description with a URDF and a knee-bent ``q_initial``.
        params: IK parameters.
        dt: control cycle [s].
    """

    def __init__(self, robot: RobotDescription, params: PlacoIkParams, dt: float) -> None:
        if robot.urdf is None or not robot.joint_names:
            raise IkModelError(f"robot {robot.name!r} has no full model (urdf and joint_names)")
        self.description = robot
        self.params = params
        self.model = placo.HumanoidRobot(str(robot.urdf))
        names = list(self.model.joint_names())
        if sorted(names) != sorted(robot.joint_names):
            raise IkModelError(f"URDF joints {names} differ from the description's {list(robot.joint_names)}")
        self._q_index = np.array([self.model.get_joint_offset(n) for n in robot.joint_names])  # into q
        self._state = self.model.state  # a live reference to the robot's state, cheaper than the attribute
        left_frame, right_frame = robot.foot_frames
        solver = placo.KinematicsSolver(self.model)
        solver.dt = dt
        solver.enable_joint_limits(True)
        solver.enable_velocity_limits(params.velocity_limits)
        self._T_left = np.eye(4)
        self._T_right = np.eye(4)
        self._R_trunk = np.eye(3)
        self._p_com = np.zeros(3)
        self.left_task = solver.add_frame_task(left_frame, self._T_left)
        self.right_task = solver.add_frame_task(right_frame, self._T_right)
        self.com_task = solver.add_com_task(self._p_com)
        self.trunk_task = solver.add_orientation_task(robot.trunk_frame, self._R_trunk)
        self.regularization_task = solver.add_regularization_task(params.regularization)
        self.momentum_task = None
        if params.momentum_weight > 0.0:
            self.momentum_task = solver.add_centroidal_momentum_task(np.zeros(3))
            self.momentum_task.configure("momentum", "soft", params.momentum_weight)
            self.momentum_task.mask.set_axises(params.momentum_mask)
        self.com_task.configure("com", "soft", params.com_weight)
        self.trunk_task.configure("trunk", "soft", params.trunk_weight)
        self.solver = solver
        self._weights: tuple[bool | None, bool | None] = (None, None)
        self.set_support(True, True)
        self.failures = 0
        self.last_ns = 0

    def set_support(self, left: bool, right: bool) -> None:
        """Weigh each foot task as a support or a swing foot."""
        if self._weights == (left, right):
            return
        p = self.params
        self.left_task.configure("left_foot", "soft", p.support_weight if left else p.swing_weight)
        self.right_task.configure("right_foot", "soft", p.support_weight if right else p.swing_weight)
        self._weights = (left, right)

    def set_targets(
        self,
        T_world_left: Pose2,
        z_left: float,
        T_world_right: Pose2,
        z_right: float,
        com_xy: tuple[float, float],
        tilt_left: tuple[float, float] = (0.0, 0.0),
        tilt_right: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        """Feet, COM and trunk targets (the trunk upright, yawed as the mid-feet frame).

        ``tilt_left`` and ``tilt_right`` are each sole's (roll, pitch) [rad] (foot damping).
        """
        self.left_task.T_world_frame = tilted(T_world_left, z_left, tilt_left, self._T_left)
        self.right_task.T_world_frame = tilted(T_world_right, z_right, tilt_right, self._T_right)
        p = self._p_com
        p[0], p[1], p[2] = com_xy[0], com_xy[1], self.description.com_height
        self.com_task.target_world = p
        yaw = T_world_right.yaw + 0.5 * wrap_angle(T_world_left.yaw - T_world_right.yaw)  # mid_pose's
        self.trunk_task.R_world_frame = yaw_rotation(yaw, self._R_trunk)

    def iterate(self) -> bool:
        """One QP step from the current configuration; False when the QP failed.

        Its time in PlaCo (the solve and the kinematics update) is kept in ``last_ns``.
        """
        clock = time.perf_counter_ns
        t0 = clock()
        try:
            self.solver.solve(True)
        except RuntimeError:
            self.failures += 1
            self.last_ns = clock() - t0
            return False
        self.model.update_kinematics()
        self.last_ns = clock() - t0
        return True

    def errors(self) -> tuple[float, float, float]:
        """COM error [m], worst foot position error [m] and worst foot rotation error [rad]."""
        model = self.model
        com_error = float(np.linalg.norm(model.com_world() - self._p_com))
        pos, rot = 0.0, 0.0
        for frame, T in zip(self.description.foot_frames, (self._T_left, self._T_right), strict=True):
            T_now = model.get_T_world_frame(frame)
            pos = max(pos, float(np.linalg.norm(T_now[:3, 3] - T[:3, 3])))
            cos = (np.trace(T[:3, :3].T @ T_now[:3, :3]) - 1.0) / 2.0
            rot = max(rot, math.acos(min(1.0, max(-1.0, cos))))
        return com_error, pos, rot

    def stand(
        self, T_world_left: Pose2, T_world_right: Pose2, com_xy: tuple[float, float] | None = None
    ) -> float:
        """Reset to the knee-bent posture and converge on standing with the feet as given.

        Args:
            T_world_left: left foot on the ground.
            T_world_right: right foot on the ground.
            com_xy: horizontal COM target; default the midpoint of the sole centres.

        Returns:
            The largest remaining error (COM or feet) [m].
        """
        model = self.model
        q = model.state.q
        q[:] = 0.0
        q[6] = 1.0  # identity base orientation (x, y, z, w)
        q[self._q_index] = self.description.q_initial
        model.state.q = q
        model.state.qd = np.zeros(model.model.nv)
        model.update_kinematics()
        model.set_T_world_frame(self.description.foot_frames[0], homogeneous(T_world_left, 0.0))
        model.update_kinematics()
        if com_xy is None:
            sole = self.description.sole
            cx, cy = 0.5 * (sole.x_min + sole.x_max), 0.5 * (sole.y_min + sole.y_max)
            centres = [pose.compose(cx, cy) for pose in (T_world_left, T_world_right)]
            com_xy = (0.5 * (centres[0].x + centres[1].x), 0.5 * (centres[0].y + centres[1].y))
        self.set_support(True, True)
        self.set_targets(T_world_left, 0.0, T_world_right, 0.0, com_xy)
        err = math.inf
        velocity_limits = self.params.velocity_limits
        self.solver.enable_velocity_limits(False)
        try:
            for _ in range(self.params.reset_iterations):
                self.iterate()
                com_error, pos, rot = self.errors()
                err = max(com_error, pos, rot * 0.05)
                if err < self.params.reset_tolerance:
                    break
        finally:
            self.solver.enable_velocity_limits(velocity_limits)
        model.state.qd = np.zeros(model.model.nv)
        return err

    @property
    def q_joints(self) -> np.ndarray:
        """Joint positions [rad] in the description's ``joint_names`` order."""
        return self._state.q[self._q_index]

    @property
    def T_world_trunk(self) -> np.ndarray:
        """4x4 pose of the trunk frame."""
        return self.model.get_T_world_frame(self.description.trunk_frame)


# (left, right) weighed as support feet, per phase
_SUPPORTS = {
    Phase.DOUBLE: (True, True),
    Phase.LEFT_SUPPORT: (True, False),
    Phase.RIGHT_SUPPORT: (False, True),
}


class PlacoIk(IkStage):
    """PlaCo whole-body IK: COM, feet, trunk orientation; one QP solve per cycle."""

    Params = PlacoIkParams
    summary = "PlaCo QP IK: COM, support/swing feet, upright trunk; integrates its own solution"

    def __init__(self, params: PlacoIkParams, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        self.kinematics = WholeBodyKinematics(robot, params, dt)
        self.reset_error = math.nan
        self.sub_timings_ns = {"ik_placo": 0}  # the time in PlaCo's own calls of the solve

    def reset(self, obs: Observation) -> None:
        """Converge on standing with the observed feet and the observed horizontal COM."""
        self.kinematics.failures = 0
        self.reset_error = self.kinematics.stand(
            obs.T_world_left, obs.T_world_right, (obs.p_world_com[0], obs.p_world_com[1])
        )

    def solve(self, command: Command, obs: Observation) -> np.ndarray | None:
        kin = self.kinematics
        kin.set_support(*_SUPPORTS[command.phase])
        com = command.p_world_com
        kin.set_targets(
            command.T_world_left,
            command.z_left,
            command.T_world_right,
            command.z_right,
            (com[0], com[1]),
            command.tilt_left,
            command.tilt_right,
        )
        kin.iterate()
        self.sub_timings_ns["ik_placo"] = kin.last_ns
        return kin.q_joints

    def stats(self) -> dict[str, Any]:
        return {"ik_failures": self.kinematics.failures, "ik_reset_error_m": round(self.reset_error, 9)}


# registered after their definitions, not by a class decorator: a decorated class is not a native
# class when this module is compiled (workbench compile)
IK_STAGES.register("placo")(PlacoIk)
