"""The ``herdt-mpc`` locomotion stage: the step timeline, the solves, the reference between them."""

from __future__ import annotations

import bisect
import math
import time
from typing import Any

import numpy as np
from mypy_extensions import mypyc_attr

from controllers.base import LocomotionStage, PlacedFeet
from controllers.com.frames import moved
from controllers.geometry import contains, support_polygon
from controllers.lipm import LipmStepper
from controllers.mpc.herdt.buffers import _History, _Plan, _Ring, _Stats
from controllers.mpc.herdt.params import HerdtMpcParams
from controllers.mpc.herdt.problem import HerdtQp, build_qp, window_reference
from controllers.mpc.herdt.reference import Reference, preview_reference
from controllers.mpc.herdt.support import FootRef, Polygon, StepPreview, SupportPlan
from controllers.mpc.herdt.terms import prepare_grid, prepare_pattern
from controllers.mpc.prediction import advance
from controllers.mpc.qp import QpOutcome, make_backend
from controllers.params import ParameterError
from controllers.registry import LOCOMOTION_STAGES
from controllers.swing import SwingFoot
from controllers.types import Command, ComState, Foot, Observation, Phase, Pose2, mid_pose, wrap_angle
from robots import RobotDescription

WALK, STAND = "walk", "stand"  # the stage's modes
# which sole holds each sample: (foot, previous, share, hull, u) per sample (_support_layout)
_Ints = tuple[int, ...]
_Layout = tuple[_Ints, _Ints, tuple[float, ...], _Ints, tuple[float | None, ...]]


PREPARED_GRIDS_MAX = 200
"""Grids (first intervals, in cycles) prepared when the stage is built, at most (the caches hold 512)."""
PREPARED_HORIZON_MAX = 64
"""Longest horizon [samples] whose grids are prepared when the stage is built (memory: N^2 per grid)."""


