"""PlaCo's own walk (``FootstepsPlannerNaive`` + ``WalkPatternGenerator``) as a locomotion stage.

An independent peer: footsteps, timing, COM and swing trajectories all come from PlaCo
(Rhoban, https://github.com/Rhoban/placo); this module only translates between PlaCo and
the workbench's types.

**Planning.** The goal body pose ``phi_B^d`` gives the two foot targets, its canonical
stance ``phi_B^d (+) {0, +-w, 0}`` (PlaCo's ``feet_spacing`` is ``2 w``).
``FootstepsPlannerNaive.configure`` takes them, ``plan`` lists the footsteps from the
current feet (the first swing foot is the one on the side the goal lies, laterally, else
towards which it turns, else the one further from its target), ``make_supports`` (with
``t_start`` = now, start and end double supports, double supports between steps) turns them
into supports, and ``WalkPatternGenerator.plan`` solves the COM trajectory (a QP over the
whole walk, ZMP kept in the supports, soft reference at the support centres) from the
current COM. A robot whose feet are already on their targets (within ``goal_tolerance``)
does not plan: PlaCo's naive planner would still take one step per foot.

**Re-planning.** When the goal changes, the stage re-plans with PlaCo's own
``replan_supports`` + ``replan``, which keep the current support and the swing foot's
motion and re-plan the footsteps after it. PlaCo allows this only from a single support
that is neither a start nor an end support and whose next support is not the end support
(``WalkPatternGenerator.can_replan_supports``); it **refuses in double support** (start,
between steps, end) **and in the last single support before the end**. A refused re-plan
is counted by reason (``replan_refused_double_support``, ``..._start_support``,
``..._end_support``: once per goal change and reason) and retried every cycle until PlaCo
allows it; the cycles spent waiting are counted too. Once the walk has ended (past the
trajectory's end, the COM at rest on the end support) a new goal is planned afresh
(``fresh_plans``). With ``replan_period`` > 0 the stage also re-plans periodically toward the
same goal, whenever PlaCo allows it (off by default: on a plant that follows the
trajectory nothing changes, and a re-plan costs 10-25 ms).

**Commands.** Each cycle the trajectory is sampled: the swing foot's pose (x, y, yaw and
sole height) at the end of the cycle, the ZMP and the support phase at mid-cycle
(``get_p_world_ZMP``); ``touchdown`` is set in the last cycle of a single support (the
swing foot is then put exactly on its footstep). The feet on the ground are commanded
where they were put down (:class:`~controllers.base.PlacedFeet`: PlaCo's footsteps, since
walks are planned from the placed feet), not at their measured poses. PlaCo plans open
loop from its own COM state; on a plant whose COM obeys the COM-ZMP model, the ZMP alone
would let numerical drift grow as ``exp(zeta t)``. The commanded ZMP therefore adds the
usual DCM tracking term ``z = z_traj + k (xi - xi_traj)`` on the stabilizer's COM state,
which is integrated with that ZMP (minus the stabilizer's momentum offset) and is the COM
target given to the IK. ``dcm_gain`` ``k`` > 1 makes the DCM error decay at
``zeta (k - 1)``; 0 plays PlaCo's ZMP open loop. The ZMP is saturated into the current
support polygon of the placed feet (counted).

PlaCo prints from C++ (e.g. a warning about head frames when the robot loads); the
constructor and the planning calls run with file descriptors 1 and 2 sent to /dev/null.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import placo

from controllers.base import LocomotionStage, PlacedFeet
from controllers.geometry import clip_to_sole, in_sole, project, support_polygon
from controllers.lipm import LipmStepper
from controllers.params import ControllerError, ParameterError, param
from controllers.quiet import silenced_fds
from controllers.registry import LOCOMOTION_STAGES
from controllers.types import Command, ComState, Foot, Observation, Phase, Pose2, mid_pose, wrap_angle
from robots import GRAVITY, RobotDescription

_SIDE = {Foot.LEFT: placo.HumanoidRobot_Side.left, Foot.RIGHT: placo.HumanoidRobot_Side.right}


def T_world(pose: Pose2, z: float = 0.0) -> np.ndarray:
    """Homogeneous 4 x 4 transform of a planar pose at height ``z``."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    T = np.eye(4)
    T[0, 0], T[0, 1], T[1, 0], T[1, 1] = c, -s, s, c
    T[0, 3], T[1, 3], T[2, 3] = pose.x, pose.y, z
    return T


