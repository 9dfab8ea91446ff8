"""ZMP manipulation that restores standing at touchdown (Sugihara 2016; the paper's section 3).

Per horizontal axis, with ``P`` the support sole centre, ``S`` the target footstep's sole
centre, ``xi = x + xd / zeta`` the capture point and ``T`` the time left to touchdown, the
ZMP minimising the integral of ``(x_Z - x_P)^2`` subject to ``xi(t + T) = S`` is eq. (11),
written here in the form that cannot overflow for large ``zeta T``::

    x_Z = P + 2 (xi - P - e (S - P)) / (1 - e^2),   e = exp(-zeta max(T, T_min))

``T_min`` (``min_remaining_time``, at least one control cycle) floors the remaining time,
since the gain grows as ``1 / sinh(zeta T)``. A floor longer than the cycle makes the law
aim at a touchdown later than the real one in the last cycles, which saturates the ZMP and
leaves the capture point short (on lipm: 1.8 mm with a 10 ms floor, 0.00002 mm with 1 ms).
The ZMP is then saturated into the support polygon: the hull of both soles in double
support, the support sole in single support.

A step runs as follows. When the footstep stage asks for a step, its touchdown time is set
``step_time`` ahead. The ZMP law runs in double support until its (unsaturated) ZMP lies in
the support sole; the swing foot then lifts off (and is latched). Touchdown is postponed
while the swing foot is still down so that a swing lasts at least ``min_swing_time``. While
postponed, the law's remaining time stays pinned at ``min_swing_time`` and its closed loop
settles where ``z = xi``, i.e. ``xi - P = 2 e (S - P) / (1 + e^2)`` with
``e = exp(-zeta min_swing_time)``: for a long step that ZMP is outside the sole and the foot
would never lift (found on PyBullet: 9000 cycles waiting). So while postponed the ZMP is
``xi* + k (xi - xi*)`` with ``xi* = P + e (S - P)``, which settles the capture point on
``xi*``, from where the law's ZMP is the support centre and the foot lifts off. The
swing foot follows the minimum-acceleration law (16) in x, y and yaw, each cycle moving
along the cubic that (16) is the initial acceleration of (so that the sampled motion lands
exactly on the target with zero velocity), and a vertical profile ``h sin^2(pi u)`` over the
swing's progress ``u``. With no step due, a capture-point regulator
``x_Z = x_d + k (xi - x_d)`` holds the COM over the centre of the feet (for ``k = 2`` it is
the ``T -> infinity`` limit of (11) and Sugihara's best regulator with ``q1 = q2 = 1``).

Which COM state enters the law is the ``feedback`` setting, see
:mod:`controllers.com.reference`.

**Two worlds** (``stance_relative``, ``target_relative``; with ``blend`` or ``admittance``).
The IK's world is where the feet were put down; the measured world is where they are. A
support foot that slipped (turned by a few degrees after a hard landing, on ``pybullet``)
makes them differ by a rigid motion. The measured COM and CoP are moved into the IK's world
with the stance feet (``stance_relative``), and so is the footstep target, which the
footstep stage computes in the measured world from the measured feet: it is commanded at
``T_placed T_measured^-1 T_target`` of the support foot (``target_relative``), so that it
lands where it was asked relative to the foot it is stepping from. Without that, the slip of
the support foot offsets every landing, and a foot whose measured pose is off its goal while
its commanded pose is on it steps on the spot forever (found on ``pybullet``, ``paper_c``;
with it ``rail-zmp`` reaches paper_c there, 0.1 mm). :meth:`ZmpStepping.capture_point` and
:meth:`ZmpStepping.swing_state` give the footstep stage their values in the measured world.
The mapping is :class:`controllers.com.frames.TwoWorlds`, shared with ``preview``.

**The legs' angular momentum** (``momentum_gain``, off by default). On a multibody robot the
CoP is the LIPM's ZMP of the COM motion plus ``(-dL_y/dt, dL_x/dt) / (m g)``, ``L`` the
centroidal angular momentum: the swinging leg's. With the COM following a reference
integrated with the law's ZMP, that term is where the CoP misses the law's ZMP (on
``pybullet``, ``mighty``: 6 mm outwards in mid single support, 20 mm before a touchdown,
25 mm in the first 20 ms after it; 17.7 mm RMS over ``paper_a``, 8.8 mm compensated). With
the term ``d`` (``momentum_gain`` times the model's ``dL/dt``, low-passed), the law is
solved for the model "reference COM driven by the CoP minus ``d``": the support centre
``P - d`` in (11), ``d`` added back to the law's ZMP, which is saturated into the sole
as the CoP it is, and the reference integrates the ZMP minus ``d``. ``L`` comes from the
robot's kinematic model (pinocchio, the URDF) at the measured joint state, the trunk taken
upright and not rotating, yawed as the mid-feet frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.base import ComStage, PlacedFeet
from controllers.com.frames import TwoWorlds, TwoWorldsParams
from controllers.com.reference import ComReference
from controllers.geometry import clip_to_sole, in_sole, project, support_polygon
from controllers.params import ParameterError, param
from controllers.registry import COM_STAGES
from controllers.swing import SwingFoot, min_acceleration_step  # noqa: F401 - re-exported
from controllers.types import Command, Foot, FootstepPlan, Observation, Phase, Pose2, mid_pose
from robots import GRAVITY, RobotDescription


@dataclass(frozen=True)
class ZmpSteppingParams(TwoWorldsParams):
    """Parameters of the ZMP-stepping COM stage (the feedback and two-worlds settings are inherited)."""

    step_time: float = param(0.8, "s", "stepping time T from the start of a step to touchdown", gt=0.0)
    min_remaining_time: float = param(
        0.001, "s", "floor on the remaining time T in the ZMP law (11) (at least one cycle)", gt=0.0
    )
    min_swing_time: float = param(
        0.3, "s", "touchdown is postponed while the foot is down so a swing lasts this long", gt=0.0
    )
    swing_height: float | None = param(
        None, "m", "apex h of the vertical swing profile h sin^2(pi u); default: the robot's", ge=0.0
    )
    standing_gain: float = param(
        2.0, "-", "gain k of the standing regulator x_Z = x_d + k (xi - x_d)", gt=1.0
    )
    liftoff_margin: float = param(
        0.0, "m", "lift-off once the law's ZMP is this far inside the support sole", ge=0.0
    )
    momentum_gain: float = param(
        0.0,
        "-",
        "share of the legs' angular-momentum CoP offset -dL/dt/(m g) the law compensates (0: none; "
        "needs the robot's URDF and measured joint states)",
        ge=0.0,
        le=1.0,
    )
    max_liftoff_wait: float = param(
        1.0,
        "s",
        "lift-off is forced once a step has been postponed this long past its nominal lift-off "
        "(a capture point the saturated ZMP cannot move any more needs the step)",
        gt=0.0,
    )
    momentum_filter_time: float = param(0.015, "s", "time constant of the low-pass filter on dL/dt", gt=0.0)
    momentum_limit: float = param(0.03, "m", "bound on each component of the compensated offset", gt=0.0)

    def __post_init__(self) -> None:
        if not self.min_swing_time < self.step_time:
            raise ParameterError(
                f"min_swing_time = {self.min_swing_time} s must be < step_time = {self.step_time} s"
            )
        if not self.min_remaining_time < self.min_swing_time:
            raise ParameterError(
                f"min_remaining_time = {self.min_remaining_time} s must be < "
                f"min_swing_time = {self.min_swing_time} s"
            )


def zmp_law(xi: float, p: float, s: float, zeta: float, remaining: float) -> float:
    """Eq. (11), overflow-safe: the ZMP that puts the capture point on ``s`` at touchdown."""
    e = math.exp(-zeta * remaining)
    return p + 2.0 * (xi - p - e * (s - p)) / (1.0 - e * e)


class LegMomentum:
    """The CoP offset ``(-dL_y/dt, dL_x/dt) / (m g)`` of the robot's legs, from its kinematic model.

    ``L`` is the centroidal angular momentum of the URDF model at the measured joint state,
    with the trunk upright and not rotating, rotated by the trunk's yaw; ``dL/dt`` is its
    finite difference over a cycle, low-passed.

    Args:
        robot: description with a URDF and ``joint_names``.
        dt: control cycle [s].
        filter_time: time constant of the low-pass filter on ``dL/dt`` [s].

    Raises:
        ParameterError: the robot has no URDF, or pinocchio is missing.
    """

    def __init__(self, robot: RobotDescription, dt: float, filter_time: float) -> None:
        if robot.urdf is None or not robot.joint_names:
            raise ParameterError(f"momentum_gain > 0 needs a robot with a URDF; {robot.name!r} has none")
        try:
            import pinocchio as pin
        except ImportError as exc:  # pragma: no cover - pinocchio comes with placo
            raise ParameterError("momentum_gain > 0 needs pinocchio: pip install pin") from exc
        self._pin = pin
        # a floating base left at rest with the identity orientation (a fixed-base model
        # would leave the trunk's mass out of the centroidal frame)
        model = pin.buildModelFromUrdf(str(robot.urdf), pin.JointModelFreeFlyer())
        self._model = model
        self._data = model.createData()
        joints = [model.joints[model.getJointId(n)] for n in robot.joint_names]
        self._q_index = np.array([j.idx_q for j in joints])
        self._v_index = np.array([j.idx_v for j in joints])
        self._q = pin.neutral(model)
        self._v = np.zeros(model.nv)
        self._weight = sum(inertia.mass for inertia in self._model.inertias) * GRAVITY
        self._share = min(1.0, dt / filter_time)
        self._dt = dt
        self.reset()

    def reset(self) -> None:
        """Forget the momentum history."""
        self._L: tuple[float, float] | None = None
        self.dLx = self.dLy = 0.0

    def update(self, q_joints: np.ndarray, dq_joints: np.ndarray) -> None:
        """Fold in one cycle's measured joint positions and velocities (``joint_names`` order)."""
        q, v = self._q, self._v
        q[self._q_index] = q_joints
        v[self._v_index] = dq_joints
        h = self._pin.computeCentroidalMomentum(self._model, self._data, q, v).angular
        Lx, Ly = float(h[0]), float(h[1])
        if self._L is not None:
            a = self._share
            self.dLx += a * ((Lx - self._L[0]) / self._dt - self.dLx)
            self.dLy += a * ((Ly - self._L[1]) / self._dt - self.dLy)
        self._L = (Lx, Ly)

    def offset(self, yaw: float) -> tuple[float, float]:
        """World CoP offset [m] for a trunk yawed by ``yaw`` [rad]."""
        ox, oy = -self.dLy / self._weight, self.dLx / self._weight
        c, s = math.cos(yaw), math.sin(yaw)
        return c * ox - s * oy, s * ox + c * oy