@mypyc_attr(allow_interpreted_subclasses=True)  # its subclasses may be interpreted (workbench compile)
class HerdtMpc(LocomotionStage):
    """Herdt et al. 2010 MPC: jerk LIPM, previewed footsteps as variables, velocity from the goal."""

    Params = HerdtMpcParams
    summary = "Herdt et al. 2010 MPC with automatic footstep placement (QP per solve: DAQP/qpsolvers/CasADi)"

    def __init__(self, params: HerdtMpcParams, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        p = params
        self.zeta = robot.zeta
        self.sole = robot.sole
        self.sole_centre = (
            0.5 * (robot.sole.x_min + robot.sole.x_max),
            0.5 * (robot.sole.y_min + robot.sole.y_max),
        )
        region = p.step_region if p.step_region is not None else robot.step_region
        self.region = tuple((float(x), float(y)) for x, y in region)
        self.yaw_range = p.step_yaw_range if p.step_yaw_range is not None else robot.step_yaw_range
        self.swing_height = robot.swing_height if p.swing_height is None else p.swing_height
        cycles = {}
        for name in (
            "sampling_period", "single_support_time", "double_support_time", "start_double_support_time",
            "replan_period",
        ):  # fmt: skip
            value = getattr(p, name)
            ratio = value / dt
            count = int(round(ratio))
            if count < 1:
                raise ParameterError(
                    f"locomotion.{name} = {value} s: must be at least one control cycle (plant.dt = {dt} s)"
                )
            if abs(ratio - count) > 1e-6:
                raise ParameterError(
                    f"locomotion.{name} = {value} s: must be a whole multiple of the control cycle "
                    f"plant.dt = {dt} s (the timeline runs in cycles)"
                )
            cycles[name] = count
        self.k_T = cycles["sampling_period"]
        self.k_ss = cycles["single_support_time"]
        self.k_ds = cycles["double_support_time"]
        self.k_start = cycles["start_double_support_time"]
        self.k_replan = cycles["replan_period"]
        self.k_freeze = int(round(p.freeze_time / dt))
        self.backend = make_backend(p.solver, p.qp_eps, p.qp_max_iter)
        self._lipm = LipmStepper(self.zeta, dt)
        self.sub_timings_ns = {"qp": 0, "qp_build": 0}
        # the grid's intervals, by the cycles to its first sample, and what depends on them
        # alone, computed here for every first interval when that fits the grid caches
        # (else each grid is computed at its first solve, and cached)
        self._intervals = {gap: self._grid_intervals(gap) for gap in range(1, self.k_T + 1)}
        self._weights = weights = (p.weight_velocity, p.weight_zmp, p.weight_jerk)
        self._windows = {mode: self._velocity_window(mode) for mode in (WALK, STAND)}
        self._cycles: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # see _cycles_ago
        self._layouts: dict[tuple[int, int, int], _Layout] = {}  # see _support_layout
        self._touchdowns: dict[tuple[int, int, int], tuple[float, ...]] = {}  # see _touchdown_times
        self._last_hull: tuple[Pose2, Pose2, tuple[tuple[float, float], ...]] | None = None  # see _hull
        if self.k_T <= PREPARED_GRIDS_MAX and p.horizon <= PREPARED_HORIZON_MAX:
            for intervals in self._intervals.values():
                for window in {None, self._velocity_window(WALK)}:
                    prepare_grid(intervals, robot.zeta, p.sampling_period, weights, window)
            self._prepare_patterns()
        self._reset_state()

    # -- bookkeeping -------------------------------------------------------------------

    def _reset_state(self) -> None:
        self._zmp_offset = (0.0, 0.0)  # the CoP minus the model's ZMP, from the stabilizer [m]
        self._mode = STAND
        self._origin = 0  # cycle index where the current step (or standing) began
        self._ds_cycles = self.k_ds
        self._from_standing = True  # the current double support follows standing
        self._swing = Foot.LEFT
        self._support_pose: Pose2 | None = None
        self._swing_pose0: Pose2 | None = None  # swing foot before lift-off
        self._target: Pose2 | None = None
        self._frozen = False
        self._swing_foot = SwingFoot(self.swing_height, self.dt)
        self._plan: _Plan | None = None
        self._last_solve: int | None = None
        self._force_solve = True
        self._cx = (0.0, 0.0, 0.0)
        self._cy = (0.0, 0.0, 0.0)
        # whether the stabilizer's COM state is the measured one (restart from it at each
        # solve) or a reference (followed every cycle)
        self._from_measured = True
        self.placed = PlacedFeet()  # where the feet were put down (grounded feet commanded there)
        self._last_zmp: tuple[float, float] | None = None  # commanded ZMP of the last cycle
        self._zmp_lead = (0.0, 0.0)  # planned ZMP change from that cycle's middle to its end [m]
        self._history = _History(self.params.velocity_window_steps * (self.k_ds + self.k_ss) + 1)
        # running integral of the reference velocity followed each cycle [m]
        self._ref_history = _Ring(self._history.size)
        self._ref_path = (0.0, 0.0)
        self._trunk_yaw = 0.0
        self._stats = _Stats()

    def reset(self, obs: Observation) -> None:
        self._reset_state()
        k = self._cycle(obs)
        self._origin = k
        self.placed.reset(obs)
        self._cx, self._cy = self._measured_state(obs)
        self._history.fill(obs.p_world_com[:2])
        self._trunk_yaw = obs.T_world_body.yaw

    def _prepare_patterns(self) -> None:
        """Compute the pattern terms of the solves at every sampling period of a step, standing too.

        Solving every sampling period from a step's start (the default re-planning) meets
        only the grid whose first interval is a whole period, and on it these patterns: at
        each sampling period of a step (after a double support between steps or after
        standing), the first footstep frozen or not, a double support's hull of 4 to 8
        vertices; and standing. Only a plan's structure matters, so these plans are
        placeholders on a timeline from cycle 0 (this sets the timeline: call before
        :meth:`_reset_state`). Other patterns are computed at their first solve, and cached.
        """
        p = self.params
        intervals = self._intervals[self.k_T]
        terminal = p.terminal_constraint == "capture"
        n = p.horizon
        pose = Pose2(0.0, 0.0, 0.0)
        hulls = [tuple((float(i), 0.0) for i in range(size)) for size in range(4, 9)]  # their sizes matter

        def prepare(plan: SupportPlan, mode: str) -> None:
            prepare_pattern(
                plan, intervals, self.zeta, p.sampling_period, self._weights, self._windows[mode], terminal
            )

        for standing in hulls:
            feet: tuple[FootRef, ...] = (FootRef(0.0, pose=pose),)
            prepare(
                SupportPlan(feet, (0,) * n, (-1,) * n, (1.0,) * n, (0,) * n, (standing,), ((0.0, 0.0),) * n),
                STAND,
            )
        self._origin = 0
        for ds in {self.k_ds, self.k_start}:
            self._ds_cycles = ds
            length = ds + self.k_ss
            for rel in range(0, length, self.k_T):
                grid, _ = self._grid(rel)
                n_steps = len(self._touchdown_times(rel, grid[-1]))
                foot, previous, share, hull, centre_u = self._support_plan_layout(grid, n_steps)
                centre = tuple(None if u is None else (0.0, 0.0) for u in centre_u)
                frozen = (False, True) if n_steps and length - rel <= self.k_freeze else (False,)
                for first_known in frozen:
                    feet = (
                        FootRef(0.0, pose=pose),
                        *(
                            FootRef(0.0, pose=pose if i == 0 and first_known else None, index=i + 1)
                            for i in range(n_steps)
                        ),
                    )
                    for polygons in [(polygon,) for polygon in hulls] if hull[0] == 0 else [()]:
                        prepare(SupportPlan(feet, foot, previous, share, hull, polygons, centre), WALK)

    def _cycles_ago(self, t: np.ndarray) -> np.ndarray:
        """Cycles from each ``t <= 0`` s to now, at most the rings' (kept for the grids' read-only ``t``)."""
        known = self._cycles.get(id(t))
        if known is not None and known[0] is t:
            return known[1]
        cycles = np.minimum(np.rint(-t / self.dt).astype(int), self._history.size - 1)
        if not t.flags.writeable:  # the grid's cached times: asked again at the next solves
            self._cycles[id(t)] = (t, cycles)
        return cycles

    def _past_reference(self, t: np.ndarray) -> np.ndarray:
        """Reference displacements (K, 2) from each ``t <= 0`` s ago to now [m] (zero while standing).

        Both rings keep the same number of cycles (``_cycles_ago``); the reference ring's
        newest point is ``_ref_path``.
        """
        return self._ref_history.change_since(self._cycles_ago(t))

    def _past(self, t: np.ndarray) -> np.ndarray:
        """Measured COM positions (K, 2) at each ``t <= 0`` s from now (the oldest kept before that)."""
        return self._history.back_many(self._cycles_ago(t))

    def stats(self) -> dict[str, Any]:
        st = self._stats
        solves = st.solves
        return {
            "qp_solver": self.backend.name,
            "qp_solves": solves,
            "qp_failures": st.failures,
            "qp_failure_statuses": dict(st.failure_statuses),
            "qp_failure_log": list(st.failure_log),
            "qp_iterations_median": float(np.median(st.iterations)) if st.iterations else None,
            "qp_solve_us_median": round(float(np.median(st.solve_us)), 2) if st.solve_us else None,
            "qp_solve_us_max": round(float(np.max(st.solve_us)), 2) if st.solve_us else None,
            "touchdowns": st.touchdowns,
            "stops": st.stops,
            "starts": st.starts,
            "frozen_targets": st.frozen_targets,
            "disturbance_solves": st.disturbance_solves,
            "qp_iterations_p99": float(np.percentile(st.iterations, 99)) if st.iterations else None,
        }

    def _cycle(self, obs: Observation) -> int:
        return int(round(obs.t / self.dt))

    def _restart_state(
        self, obs: Observation
    ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """LIPM state ``(x, xd, xdd)`` per axis a solve starts from (module docstring).

        With a reference scheme (``feedback`` other than ``measured``) the solve starts from
        the reference itself, into which the measured state has already been folded this
        cycle (module docstring, "Measured state"); else from :meth:`_measured_state`.
        """
        if not self._from_measured:
            return self._cx, self._cy
        return self._measured_state(obs)

    def _measured_state(
        self, obs: Observation
    ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """The measured LIPM state ``(x, xd, xdd)`` per axis (the ``measured`` restart).

        Position and velocity are the measured ones; the acceleration is ``zeta^2 (x - z)``
        with ``z`` the ZMP *now*: the last applied (measured) ZMP, which held over the last
        cycle and so stands for its middle, advanced by the planned ZMP change over the half
        cycle since (``_zmp_lead``). Without that lead the restarted ZMP lags the plan by
        half a cycle at every solve, which re-planning every cycle turns into a ZMP moving at
        half the planned rate.
        """
        x, y, _ = obs.p_world_com
        vx, vy, _ = obs.v_world_com
        applied = obs.p_world_zmp or self._last_zmp
        if applied is None:
            zx, zy = x, y
        else:
            zx, zy = applied[0] + self._zmp_lead[0], applied[1] + self._zmp_lead[1]
        z2 = self.zeta * self.zeta
        return (x, vx, z2 * (x - zx)), (y, vy, z2 * (y - zy))

    def _fold_in(self, com: ComState) -> None:
        """The stabilizer's COM state: a reference is followed every cycle, the measured state at solves."""
        self._from_measured = com.measured
        if not com.measured:
            self._cx = (com.x, com.vx, self._cx[2])
            self._cy = (com.y, com.vy, self._cy[2])

    def sole_centre_world(self, pose: Pose2) -> tuple[float, float]:
        """World position of the sole centre of a foot at ``pose``."""
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        cx, cy = self.sole_centre
        return pose.x + c * cx - s * cy, pose.y + s * cx + c * cy

    def body_estimate(self, obs: Observation) -> Pose2:
        """Body pose for the velocity law (module docstring): sway-free COM estimate, trunk yaw.

        The position is the COM averaged over the window (one gait period: the lateral sway
        averages out) advanced by half the window at the window's mean velocity, less the
        sole-centre offset; the yaw is the previewed trunk yaw.
        """
        yaw = self._trunk_yaw
        if self.params.body_estimate == "stance":
            if self._mode == WALK and self._target is not None and self._support_pose is not None:
                stance = mid_pose(self._support_pose, self._target)
            else:
                stance = obs.T_world_body
            return Pose2(stance.x, stance.y, yaw)
        cx = self.sole_centre[0]
        mx, my = self._history.mean()
        bx, by = self._history.back(self._history.size - 1)
        x, y, _ = obs.p_world_com
        ex, ey = mx + 0.5 * (x - bx), my + 0.5 * (y - by)
        return Pose2(ex - math.cos(yaw) * cx, ey - math.sin(yaw) * cx, yaw)

    def _goal_for_the_plan(self, obs: Observation, goal: Pose2) -> Pose2:
        """The goal in the world the stage plans in, that of the placed feet (the IK's).

        The stage steps from where it put its feet down; the goal is one of the measured
        world. Walking, it is moved with the support foot from its measured to its placed
        pose, so that the velocity law steers the measured body to it: a support foot that
        slipped or turned on landing would otherwise leave the stance that far from the goal
        when the planned one reaches it, stepping in place (the stop test is measured).
        """
        if self._mode != WALK:
            return goal
        support = self._swing.other
        return moved(goal, obs.foot(support), self.placed[support])

    def _advance_trunk_yaw(self, obs: Observation, goal: Pose2) -> None:
        """The trunk yaw follows the turning law while walking, the stance while standing."""
        if self._mode == STAND:
            self._trunk_yaw = obs.T_world_body.yaw
            return
        p = self.params
        w = p.yaw_gain * wrap_angle(goal.yaw - self._trunk_yaw)
        w_max = p.max_turn_rate
        self._trunk_yaw += max(-w_max, min(w_max, w)) * self.dt

    def _step_cycles(self, i: int) -> tuple[int, int]:
        """(double-support, whole) length in cycles of step ``i`` from the current one."""
        ds = self._ds_cycles if i == 0 else self.k_ds
        return ds, ds + self.k_ss

    @property
    def _touchdown_cycle(self) -> int:
        return self._origin + self._ds_cycles + self.k_ss

    def _stance_pose(self) -> Pose2:
        """The support foot's pose while walking (set when a step starts)."""
        assert self._support_pose is not None, "a walking step without a support foot"
        return self._support_pose

    # -- modes -------------------------------------------------------------------------

    def _stance_error(self, obs: Observation, goal: Pose2) -> tuple[float, float]:
        return obs.T_world_body.distance(goal)

    def _choose_first_swing(self, obs: Observation, goal: Pose2) -> Foot:
        body = self.body_estimate(obs)
        lx, ly = body.inverse_apply(goal.x, goal.y)
        p = self.params
        lateral = max(-1.0, min(1.0, p.position_gain * ly / p.max_lateral_speed))
        turn = max(-1.0, min(1.0, p.yaw_gain * wrap_angle(goal.yaw - body.yaw) / p.max_turn_rate))
        return Foot.RIGHT if lateral + turn < 0.0 else Foot.LEFT

    def _start_walking(self, obs: Observation, goal: Pose2, k: int) -> None:
        self._mode = WALK
        self._origin = k
        self._ds_cycles = self.k_start
        self._from_standing = True
        self._swing = self._choose_first_swing(obs, goal)
        self._support_pose = self.placed[self._swing.other]
        self._swing_pose0 = self.placed[self._swing]
        self._target = None
        self._frozen = False
        self._force_solve = True
        self._stats.starts += 1

    def _new_step(self, obs: Observation, k: int) -> None:
        """Set up the step that starts at cycle ``k`` after a touchdown."""
        self._origin = k
        self._ds_cycles = self.k_ds
        self._from_standing = False
        self._swing = self._swing.other
        self._support_pose = self.placed[self._swing.other]
        self._swing_pose0 = self.placed[self._swing]
        number = self._stats.touchdowns + 1
        self._target = self._plan.footsteps.get(number) if self._plan is not None else None
        self._frozen = False

    def _capture_point_error(self, obs: Observation) -> float:
        """Distance [m] between the measured capture point and the reference's, now."""
        inv = 1.0 / self.zeta
        x, y, _ = obs.p_world_com
        vx, vy, _ = obs.v_world_com
        return math.hypot(
            x + vx * inv - self._cx[0] - self._cx[1] * inv, y + vy * inv - self._cy[0] - self._cy[1] * inv
        )

    def _may_stop(self, obs: Observation, goal: Pose2) -> bool:
        err_m, err_yaw = self._stance_error(obs, goal)
        if err_m > self.params.stop_tolerance or err_yaw > self.params.stop_tolerance_yaw:
            return False
        x, y, _ = obs.p_world_com
        vx, vy, _ = obs.v_world_com
        hull = support_polygon(self.placed.left, self.placed.right, self.sole)
        return contains(hull, x + vx / self.zeta, y + vy / self.zeta, self.params.zmp_margin)

    # -- the QP of one solve -------------------------------------------------------------

    def _grid(self, k: int) -> tuple[list[int], tuple[float, ...]]:
        """Absolute cycle indices of the N samples after cycle ``k``, and the intervals [s] (module doc)."""
        rel = k - self._origin
        first = (rel // self.k_T + 1) * self.k_T
        grid = [self._origin + first + j * self.k_T for j in range(self.params.horizon)]
        return grid, self._intervals[first - rel]  # the intervals follow from the cycles to the first sample

    def _grid_intervals(self, gap: int) -> tuple[float, ...]:
        """The intervals [s] of a grid whose first sample is ``gap`` cycles away (``_grid``)."""
        cycles = [gap] + [self.k_T] * (self.params.horizon - 1)
        return tuple(c * self.dt for c in cycles)

    def _velocity_window(self, mode: str) -> float | None:
        """The window [s] of the ``mean`` velocity term in ``mode``, None for the instantaneous velocity."""
        p = self.params
        if mode == WALK and p.velocity_tracking == "mean":
            return p.velocity_window_steps * (self.k_ds + self.k_ss) * self.dt
        return None

    def _foot_yaws(self, ref: Reference, grid: list[int], k: int) -> list[StepPreview]:
        """Previewed footsteps landing within the horizon, with their yaws (before the QP)."""
        times = self._touchdown_times(k - self._origin, grid[-1] - self._origin)
        if not times:
            return []
        lo, hi = self.yaw_range
        yaw_refs = ref.yaw_at(times)
        steps: list[StepPreview] = []
        prev_yaw = self._stance_pose().yaw
        foot, other = self._swing, self._swing.other
        side = foot.side
        number = self._stats.touchdowns + 1
        known = self._target if self._frozen else None  # the first footstep's frozen pose
        for i, yaw_ref in enumerate(yaw_refs):
            if known is None:
                rel = wrap_angle(yaw_ref - prev_yaw) * side
                rel = min(max(rel, lo), hi)
                yaw = prev_yaw + side * rel
            else:
                yaw = known.yaw
            steps.append(StepPreview(number + i, foot, yaw, known))
            prev_yaw, known = yaw, None
            foot, other, side = other, foot, -side
        return steps

    def _touchdown_times(self, now: int, end: int) -> tuple[float, ...]:
        """Times [s] from now of the touchdowns before the last sample (cycles from the step's start;
        cached on them and the current double support)."""
        key = (now, end, self._ds_cycles)
        times = self._touchdowns.get(key)
        if times is None:
            touchdowns = []
            origin = i = 0
            while True:
                _, length = self._step_cycles(i)
                origin += length
                if origin >= end:
                    break
                touchdowns.append(origin)
                i += 1
            times = self._touchdowns[key] = tuple((t - now) * self.dt for t in touchdowns)
        return times

    def _support_plan(self, grid: list[int], steps: list[StepPreview]) -> SupportPlan:
        """What holds the ZMP at each walking sample (module docstring, :meth:`_support_layout`)."""
        foot, previous, share, hull, centre_u = self._support_plan_layout(grid, len(steps))
        support = self._stance_pose()
        feet = (
            FootRef(support.yaw, pose=support),
            *(FootRef(step.yaw, pose=step.known, index=step.index) for step in steps),
        )
        hulls: tuple[Polygon, ...] = ()
        centre: tuple[tuple[float, float] | None, ...] = (None,) * len(grid)
        if hull[0] == 0:  # the current double support holds the first samples
            hulls = (self._hull(support, self.placed[self._swing]),)
            if self.params.double_support == "transfer":
                (x0, y0), (x1, y1) = self._transfer_ends()
                centre = tuple(
                    None if u is None else (x0 + u * (x1 - x0), y0 + u * (y1 - y0)) for u in centre_u
                )
        return SupportPlan(feet, foot, previous, share, hull, hulls, centre)

    def _support_plan_layout(self, grid: list[int], n_steps: int) -> _Layout:
        """:meth:`_support_layout`, cached on the grid's position in the timeline and the footsteps."""
        key = (grid[0] - self._origin, self._ds_cycles, n_steps)
        layout = self._layouts.get(key)
        if layout is None:
            layout = self._layouts[key] = self._support_layout(grid, n_steps)
        return layout

    def _support_layout(self, grid: list[int], n_steps: int) -> _Layout:
        """Which sole holds each sample, relative to the timeline (cached on its position there).

        Sample ``s`` falls in step ``i`` (0 the current one), ``tau`` cycles after its start:
        at a touchdown instant (``tau = 0``, ``i >= 1``) the sole landed before; in the
        current double support the hull of both soles (its reference, with ``transfer``, a
        share ``u = tau / T_ds`` of the way from the sole lifting off to the support sole);
        in a previewed one, with ``transfer``, the sole moving from the previous footstep to
        this one; else the step's support sole.

        Returns:
            ``(foot, previous, share, hull, u)`` per sample, as in :class:`SupportPlan`
            (soles numbered 0 for the support foot, ``i`` for previewed footstep ``i``), and
            ``u`` (None outside the current double support or without ``transfer``).
        """
        starts = [self._origin]
        ds_list = []
        for i in range(n_steps + 1):
            ds, length = self._step_cycles(i)
            ds_list.append(ds)
            starts.append(starts[-1] + length)
        transfer = self.params.double_support == "transfer"
        foot, previous, share, hull, centre_u = [], [], [], [], []
        for s in grid:
            i = min(bisect.bisect_right(starts, s) - 1, n_steps)
            tau = s - starts[i]
            ds = ds_list[i]
            touchdown = tau == 0 and i >= 1
            now = not touchdown and tau < ds and i == 0
            moving = transfer and not touchdown and not now and tau < ds
            foot.append(i - 1 if touchdown else i)
            previous.append(i - 1 if moving else -1)
            share.append(tau / ds if moving else 1.0)
            hull.append(0 if now else -1)
            centre_u.append(tau / ds if now and transfer else None)
        return tuple(foot), tuple(previous), tuple(share), tuple(hull), tuple(centre_u)

    def _standing_plan(self, n: int) -> SupportPlan:
        """Standing: every sample in the hull of both soles, the ZMP drawn to their middle."""
        left, right = self.placed.left, self.placed.right
        lc = self.sole_centre_world(left)
        rc = self.sole_centre_world(right)
        centre = (0.5 * (lc[0] + rc[0]), 0.5 * (lc[1] + rc[1]))
        return SupportPlan(
            feet=(FootRef(left.yaw, pose=left),),
            foot=(0,) * n,
            previous=(-1,) * n,
            share=(1.0,) * n,
            hull=(0,) * n,
            hulls=(self._hull(left, right),),
            centre=(centre,) * n,
        )

    def _standing_reference(
        self,
        c_x: tuple[float, float, float],
        c_y: tuple[float, float, float],
        plan: SupportPlan,
        intervals: tuple[float, ...],
    ) -> np.ndarray:
        """Standing: the velocity law previewed from the COM to the middle of the soles, (N, 2) [m/s].

        The standing QP tracks this velocity (zero once the COM is there): with a zero
        reference its COM would stay wherever the measured state leaves it, and a servo's
        small CoP lag then lets it drift off the stance (module docstring).
        """
        if not self.params.standing_centring:
            return np.zeros((len(intervals), 2))
        yaw = self._trunk_yaw
        centre = plan.centre[0]
        assert centre is not None, "a standing plan centres its first sample"
        cx, cy = centre
        return preview_reference(Pose2(c_x[0], c_y[0], yaw), Pose2(cx, cy, yaw), intervals, self.params).v

    def _hull(self, a: Pose2, b: Pose2) -> tuple[tuple[float, float], ...]:
        """The hull of the soles at ``a`` and ``b`` (the last one kept: the feet stay put for a while)."""
        last = self._last_hull
        if last is not None and last[0] == a and last[1] == b:
            return last[2]
        hull = support_polygon(a, b, self.sole)
        self._last_hull = (a, b, hull)
        return hull

    def _transfer_ends(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Where the ZMP reference of the current double support starts and ends (``_transfer_centre``)."""
        end = self.sole_centre_world(self._stance_pose())
        start = self.sole_centre_world(self.placed[self._swing])
        if self._from_standing:
            start = (0.5 * (start[0] + end[0]), 0.5 * (start[1] + end[1]))
        return start, end

    def _transfer_centre(self, share: float) -> tuple[float, float]:
        """ZMP reference in the current double support, ``share`` [-] of the way to the support sole.

        It leaves the centre of the sole about to lift off, or, in the first double support
        after standing, the middle of both soles, where the standing ZMP was.
        """
        start, end = self._transfer_ends()
        return start[0] + share * (end[0] - start[0]), start[1] + share * (end[1] - start[1])

    def _build(self, obs: Observation, goal: Pose2, k: int) -> tuple[HerdtQp, list[int]]:
        p = self.params
        grid, intervals = self._grid(k)
        c_x, c_y = self._restart_state(obs)
        if self._mode == STAND:
            plan = self._standing_plan(len(grid))
            ref_v = self._standing_reference(c_x, c_y, plan, intervals)
            steps: list[StepPreview] = []
            support_pose = None
        else:
            ref = preview_reference(self.body_estimate(obs), goal, intervals, p)
            ref_v = ref.v
            steps = self._foot_yaws(ref, grid, k)
            plan = self._support_plan(grid, steps)
            support_pose = self._support_pose
        window = self._windows[self._mode]
        tracked_v = ref_v
        if window is not None:
            tracked_v = window_reference(intervals, ref_v, window, self._past_reference)
        qp = build_qp(
            velocity_window=window,
            past_com=self._past,
            intervals=intervals,
            sampling_period=p.sampling_period,
            zeta=self.zeta,
            c_x=c_x,
            c_y=c_y,
            supports=plan,
            steps=tuple(steps),
            support_pose=support_pose,
            v_ref=tracked_v,
            sole=self.sole,
            sole_centre=self.sole_centre,
            region=self.region,
            margin=p.zmp_margin,
            sole_margin=max(p.zmp_margin, p.liftoff_margin) if self._mode == WALK else None,
            weights=self._weights,
            terminal_capture=p.terminal_constraint == "capture",
        )  # no zmp_offset: the momentum offset is in the command only (step)
        qp.v_preview = ref_v
        qp.x0 = self._warm_start(qp, grid, k)
        return qp, grid

    def problem(self, obs: Observation, goal: Pose2) -> HerdtQp:
        """The QP a solve would build in this state for ``obs`` (the stage is left unchanged)."""
        qp, _ = self._build(obs, goal, self._cycle(obs))
        return qp

    def _warm_start(self, qp: HerdtQp, grid: list[int], k: int) -> np.ndarray | None:
        """The previous plan resampled on the new grid (jerks at the intervals' middles) and by footstep."""
        plan = self._plan
        if plan is None:
            return None
        if grid == plan.boundaries:  # re-planning within the same samples: the plan's own jerks
            if qp.variables == plan.variables:  # and footsteps: the offsets move by the first one's change
                return qp.shifted(plan.x, plan.first_jerk())
            u = plan.u
        elif grid[:-1] == plan.boundaries[1:]:  # one sample on: the plan's jerks after its first, then 0
            u = np.zeros_like(plan.u)
            u[:, :-1] = plan.u[:, 1:]
        else:
            u = np.array([plan.jerk((a + b) // 2) for a, b in zip([k, *grid[:-1]], grid, strict=True)]).T
        footsteps = plan.footsteps  # a footstep the plan lacks starts at the support foot
        poses = [footsteps[number] if number in footsteps else self._stance_pose() for number in qp.variables]
        return qp.variables_from_array(u, [pose.x for pose in poses], [pose.y for pose in poses])

    def _solve(self, obs: Observation, goal: Pose2, k: int) -> None:
        clock = time.perf_counter_ns
        t0 = clock()
        qp, grid = self._build(obs, goal, k)
        t1 = clock()
        outcome: QpOutcome = self.backend.solve(
            qp.P, qp.q, qp.G, qp.h, qp.x0, P_key=qp.P_key, P_factor=qp.P_factor
        )
        self.sub_timings_ns["qp_build"] = t1 - t0
        self.sub_timings_ns["qp"] = outcome.solve_time_ns
        st = self._stats
        st.solves += 1
        st.solve_us.append(outcome.solve_time_ns / 1e3)
        if outcome.iterations >= 0:
            st.iterations.append(outcome.iterations)
        self._last_solve = k
        self._force_solve = False
        if not outcome.found:
            st.failures += 1
            st.failure_statuses[outcome.status] = st.failure_statuses.get(outcome.status, 0) + 1
            if len(st.failure_log) < 20:
                st.failure_log.append({
                    "t_s": round(obs.t, 6), "status": outcome.status, "iterations": outcome.iterations,
                    "time_us": round(outcome.solve_time_ns / 1e3, 2),
                })  # fmt: skip
            return
        assert outcome.x is not None and qp.v_preview is not None, "a solve found without a solution"
        poses = qp.footsteps(outcome.x)
        xdd0 = (qp.c_x[2], qp.c_y[2])
        self._plan = _Plan(grid, qp.intervals, self.zeta, xdd0, poses, qp.v_preview, outcome.x, qp.variables)
        self._cx, self._cy = qp.c_x, qp.c_y  # the reference restarts where the plan does
        if self._mode == WALK and not self._frozen:
            target = poses.get(self._stats.touchdowns + 1)
            if target is not None:
                self._target = target

    # -- the cycle -----------------------------------------------------------------------

    def step(self, obs: Observation, goal: Pose2, com: ComState | None = None) -> Command:
        """One cycle: the command from the stabilizer's COM state ``com`` (measured if None).

        The momentum offset ``d = com.zmp_offset`` (the CoP minus the model's ZMP) is known
        now, not over the horizon: ``d ~ -beta xdd`` follows the commanded acceleration, so
        held constant in the QP it would come back through the plan. The QP plans the model's
        ZMP ``z`` (inside the soles); the reference moves under ``z``
        (``xdd = zeta^2 (x - z)``) and the command's ZMP is the CoP ``z + d``.
        """
        if com is None:
            com = ComState.measured_from(obs)
        p = self.params
        k = self._cycle(obs)
        self._fold_in(com)
        self._zmp_offset = com.zmp_offset
        measured = com.measured
        # past COM positions of the 'mean' velocity term: the measured ones, or the
        # reference's when solves start from the reference (one consistent COM path)
        self._history.append(obs.p_world_com[:2] if measured else (com.x, com.y))
        mode = self._mode
        planned_goal = self._goal_for_the_plan(obs, goal)
        self._advance_trunk_yaw(obs, planned_goal)
        self.sub_timings_ns["qp"] = 0
        self.sub_timings_ns["qp_build"] = 0
        st = self._stats
        if (
            self._mode == WALK
            and k == self._origin
            and self._ds_cycles == self.k_ds
            and self._may_stop(obs, goal)
        ):
            self._mode = STAND
            self._origin = k
            self._force_solve = True
            self._target = None
            st.stops += 1
        elif self._mode == STAND:
            err_m, err_yaw = self._stance_error(obs, goal)
            if err_m > p.start_tolerance or err_yaw > p.start_tolerance_yaw:
                self._start_walking(obs, goal, k)
        walking = self._mode == WALK
        k_td = self._touchdown_cycle
        if walking and not self._frozen and k_td - k <= self.k_freeze and self._target is not None:
            self._frozen = True
            st.frozen_targets += 1
        due = self._force_solve or self._last_solve is None or k - self._last_solve >= self.k_replan
        if not due and measured and self._capture_point_error(obs) > p.replan_tolerance:
            due = True  # a disturbance: re-plan now rather than at the next period
            st.disturbance_solves += 1
        if due:
            if self._mode != mode:  # started or stopped walking this cycle
                planned_goal = self._goal_for_the_plan(obs, goal)
            self._solve(obs, planned_goal, k)

        # reference: the LIPM integrated with the planned jerk, ZMP at mid-cycle
        h = self.dt
        if self._plan is not None:  # standing too: the centring reference (_standing_reference)
            vrx, vry = self._plan.reference_velocity(k)
            self._ref_path = (self._ref_path[0] + vrx * h, self._ref_path[1] + vry * h)
        self._ref_history.append(*self._ref_path)
        jx, jy = self._plan.jerk(k) if self._plan is not None else (0.0, 0.0)
        inv = 1.0 / (self.zeta * self.zeta)
        mx, my = advance(self._cx, jx, 0.5 * h), advance(self._cy, jy, 0.5 * h)
        zmp = (mx[0] - inv * mx[2], my[0] - inv * my[2])
        self._cx, self._cy = advance(self._cx, jx, h), advance(self._cy, jy, h)
        if not measured:
            # the reference's position and velocity: the LIPM under the commanded ZMP
            # the reference moves under the model's ZMP: the CoP minus the legs' offset
            x, vx = self._lipm.step(com.x, com.vx, zmp[0])
            y, vy = self._lipm.step(com.y, com.vy, zmp[1])
            self._cx = (x, vx, self._cx[2])
            self._cy = (y, vy, self._cy[2])
        p_world_com = (self._cx[0], self._cy[0])
        self._last_zmp = zmp
        end = (self._cx[0] - inv * self._cx[2], self._cy[0] - inv * self._cy[2])
        self._zmp_lead = (end[0] - zmp[0], end[1] - zmp[1])

        # grounded feet are commanded where they were put down, not at their measured poses
        T_world_left, T_world_right = self.placed.left, self.placed.right
        z_left = z_right = 0.0
        phase = Phase.DOUBLE
        touchdown = False
        swing: Foot | None = None
        target: Pose2 | None = None
        time_left: float | None = None
        if walking:
            swing = self._swing
            target = self._target
            time_left = (k_td - k) * h
            tau = k - self._origin
            if tau >= self._ds_cycles and target is not None:
                if tau == self._ds_cycles:
                    pose = self.placed[swing]
                    self._swing_foot.start(pose)
                pose, z, touchdown = self._swing_motion(target, k, time_left)
                if swing is Foot.LEFT:
                    T_world_left, z_left = pose, z
                else:
                    T_world_right, z_right = pose, z
                phase = Phase.single(swing.other)
            elif tau >= self._ds_cycles:
                # no target yet (every solve so far failed): hold the double support
                self._origin += 1
        command = Command(
            phase=phase,
            p_world_com=(p_world_com[0], p_world_com[1], self.robot.com_height),
            v_world_com=(self._cx[1], self._cy[1], 0.0),
            p_world_zmp=(zmp[0] + self._zmp_offset[0], zmp[1] + self._zmp_offset[1]),  # the CoP
            T_world_left=T_world_left,
            T_world_right=T_world_right,
            z_left=z_left,
            z_right=z_right,
            swing=swing,
            T_world_target=target,
            time_to_touchdown=time_left,
            touchdown=touchdown,
        )
        if touchdown:
            assert swing is not None, "a touchdown without a swing foot"
            st.touchdowns += 1
            self.placed.put(swing, T_world_left if swing is Foot.LEFT else T_world_right)
            landed = Observation(
                t=obs.t + h, p_world_com=obs.p_world_com, v_world_com=obs.v_world_com,
                T_world_left=T_world_left, T_world_right=T_world_right, z_left=0.0, z_right=0.0,
                contact_left=True, contact_right=True,
            )  # fmt: skip
            self._new_step(landed, k + 1)
        return command

    def _swing_motion(self, target: Pose2, k: int, time_left: float) -> tuple[Pose2, float, bool]:
        """Advance the swing foot one cycle along (16); returns its pose, height, touchdown flag."""
        progress = (k + 1 - self._origin - self._ds_cycles) / self.k_ss
        return self._swing_foot.advance(target, time_left, progress)


# registered after its definition, not by a class decorator: a decorated class is not a native
# class when this module is compiled (workbench compile)
LOCOMOTION_STAGES.register("herdt-mpc")(HerdtMpc)