def planar(T: np.ndarray) -> tuple[Pose2, float]:
    """Planar pose and height of a 4 x 4 transform."""
    return Pose2(float(T[0, 3]), float(T[1, 3]), math.atan2(T[1, 0], T[0, 0])), float(T[2, 3])


@dataclass(frozen=True)
class PlacoWalkParams:
    """Parameters of the PlaCo walk (PlaCo's ``HumanoidParameters``, scaled to the robot)."""

    single_support_time: float = param(0.7, "s", "single support duration (a step lasts ss + ds)", gt=0.0)
    double_support_time: float = param(0.1, "s", "double support between steps", ge=0.0)
    startend_double_support_time: float = param(
        0.5, "s", "double support at the start and at the end of a walk", gt=0.0
    )
    single_support_timesteps: int = param(14, "-", "PlaCo planning steps per single support", ge=1)
    max_step_forward: float = param(
        0.09, "m", "walk_max_dx_forward: step length forward of the neutral stance", gt=0.0
    )
    max_step_backward: float = param(0.05, "m", "walk_max_dx_backward", gt=0.0)
    max_step_lateral: float = param(
        0.02, "m", "walk_max_dy: lateral step from the neutral stance (inward and outward)", gt=0.0
    )
    max_step_yaw: float = param(15.0, "deg", "walk_max_dtheta: yaw of a step relative to the support", gt=0.0)
    zmp_margin: float = param(0.01, "m", "PlaCo keeps its ZMP this far inside the supports", ge=0.0)
    zmp_reference_weight: float = param(0.1, "-", "PlaCo's weight of the ZMP reference", gt=0.0)
    swing_height: float | None = param(None, "m", "walk_foot_height; default: the robot's", ge=0.0)
    foot_rise_ratio: float = param(0.2, "-", "walk_foot_rise_ratio of PlaCo's swing", ge=0.0, le=1.0)
    dcm_gain: float = param(3.0, "-", "k in z = z_traj + k (xi - xi_traj) (0: PlaCo's ZMP open loop)", ge=0.0)
    replan_period: float = param(
        0.0, "s", "also re-plan periodically toward the same goal (0: only on goal changes)", ge=0.0
    )
    goal_tolerance: float = param(0.002, "m", "feet this close to their targets do not walk", gt=0.0)
    goal_tolerance_yaw: float = param(1.0, "deg", "yaw tolerance of that", gt=0.0)

    def __post_init__(self) -> None:
        if self.dcm_gain != 0.0 and not self.dcm_gain > 1.0:
            raise ParameterError(f"dcm_gain = {self.dcm_gain}: must be 0 (open loop) or > 1")