@COM_STAGES.register("zmp-stepping")
class ZmpStepping(ComStage):
    """The paper's continuous controller: closed-form ZMP law (11) and swing law (16)."""

    Params = ZmpSteppingParams
    summary = "closed-form ZMP law (11) placing the capture point on the target at touchdown"

    def __init__(self, params: ZmpSteppingParams, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        self.zeta = robot.zeta
        self._height = robot.swing_height if params.swing_height is None else params.swing_height
        self._sole = robot.sole
        self._floor = max(params.min_remaining_time, dt)
        self._sole_cx = 0.5 * (robot.sole.x_min + robot.sole.x_max)
        self._sole_cy = 0.5 * (robot.sole.y_min + robot.sole.y_max)
        self._stance_relative, self._target_relative = params.maps_stance, params.maps_target
        self._momentum = (
            LegMomentum(robot, dt, params.momentum_filter_time) if params.momentum_gain > 0.0 else None
        )
        self._reset_state()

    def _reset_state(self) -> None:
        self.reference = ComReference.from_params(self.params, self.zeta, self.dt)
        self._t_touchdown: float | None = None
        self._swing: Foot | None = None
        self._t_liftoff = 0.0
        self._placed = PlacedFeet()  # where each foot was last put down
        self._worlds = TwoWorlds(self._placed)  # the measured world and the IK's
        self._swing_foot = SwingFoot(self._height, self.dt)
        self._target: Pose2 | None = None
        self.steps = 0
        self.postponed = 0
        self.forced_liftoffs = 0
        self._t_step = 0.0
        self.saturated_cycles = 0

    def reset(self, obs: Observation) -> None:
        self._reset_state()
        if self._momentum is not None:
            self._momentum.reset()
        self.reference.reset(obs)
        self._placed.reset(obs)

    def stats(self) -> dict:
        return {
            "touchdowns": self.steps,
            "touchdowns_postponed": self.postponed,
            "liftoffs_forced": self.forced_liftoffs,
            "zmp_saturated_cycles": self.saturated_cycles,
        }

    @property
    def swing_latched(self) -> Foot | None:
        return self._swing

    def capture_point(self) -> tuple[float, float]:
        """The reference's capture point, in the measured world (moved with the support foot)."""
        return self._worlds.point_to_measured(self.reference.capture_point())

    def swing_state(self) -> tuple[Pose2, tuple[float, float, float]] | None:
        if self._swing is None:
            return None
        return self._worlds.swing_to_measured(*self._swing_foot.state())

    @property
    def time_to_touchdown(self) -> float | None:
        return self._time_left

    _time_left: float | None = None

    def sole_centre(self, pose: Pose2) -> tuple[float, float]:
        """World position of the sole centre of a foot at ``pose``."""
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        return pose.x + c * self._sole_cx - s * self._sole_cy, pose.y + s * self._sole_cx + c * self._sole_cy

    def step(self, obs: Observation, plan: FootstepPlan) -> Command:
        ref = self.reference
        relative = self._stance_relative
        ref.update(self._worlds.measured_state(obs, self._swing) if relative else obs)
        params = self.params
        t = obs.t
        zeta = self.zeta
        dx, dy = self._momentum_offset(obs)
        xi_x, xi_y = ref.capture_point()
        # with stance_relative, the law works in the IK's world: the feet on the ground where
        # they were placed, consistent with the reference state
        if relative:
            left, right = self._placed.left, self._placed.right
        else:
            left, right = obs.T_world_left, obs.T_world_right
        sole = self._sole
        # the feet on the ground are held where they were put down (the IK's own poses),
        # not at their measured poses: fed back through the IK, the measured poses of
        # loaded feet close a loop through the servos that vibrates in double support
        T_world_left, T_world_right = self._placed.left, self._placed.right
        z_left = z_right = 0.0
        touchdown = False
        phase = Phase.DOUBLE
        swing = self._swing
        target = plan.T_world_target if plan.T_world_target is not None else self._target
        if swing is None and plan.swing is None:
            # no step due: capture-point regulator towards the centre of the feet
            self._t_touchdown = None
            self._time_left = None
            lx, ly = self.sole_centre(left)
            rx, ry = self.sole_centre(right)
            mx, my = 0.5 * (lx + rx) - dx, 0.5 * (ly + ry) - dy
            k = params.standing_gain
            zx, zy = mx + k * (xi_x - mx) + dx, my + k * (xi_y - my) + dy
            zmp = project(support_polygon(left, right, sole), zx, zy)
        else:
            if swing is None:
                support = plan.swing.other
            else:
                support = swing.other
            T_world_support = self._placed[support] if relative else obs.foot(support)
            px, py = self.sole_centre(T_world_support)
            px, py = px - dx, py - dy  # the law for the reference (see the momentum offset)
            if self._target_relative:
                # the target is in the measured world; the IK's is where the feet were put down
                target_ik = self._worlds.target_to_commanded(obs, support, target)
            else:
                target_ik = target
            sx, sy = self.sole_centre(target_ik)
            if self._t_touchdown is None:
                self._t_touchdown = t + params.step_time
                self._t_step = t
            if swing is None:
                remaining = max(self._t_touchdown - t, self._floor)
                zx = zmp_law(xi_x, px, sx, zeta, remaining) + dx
                zy = zmp_law(xi_y, py, sy, zeta, remaining) + dy
                waited = t - self._t_step - (params.step_time - params.min_swing_time)
                if waited >= params.max_liftoff_wait:
                    self.forced_liftoffs += 1
                    swing = self._liftoff(plan.swing, obs, t)
                elif in_sole(T_world_support, sole, zx, zy, params.liftoff_margin):
                    swing = self._liftoff(plan.swing, obs, t)
                elif self._t_touchdown - t < params.min_swing_time:
                    self._t_touchdown = t + params.min_swing_time
                    self.postponed += 1
            if swing is None:
                self._time_left = self._t_touchdown - t
                if self._time_left <= params.min_swing_time + 1e-9:
                    # postponed: pinned at min_swing_time, the law has its fixed point where
                    # z = xi, outside the lift-off zone for long steps; regulate xi to
                    # xi* = P + e (S - P) instead, from where the law's ZMP is P (lift-off)
                    e = math.exp(-zeta * params.min_swing_time)
                    tx, ty = px + e * (sx - px), py + e * (sy - py)
                    k = params.standing_gain
                    zx, zy = tx + k * (xi_x - tx) + dx, ty + k * (xi_y - ty) + dy
                zmp = project(support_polygon(left, right, sole), zx, zy)
            else:
                time_left = self._t_touchdown - t
                self._time_left = time_left
                remaining = max(time_left, self._floor)
                zx = zmp_law(xi_x, px, sx, zeta, remaining) + dx
                zy = zmp_law(xi_y, py, sy, zeta, remaining) + dy
                zmp = clip_to_sole(T_world_support, sole, zx, zy)
                pose, z, touchdown = self._swing_motion(target_ik, t, time_left)
                if swing is Foot.LEFT:
                    T_world_left, z_left = pose, z
                else:
                    T_world_right, z_right = pose, z
                phase = Phase.single(support)
            if zmp[0] != zx or zmp[1] != zy:
                self.saturated_cycles += 1
        self._target = target
        ref.integrate((zmp[0] - dx, zmp[1] - dy) if self._momentum is not None else zmp)
        com_x, com_y = ref.com_target()
        command = Command(
            phase=phase,
            p_world_com=(com_x, com_y, self.robot.com_height),
            v_world_com=(ref.vx, ref.vy, 0.0),
            p_world_zmp=self._worlds.to_measured(obs, zmp) if relative else zmp,
            T_world_left=T_world_left,
            T_world_right=T_world_right,
            z_left=z_left,
            z_right=z_right,
            swing=swing if swing is not None else plan.swing,
            T_world_target=target if (swing is not None or plan.swing is not None) else None,
            time_to_touchdown=self._time_left,
            touchdown=touchdown,
        )
        if touchdown:
            self._placed.put(swing, T_world_left if swing is Foot.LEFT else T_world_right)
            self._swing = None
            self._t_touchdown = None
            self._time_left = None
            self._worlds.clear_support()
            self.steps += 1
        return command

    def _momentum_offset(self, obs: Observation) -> tuple[float, float]:
        """The compensated share of the legs' momentum CoP offset [m] (0 when off)."""
        momentum = self._momentum
        if momentum is None:
            return 0.0, 0.0
        if obs.q_joints is None or obs.dq_joints is None:
            raise ParameterError("momentum_gain > 0 needs a plant that measures the joint states")
        momentum.update(obs.q_joints, obs.dq_joints)
        ox, oy = momentum.offset(mid_pose(obs.T_world_left, obs.T_world_right).yaw)
        k, limit = self.params.momentum_gain, self.params.momentum_limit
        ox, oy = k * ox, k * oy
        return (
            limit if ox > limit else -limit if ox < -limit else ox,
            limit if oy > limit else -limit if oy < -limit else oy,
        )

    def _liftoff(self, foot: Foot, obs: Observation, t: float) -> Foot:
        self._swing = foot
        self._t_liftoff = t
        if self._t_touchdown - t < self.params.min_swing_time:
            self._t_touchdown = t + self.params.min_swing_time
            self.postponed += 1
        self._swing_foot.start(self._placed[foot])
        return foot

    def _swing_motion(self, target: Pose2, t: float, time_left: float) -> tuple[Pose2, float, bool]:
        """Advance the swing foot one cycle; returns its pose, height and touchdown flag."""
        progress = (t + self.dt - self._t_liftoff) / (self._t_touchdown - self._t_liftoff)
        return self._swing_foot.advance(target, time_left, progress)
