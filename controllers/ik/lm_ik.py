"""The ``lm`` IK stage: Sugihara's Levenberg-Marquardt inverse kinematics on pinocchio.

After T. Sugihara, *Solvability-unconcerned inverse kinematics by the Levenberg-Marquardt
method*, IEEE T-RO 27(5), 2011 (the IK of the paper's authors, [10] in the digest).

**The method.** All tasks are stacked into one error vector ``e`` (target minus current)
with Jacobian ``J`` (``de = -J dq`` to first order) and a diagonal weight ``W_E``; the IK
minimises the weighted squared error

    E(q) = 1/2 e^T W_E e

by Levenberg-Marquardt steps

    dq = (J^T W_E J + W_N)^-1 J^T W_E e,    W_N = E(q) I + W_bar,

where the damping ``W_N`` is the current error ``E`` itself plus a small constant bias
``W_bar = bias I``. Far from a solution (or when the targets cannot be reached at all) ``E``
is large, the step is short and along the gradient, so it never blows up near a singularity
or at the edge of the workspace: the configuration settles where ``E`` is least, which is
the best compromise between conflicting or unreachable tasks. Near a solution ``E`` vanishes
and the step becomes Gauss-Newton's (quadratic convergence), the bias alone keeping the
system well conditioned at singular postures (straight knees). No step size or
solvability test is needed, hence "solvability-unconcerned".

**Tasks** (the same as the ``placo`` stage, with the same default weights):

- COM: horizontal target from the command, constant height ``robot.com_height`` (3 rows);
- each foot frame (on the sole): position and orientation (6 rows each), the support foot
  or feet weighing ``support_weight``, the swing foot ``swing_weight``; the swing foot
  follows the command's planar pose and sole height;
- trunk orientation: upright, yawed as the mid-feet frame of the commanded feet (3 rows).

The COM error is taken in the world frame; a frame task's error is the twist
``log(T^-1 T*)`` from the frame's pose ``T`` to its target ``T*``, expressed in the frame,
with pinocchio's LOCAL frame Jacobian (the trunk keeps the angular part). Joint limits
(and optionally the URDF velocity limits, as a bound on the joint change per cycle) are
enforced on each step: a joint that the step would carry past its position limit is locked
and the step solved again for the others, then the step is shortened as a whole to stay
within the bounds (a final clamp only guards against rounding).

**Monotone descent.** Sugihara's damping makes the steps short where the targets are out of
reach, but the clamping can still cut a step so that it raises ``E``. Each trial step is
therefore evaluated (its kinematics are the next iteration's anyway, so an accepted step
costs nothing extra); one that would raise ``E`` is retried with ``retry_factor`` (10) times the
damping, up to ``max_retries`` times, else the configuration stays. Hence ``E`` never increases for
fixed targets.

**Which configuration it integrates from.** As the ``placo`` stage, each cycle's
iterations start from the IK's *own previous solution*, never from the measured joint
state. The joints are position-servoed: a target re-derived from the measured
configuration would sit where the robot already is, leaving the servo no error to act on,
and would feed contact vibration and servo lag back into the targets every cycle. The IK
is a kinematic reference model that the servos track; the measured state enters through
the locomotion stage's feedback and the measured feet poses the command carries. The
previous solution is a warm start, so one iteration per cycle tracks targets that move a
few millimetres per cycle (the paper_a reference within 3 um on mighty,
``benchmarks/ik_compare.py``). Where the targets run fast into poorly conditioned postures
one iteration lags (``docs/design/ik.md``), hence ``iterations = 2`` by default.

**Cost.** Per iteration one ``computeJointJacobians`` (forward kinematics and all joint
Jacobians), one ``updateFramePlacements``, three ``getFrameJacobian`` and one
``jacobianCenterOfMass`` reusing those kinematics, the errors by pinocchio's SE(3) ``log``,
then an ``nv x nv`` Cholesky solve (LAPACK ``dposv``); the arrays are preallocated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from controllers.base import IkStage
from controllers.ik.common import IkModelError, IkTaskParams, tilted
from controllers.params import param
from controllers.registry import IK_STAGES
from controllers.types import Command, Observation, Pose2, mid_pose
from robots import RobotDescription


@dataclass(frozen=True)
class LmIkParams(IkTaskParams):
    """Parameters of the Levenberg-Marquardt IK (task weights from :class:`IkTaskParams`)."""

    bias: float = param(1e-3, "-", "constant part W_bar of the damping W_N = E I + W_bar", gt=0.0)
    iterations: int = param(2, "-", "LM iterations per control cycle", gt=0)
    max_retries: int = param(4, "-", "retries of a step that would raise E, each with more damping", ge=0)
    retry_factor: float = param(10.0, "-", "damping multiplier of a retried step", gt=1.0)
    lock_at_limits: bool = param(
        True, "-", "re-solve a step without the joints it would carry past their position limits"
    )


def _yaw_matrix(yaw: float, out: np.ndarray) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    out[0, 0], out[0, 1], out[1, 0], out[1, 1] = c, -s, s, c
    return out


class LmKinematics:
    """Floating-base robot model (pinocchio) with the LM iteration on the walking tasks.

    Two pinocchio ``Data`` (with their error vector and Jacobian) hold the kinematics of
    the current configuration and of a trial step; an accepted step swaps them, so each
    iteration costs one forward-kinematics-and-Jacobians pass, the same as without the
    acceptance test.

    Args:
        robot: description with a URDF, ``joint_names`` and a knee-bent ``q_initial``.
        params: IK parameters.
        dt: control cycle [s] (for the velocity limits).
    """

    # rows of the stacked task vector
    COM, LEFT, RIGHT, TRUNK = slice(0, 3), slice(3, 9), slice(9, 15), slice(15, 18)
    ROWS = 18
    # a trial step may raise E by this much (rounding at a converged solution, where E is
    # about 1e-20; 1e-14 is a position error of 4.5e-9 m at weight 1000)
    ACCEPT_SLACK = 1e-14

    def __init__(self, robot: RobotDescription, params: LmIkParams, dt: float) -> None:
        if robot.urdf is None or not robot.joint_names:
            raise IkModelError(f"robot {robot.name!r} has no full model (urdf and joint_names)")
        self.description = robot
        self.params = params
        self.dt = dt
        model = pin.buildModelFromUrdf(str(robot.urdf), pin.JointModelFreeFlyer())
        names = [model.names[j] for j in range(2, model.njoints)]
        if sorted(names) != sorted(robot.joint_names):
            raise IkModelError(f"URDF joints {names} differ from the description's {list(robot.joint_names)}")
        self.model = model
        self._q_index = np.array([model.joints[model.getJointId(n)].idx_q for n in robot.joint_names])
        frame_names = (*robot.foot_frames, robot.trunk_frame)
        for name in frame_names:
            if not model.existFrame(name):
                raise IkModelError(f"robot {robot.name!r}: frame {name!r} not in the URDF")
        self._frames = [model.getFrameId(f) for f in frame_names]
        nv = model.nv
        self.q = pin.neutral(model)
        self._q_lower = model.lowerPositionLimit[7:].copy()
        self._q_upper = model.upperPositionLimit[7:].copy()
        self._dq_max = model.velocityLimit[6:] * dt  # [rad] per cycle
        self._lo = self._q_lower.copy()  # bounds of this cycle (limits and velocity)
        self._hi = self._q_upper.copy()
        # targets
        self.p_world_com_target = np.zeros(3)
        self.T_world_left_target = np.eye(4)
        self.T_world_right_target = np.eye(4)
        self.R_world_trunk_target = np.eye(3)
        self._zero3 = np.zeros(3)
        self._M_left = pin.SE3.Identity()
        self._M_right = pin.SE3.Identity()
        self._M_trunk = pin.SE3.Identity()
        # weights
        self.w = np.zeros(self.ROWS)
        self.w[self.COM] = params.com_weight
        self.w[self.TRUNK] = params.trunk_weight
        self._w_column = self.w[:, None]  # a view: follows set_support
        self._support = (None, None)
        self.set_support(True, True)
        # two kinematic states (current, trial), preallocated
        self._data = (model.createData(), model.createData())
        self._e = (np.zeros(self.ROWS), np.zeros(self.ROWS))
        self._J = (np.zeros((self.ROWS, nv)), np.zeros((self.ROWS, nv)))
        self._cur = 0
        self._we = np.zeros(self.ROWS)  # W_E e
        self._WJ = np.zeros((self.ROWS, nv))
        self._JtWJ = np.zeros((nv, nv))
        self._H = np.zeros((nv, nv))
        self._g = np.zeros(nv)
        self.error = math.inf  # E at the current configuration and targets
        self.rejected_steps = 0  # trial steps that would have raised E
        self._kinematics(self._cur, self.q)

    # ------------------------------------------------------------------ targets
    def set_support(self, left: bool, right: bool) -> None:
        """Weigh each foot task as a support or a swing foot."""
        if self._support == (left, right):
            return
        p = self.params
        self.w[self.LEFT] = p.support_weight if left else p.swing_weight
        self.w[self.RIGHT] = p.support_weight if right else p.swing_weight
        self._support = (left, right)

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
        tilted(T_world_left, z_left, tilt_left, self.T_world_left_target)
        tilted(T_world_right, z_right, tilt_right, self.T_world_right_target)
        p = self.p_world_com_target
        p[0], p[1], p[2] = com_xy[0], com_xy[1], self.description.com_height
        _yaw_matrix(mid_pose(T_world_left, T_world_right).yaw, self.R_world_trunk_target)
        self._M_left = pin.SE3(self.T_world_left_target)
        self._M_right = pin.SE3(self.T_world_right_target)
        self._M_trunk = pin.SE3(self.R_world_trunk_target, self._zero3)

    # ------------------------------------------------------------------ LM
    def _kinematics(self, k: int, q: np.ndarray) -> None:
        """Forward kinematics, frame placements, COM and the task Jacobian of ``q`` into state ``k``."""
        model, data, J = self.model, self._data[k], self._J[k]
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J[0:3] = pin.jacobianCenterOfMass(model, data, False)  # reuses the kinematics above
        local = pin.ReferenceFrame.LOCAL
        left, right, trunk = self._frames
        J[3:9] = pin.getFrameJacobian(model, data, left, local)
        J[9:15] = pin.getFrameJacobian(model, data, right, local)
        J[15:18] = pin.getFrameJacobian(model, data, trunk, local)[3:]

    def _task_errors(self, k: int) -> float:
        """Task errors of state ``k`` for the current targets; returns E = 1/2 e^T W_E e.

        The COM error is in the world frame; a frame's error is the twist ``log(T^-1 T*)``
        from the frame to its target, in the frame (as the LOCAL Jacobians).
        """
        data, e = self._data[k], self._e[k]
        e[0:3] = self.p_world_com_target - data.com[0]
        oMf = data.oMf
        left, right, trunk = self._frames
        e[3:9] = pin.log6(oMf[left].actInv(self._M_left)).vector
        e[9:15] = pin.log6(oMf[right].actInv(self._M_right)).vector
        e[15:18] = pin.log3(oMf[trunk].actInv(self._M_trunk).rotation)
        np.multiply(self.w, e, out=self._we)
        return 0.5 * float(np.dot(e, self._we))

    def _step(self, damping: float) -> np.ndarray | None:
        """The damped step's configuration, within the bounds; None if the solve failed.

        Joints that the step would carry past a position limit are locked (their rows and
        columns taken out of the system) and the step is solved again for the others, so
        that a joint resting on its limit does not make every step a clamped, poorer one.
        The step is then shortened as a whole so that no joint leaves this cycle's bounds
        (its direction, a descent direction of E, is kept; clamping joint by joint would
        bend it and often raise E).
        """
        H, g, model = self._H, self._g, self.model
        diagonal = H.reshape(-1)[:: model.nv + 1]
        H[:] = self._JtWJ
        diagonal += damping
        # H is symmetric positive definite (damped by bias > 0): Cholesky solve
        _, dq, info = lapack.dposv(H, g, overwrite_a=1, overwrite_b=0)
        if info != 0:  # pragma: no cover - cannot happen with bias > 0
            return None
        q = pin.integrate(model, self.q, dq)
        joints = q[7:]
        over = (joints < self._q_lower) | (joints > self._q_upper)  # position limits only
        if self.params.lock_at_limits and over.any():
            locked = 6 + np.flatnonzero(over)
            H[:] = self._JtWJ
            H[locked, :] = 0.0
            H[:, locked] = 0.0
            diagonal += damping
            g_free = g.copy()
            g_free[locked] = 0.0
            _, dq, info = lapack.dposv(H, g_free, overwrite_a=1, overwrite_b=0)
            if info != 0:  # pragma: no cover
                return None
        # shorten the whole step (keeping its direction, a descent direction) so that no
        # joint leaves this cycle's bounds (position and velocity limits)
        joints, dq_joints = self.q[7:], dq[6:]
        room = np.where(dq_joints > 0.0, self._hi - joints, self._lo - joints)
        moving = np.abs(dq_joints) > 1e-15
        if moving.any():
            scale = float(np.min(room[moving] / dq_joints[moving]))
            if scale < 1.0:
                dq = dq * max(scale, 0.0)
        q = pin.integrate(model, self.q, dq)
        np.clip(q[7:], self._lo, self._hi, out=q[7:])
        return q

    def iterate(self) -> float:
        """One LM step from the current configuration; returns E after it.

        A trial step that would raise E (the joint clamping can cut a step, and far from a
        solution the quadratic model is poor) is retried with ``retry_factor`` times the
        damping, at most ``max_retries`` times; if none lowers E the configuration stays.
        """
        cur = self._cur
        E = self._task_errors(cur)
        J, e = self._J[cur], self._e[cur]
        WJ = self._WJ
        np.multiply(J, self._w_column, out=WJ)
        np.dot(J.T, WJ, out=self._JtWJ)
        np.dot(WJ.T, e, out=self._g)
        damping = E + self.params.bias
        trial = 1 - cur
        for _ in range(self.params.max_retries + 1):
            q = self._step(damping)
            if q is None:  # pragma: no cover
                break
            self._kinematics(trial, q)
            E_trial = self._task_errors(trial)
            if E_trial <= E + self.ACCEPT_SLACK:
                self.q = q
                self._cur = trial
                self.error = E_trial
                return E_trial
            self.rejected_steps += 1
            damping *= self.params.retry_factor
        self.error = E
        return E

    def solve_cycle(self, iterations: int) -> float:
        """``iterations`` LM steps within the joint limits (and velocity limits if set); returns E."""
        if self.params.velocity_limits:
            joints = self.q[7:]
            np.maximum(self._q_lower, joints - self._dq_max, out=self._lo)
            np.minimum(self._q_upper, joints + self._dq_max, out=self._hi)
        E = self.error
        for _ in range(iterations):
            E = self.iterate()
        return E

    def errors(self) -> tuple[float, float, float]:
        """COM error [m], worst foot position error [m] and worst foot rotation error [rad]."""
        data = self._data[self._cur]
        com = float(np.linalg.norm(self.p_world_com_target - data.com[0]))
        pos, rot = 0.0, 0.0
        for fid, T in zip(
            self._frames[:2], (self.T_world_left_target, self.T_world_right_target), strict=True
        ):
            M = data.oMf[fid]
            pos = max(pos, float(np.linalg.norm(T[:3, 3] - M.translation)))
            rot = max(rot, float(np.linalg.norm(pin.log3(M.rotation.T @ T[:3, :3]))))
        return com, pos, rot

    def stand(self, T_world_left: Pose2, T_world_right: Pose2, com_xy: tuple[float, float]) -> float:
        """Reset to the knee-bent posture and converge on standing with the feet as given.

        Returns:
            The largest remaining error (COM or feet) [m].
        """
        model = self.model
        data = self._data[self._cur]
        q = pin.neutral(model)
        q[self._q_index] = self.description.q_initial
        # place the base so that the left foot frame sits at its target
        pin.framesForwardKinematics(model, data, q)
        T_left = pin.SE3(
            _yaw_matrix(T_world_left.yaw, np.eye(3)), np.array([T_world_left.x, T_world_left.y, 0.0])
        )
        M_base = T_left * data.oMf[self._frames[0]].inverse() * data.oMi[1]
        q[:3] = M_base.translation
        q[3:7] = pin.Quaternion(M_base.rotation).coeffs()
        self.q = q
        self._kinematics(self._cur, q)
        self._lo[:], self._hi[:] = self._q_lower, self._q_upper
        self.set_support(True, True)
        self.set_targets(T_world_left, 0.0, T_world_right, 0.0, com_xy)
        err = math.inf
        for _ in range(self.params.reset_iterations):
            self.iterate()
            com, pos, rot = self.errors()
            err = max(com, pos, rot * 0.05)
            if err < self.params.reset_tolerance:
                break
        self.rejected_steps = 0
        return err

    @property
    def q_joints(self) -> np.ndarray:
        """Joint positions [rad] in the description's ``joint_names`` order."""
        return self.q[self._q_index]

    @property
    def p_world_com(self) -> np.ndarray:
        """COM of the current configuration [m]."""
        return self._data[self._cur].com[0].copy()

    def T_world_frame(self, name: str) -> np.ndarray:
        """4x4 pose of frame ``name`` at the current configuration."""
        return self._data[self._cur].oMf[self.model.getFrameId(name)].homogeneous