@LOCOMOTION_STAGES.register("placo-walk")
class PlacoWalk(LocomotionStage):
    """PlaCo's naive footstep planner and walk pattern generator, re-planned on goal changes."""

    Params = PlacoWalkParams
    summary = "PlaCo's FootstepsPlannerNaive + WalkPatternGenerator (Rhoban), re-planned when allowed"

    def __init__(self, params: PlacoWalkParams, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        if robot.urdf is None:
            raise ControllerError(f"placo-walk needs a URDF; robot {robot.name!r} has none")
        half = 0.5 * min(robot.sole.length, robot.sole.width)
        if not params.zmp_margin < half:
            raise ParameterError(
                f"zmp_margin = {params.zmp_margin} m: leaves nothing of the {robot.sole.length} x "
                f"{robot.sole.width} m sole (must be < {half:g} m)"
            )
        with silenced_fds():
            self.model = placo.HumanoidRobot(str(robot.urdf))
        self.parameters = self._humanoid_parameters()
        self.w = robot.rail_half_width
        self.zeta = math.sqrt(GRAVITY / robot.com_height)
        self._sole = robot.sole
        self._tol_yaw = params.goal_tolerance_yaw
        self.sub_timings_ns = {"placo_plan": 0, "placo_sample": 0}
        self._reset_state()

    def _humanoid_parameters(self) -> placo.HumanoidParameters:
        p, robot = self.params, self.robot
        hp = placo.HumanoidParameters()
        hp.single_support_duration = p.single_support_time
        hp.single_support_timesteps = p.single_support_timesteps
        hp.double_support_ratio = p.double_support_time / p.single_support_time
        hp.startend_double_support_ratio = p.startend_double_support_time / p.single_support_time
        hp.walk_com_height = robot.com_height
        hp.walk_foot_height = robot.swing_height if p.swing_height is None else p.swing_height
        hp.walk_foot_rise_ratio = p.foot_rise_ratio
        hp.walk_trunk_pitch = 0.0
        hp.feet_spacing = 2.0 * robot.rail_half_width
        hp.foot_length = robot.sole.length
        hp.foot_width = robot.sole.width
        # PlaCo's sole is centred on the foot frame; ours is offset: aim at its centre
        hp.foot_zmp_target_x = 0.5 * (robot.sole.x_min + robot.sole.x_max)
        hp.foot_zmp_target_y = 0.0
        hp.walk_max_dx_forward = p.max_step_forward
        hp.walk_max_dx_backward = p.max_step_backward
        hp.walk_max_dy = p.max_step_lateral
        hp.walk_max_dtheta = p.max_step_yaw
        hp.zmp_margin = p.zmp_margin
        hp.zmp_reference_weight = p.zmp_reference_weight
        return hp

    # -- state -------------------------------------------------------------------------

    def _reset_state(self) -> None:
        self.planner = placo.FootstepsPlannerNaive(self.parameters)
        self.wpg = placo.WalkPatternGenerator(self.model, self.parameters)
        self.trajectory = None
        self._goal: Pose2 | None = None  # goal of the current trajectory
        self._pending: Pose2 | None = None  # a goal not planned yet
        self._refused: set[str] = set()  # reasons already counted for the pending goal
        self._t_last_plan = 0.0
        self._com_rest: tuple[float, float] | None = None
        self.counts = {
            "placo_plans": 0,
            "placo_fresh_plans": 0,
            "placo_replans": 0,
            "placo_replans_periodic": 0,
            "placo_replan_failed": 0,
            "replan_refused_double_support": 0,
            "replan_refused_start_support": 0,
            "replan_refused_end_support": 0,
            "replan_refused_cycles": 0,
            "touchdowns": 0,
            "zmp_saturated_cycles": 0,
        }
        self.plan_times_ms: list[float] = []
        self._lipm = LipmStepper(self.zeta, self.dt)
        self.placed = PlacedFeet()  # where the feet were put down (commanded there)

    def reset(self, obs: Observation) -> None:
        self._reset_state()
        self.placed.reset(obs)
        self._com_rest = (obs.p_world_com[0], obs.p_world_com[1])

    def stats(self) -> dict:
        out = dict(self.counts)
        if self.plan_times_ms:
            out["placo_plan_ms_median"] = round(float(np.median(self.plan_times_ms)), 3)
            out["placo_plan_ms_max"] = round(float(np.max(self.plan_times_ms)), 3)
        return out

    # -- planning ----------------------------------------------------------------------

    def targets(self, goal: Pose2) -> tuple[Pose2, Pose2]:
        """Left and right foot targets: the canonical stance at the goal."""
        return goal.compose(0.0, self.w), goal.compose(0.0, -self.w)

    def _arrived(self, obs: Observation, goal: Pose2) -> bool:
        left, right = self.targets(goal)
        for pose, target in ((self.placed.left, left), (self.placed.right, right)):
            dist, dyaw = pose.distance(target)
            if dist > self.params.goal_tolerance or dyaw > self._tol_yaw:
                return False
        return True

    def first_swing(self, obs: Observation, goal: Pose2) -> Foot:
        """The foot that steps first: towards the goal's side, or its turn, or further."""
        placed = self.placed
        body = mid_pose(placed.left, placed.right)
        _, lateral = body.inverse_apply(goal.x, goal.y)
        if abs(lateral) > 0.25 * self.w:
            return Foot.LEFT if lateral > 0.0 else Foot.RIGHT
        turn = wrap_angle(goal.yaw - body.yaw)
        if abs(turn) > math.radians(5.0):
            return Foot.LEFT if turn > 0.0 else Foot.RIGHT
        left, right = self.targets(goal)
        d_left = sum(placed.left.distance(left))
        d_right = sum(placed.right.distance(right))
        return Foot.LEFT if d_left >= d_right else Foot.RIGHT

    def _configure(self, goal: Pose2) -> None:
        left, right = self.targets(goal)
        self.planner.configure(T_world(left), T_world(right))

    def _plan_fresh(self, obs: Observation, goal: Pose2, t: float) -> None:
        """A new walk from the placed feet, from the reference COM at rest."""
        self._configure(goal)
        swing = self.first_swing(obs, goal)
        placed = self.placed
        with silenced_fds():
            footsteps = self.planner.plan(_SIDE[swing], T_world(placed.left), T_world(placed.right))
            supports = placo.FootstepsPlanner.make_supports(
                footsteps, t, True, self.parameters.has_double_support(), True
            )
            ref = self._com_now
            com = np.array([ref.x, ref.y, self.robot.com_height])
            try:
                self.trajectory = self.wpg.plan(supports, com, t)
            except RuntimeError as exc:  # PlaCo's QP found no trajectory for these settings
                raise ControllerError(f"placo-walk: PlaCo could not plan at t = {t:.3f} s ({exc})") from None
        self.counts["placo_plans"] += 1
        self._new_trajectory(t)

    def _new_trajectory(self, t: float) -> None:
        self._t_last_plan = t
        end = self.trajectory.get_p_world_CoM(self.trajectory.t_end)
        self._com_rest = (float(end[0]), float(end[1]))  # where the walk ends, at rest

    def _refusal(self, t: float) -> str | None:
        """Why PlaCo would refuse to re-plan at ``t`` (None: it allows it)."""
        traj = self.trajectory
        if self.wpg.can_replan_supports(traj, t):
            return None
        support = traj.get_support(t)
        if support.start:
            return "start_support"
        if support.end or traj.get_next_support(t, 1).end:
            return "end_support"
        return "double_support"

    def _replan(self, goal: Pose2, t: float) -> bool:
        self._configure(goal)
        with silenced_fds():
            try:
                supports = self.wpg.replan_supports(self.planner, self.trajectory, t, self._t_last_plan)
                trajectory = self.wpg.replan(supports, self.trajectory, t)
            except RuntimeError as exc:
                raise ControllerError(
                    f"placo-walk: PlaCo could not re-plan at t = {t:.3f} s ({exc})"
                ) from None
        if not trajectory.replan_success:
            self.counts["placo_replan_failed"] += 1
        self.trajectory = trajectory
        self._new_trajectory(t)
        return True

    def _update_plan(self, obs: Observation, goal: Pose2, t: float) -> None:
        if goal != self._goal and goal != self._pending:
            self._pending = goal
            self._refused = set()
        periodic = (
            self.params.replan_period > 0.0
            and self.trajectory is not None
            and t - self._t_last_plan >= self.params.replan_period - 1e-9
            and t < self.trajectory.t_end
        )
        if self._pending is None and not periodic:
            return
        if self._pending is None:  # periodic, same goal
            if self._refusal(t) is None:
                self._replan(self._goal, t)
                self.counts["placo_replans_periodic"] += 1
            return
        goal = self._pending
        if self.trajectory is None or t >= self.trajectory.t_end - 1e-9:
            if not self._arrived(obs, goal):
                self._plan_fresh(obs, goal, t)
                if self._goal is not None:
                    self.counts["placo_fresh_plans"] += 1
            else:
                self.trajectory = None
            self._goal, self._pending = goal, None
            return
        reason = self._refusal(t)
        if reason is not None:
            self.counts["replan_refused_cycles"] += 1
            if reason not in self._refused:
                self._refused.add(reason)
                self.counts[f"replan_refused_{reason}"] += 1
            return
        self._replan(goal, t)
        self.counts["placo_replans"] += 1
        self._goal, self._pending = goal, None

    # -- one cycle ---------------------------------------------------------------------

    def _phase(self, t: float) -> Phase:
        traj = self.trajectory
        if t >= traj.t_end or traj.support_is_both(t):
            return Phase.DOUBLE
        side = traj.support_side(t)
        return Phase.LEFT_SUPPORT if side == _SIDE[Foot.LEFT] else Phase.RIGHT_SUPPORT

    def step(self, obs: Observation, goal: Pose2, com: ComState | None = None) -> Command:
        if com is None:
            com = ComState.measured_from(obs)
        clock = time.perf_counter_ns
        t0 = clock()
        t = obs.t
        h = self.dt
        self._com_now = com
        self._update_plan(obs, goal, t)
        t1 = clock()
        if t1 - t0 > 1_000_000:
            self.plan_times_ms.append((t1 - t0) / 1e6)
        traj = self.trajectory
        left, right = self.placed.left, self.placed.right
        zeta = self.zeta
        if traj is None or t >= traj.t_end:
            command = self._stand(obs, com)
        else:
            t_end = min(t + h, traj.t_end)
            phase = self._phase(t + 0.5 * h)
            z_traj = traj.get_p_world_ZMP(t + 0.5 * h, zeta)
            T_left, z_left = planar(traj.get_T_world_left(t_end))
            T_right, z_right = planar(traj.get_T_world_right(t_end))
            support = phase.support
            swing = None if support is None else support.other
            touchdown = False
            target = None
            time_left = None
            if swing is not None:
                t_part_end = traj.get_part_t_end(t + 0.5 * h)
                time_left = t_part_end - t
                touchdown = t + 1.5 * h > t_part_end
                landing, _ = planar(traj.get_next_support(t + 0.5 * h, 1).footstep_frame(_SIDE[swing]))
                target = landing
                if touchdown:
                    if swing is Foot.LEFT:
                        T_left, z_left = landing, 0.0
                    else:
                        T_right, z_right = landing, 0.0
            # the feet on the ground where they were put down (PlaCo's footsteps, planned
            # from the placed feet), not at their measured poses
            placed = self.placed
            if support is not None:
                if support is Foot.LEFT:
                    T_left, z_left = placed.left, 0.0
                else:
                    T_right, z_right = placed.right, 0.0
            else:
                T_left, T_right, z_left, z_right = placed.left, placed.right, 0.0, 0.0
            k = self.params.dcm_gain
            # the reference DCM at the start of the cycle against the trajectory's; the
            # reference is integrated with the commanded ZMP and is the IK's COM target
            c0 = traj.get_p_world_CoM(t)
            v0 = traj.get_v_world_CoM(t)
            xi_x, xi_y = com.capture_point(zeta)
            ex = xi_x - (c0[0] + v0[0] / zeta)
            ey = xi_y - (c0[1] + v0[1] / zeta)
            zx, zy = float(z_traj[0]) + k * ex, float(z_traj[1]) + k * ey
            zmp = self._saturate(support, left, right, zx, zy)
            (com_x, vx), (com_y, vy) = self._next_com(com, zmp)
            command = Command(
                phase=phase,
                p_world_com=(com_x, com_y, self.robot.com_height),
                v_world_com=(vx, vy, 0.0),
                p_world_zmp=zmp,
                T_world_left=T_left,
                T_world_right=T_right,
                z_left=z_left,
                z_right=z_right,
                swing=swing,
                T_world_target=target,
                time_to_touchdown=time_left,
                touchdown=touchdown,
            )
            if touchdown:
                self.counts["touchdowns"] += 1
                placed.put(swing, landing)
        t2 = clock()
        self.sub_timings_ns["placo_plan"] = t1 - t0
        self.sub_timings_ns["placo_sample"] = t2 - t1
        return command

    def _next_com(
        self, com: ComState, zmp: tuple[float, float]
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """The reference after the cycle: the LIPM under the CoP minus the legs' offset."""
        dx, dy = com.zmp_offset
        return self._lipm.step(com.x, com.vx, zmp[0] - dx), self._lipm.step(com.y, com.vy, zmp[1] - dy)

    def _saturate(self, support: Foot | None, left: Pose2, right: Pose2, zx: float, zy: float):
        sole = self._sole
        if support is None:
            zmp = project(support_polygon(left, right, sole), zx, zy)
        else:
            foot = left if support is Foot.LEFT else right
            zmp = (zx, zy) if in_sole(foot, sole, zx, zy) else clip_to_sole(foot, sole, zx, zy)
        if zmp[0] != zx or zmp[1] != zy:
            self.counts["zmp_saturated_cycles"] += 1
        return zmp

    def _stand(self, obs: Observation, com: ComState) -> Command:
        """No walk under way: hold the COM where the last walk left it (DCM regulator)."""
        cx, cy = self._com_rest if self._com_rest is not None else obs.p_world_com[:2]
        k = max(self.params.dcm_gain, 2.0)
        xi_x, xi_y = com.capture_point(self.zeta)
        zmp = self._saturate(
            None, self.placed.left, self.placed.right, cx + k * (xi_x - cx), cy + k * (xi_y - cy)
        )
        (com_x, vx), (com_y, vy) = self._next_com(com, zmp)
        return Command(
            phase=Phase.DOUBLE,
            p_world_com=(com_x, com_y, self.robot.com_height),
            v_world_com=(vx, vy, 0.0),
            p_world_zmp=zmp,
            T_world_left=self.placed.left,
            T_world_right=self.placed.right,
        )