@IK_STAGES.register("lm")
class LmIk(IkStage):
    """Sugihara's Levenberg-Marquardt IK: COM, feet, trunk orientation; damping E + bias."""

    Params = LmIkParams
    summary = "Levenberg-Marquardt IK (Sugihara 2011) on pinocchio: COM, feet, upright trunk"

    def __init__(self, params: LmIkParams, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        self.kinematics = LmKinematics(robot, params, dt)
        self.reset_error = math.nan
        self.max_error = 0.0  # largest E after a cycle's iterations

    def reset(self, obs: Observation) -> None:
        """Converge on standing with the observed feet and the observed horizontal COM."""
        self.max_error = 0.0
        self.reset_error = self.kinematics.stand(
            obs.T_world_left, obs.T_world_right, (obs.p_world_com[0], obs.p_world_com[1])
        )

    def solve(self, command: Command, obs: Observation) -> np.ndarray:
        kin = self.kinematics
        support = command.phase.support
        if support is None:
            kin.set_support(True, True)
        else:
            kin.set_support(support.value == 0, support.value == 1)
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
        error = kin.solve_cycle(self.params.iterations)
        if error > self.max_error:
            self.max_error = error
        return kin.q_joints

    def stats(self) -> dict[str, Any]:
        return {
            "ik_reset_error_m": round(self.reset_error, 9),
            "ik_max_cost": round(self.max_error, 9),
            "ik_rejected_steps": self.kinematics.rejected_steps,
        }


__all__ = ["LmIk", "LmIkParams", "LmKinematics"]
