"""Virtual-rail footstep controller (Kobayashi & Sugihara 2009; the paper's section 2).

The nominal body path from the current body configuration ``phi_B0`` to the goal is the
linear interpolation (2) ``phi_B(s) = s phi_B^d + (1 - s) phi_B0`` (yaw interpolated along
the wrapped difference). Each foot has a rail (3)-(6): the body path offset by its
canonical placement ``{0, +-w, 0}``. With one foot as support, the other foot may be placed
in an *allowable stepping region*: a convex polygon of positions and an interval of yaws in
the support foot's frame (given for the left foot in the right foot's frame, mirrored for
the right foot). For each foot the stage finds the largest ``s`` whose rail point lies in
that region; the foot with the larger ``s`` swings. Nothing forces alternation.

Choices made here (not in the paper):
- ``phi_B0`` is the mid-feet frame of the *stance*: the feet poses where they last stood
  on the ground (a foot re-anchors after moving more than a dead band), so that the rails
  do not move with the swing foot and noise in measured feet poses does not shake them.
- The swing foot is latched by the COM stage once it lifts off; its target is still
  re-evaluated every cycle.
- The robot stands when both feet are within a tolerance of their rail ends (``s = 1``).
  A foot whose best target is where it already stands yields to the other foot; a tie in
  ``s`` goes to the foot with further to go to its rail end.
- The largest feasible ``s``: the yaw interval gives an interval of ``s`` in closed form
  (the rail yaw is linear in ``s``); on it, ``samples`` points are tested against the
  polygon at once (numpy), then bisection refines between the last feasible sample and the
  next one. The result is cached on its inputs (goal, stance, latched foot), so a cycle in
  which nothing changed costs a dictionary look-up; any change recomputes in that cycle.

Time-aware region (``time_aware = true``; the paper's proposal for future work, off by
default so that the paper's controller stays reproducible). With ``T`` left before
touchdown and the ZMP ``z(tau)`` anywhere in the support sole ``Z``, the COM-ZMP model gives
the capture point at touchdown::

    xi(T) = a xi(0) - (a - 1) z_bar,   a = exp(zeta T),
    z_bar = int_0^T w(tau) z(tau) dtau,  w = zeta e^{zeta (T - tau)} / (a - 1) >= 0, int w = 1

so ``z_bar`` is a weighted mean of ZMPs in the convex sole, i.e. any point of ``Z``: the
capture point can reach exactly the set ``a xi(0) - (a - 1) Z``, a point-reflected copy of
the sole scaled by ``a - 1``. In the support foot's frame, where the sole is the rectangle
``[x_min, x_max] x [y_min, y_max]`` (shrunk by ``reach_margin``), that is per axis the interval
``[a xi - (a - 1) z_max, a xi - (a - 1) z_min]``. The ZMP law aims the capture point at the
target's sole centre, so a target is kept only if its sole centre lies in that box. The
cached decision is checked against the box every cycle of a step (a few scalar operations);
only when its target is out of reach is the largest ``s`` searched again on the rail with the
box as an extra constraint. If no rail point is both allowable and reachable, the target is
the point of the box nearest to the unconstrained target (projected back into the region).
As ``T`` shrinks the box shrinks around the point the capture point is heading to, so a late
goal change moves the target only as far as the ZMP can still carry the COM. The capture
point is the COM stage's own (its planning state, :attr:`SteppingView.capture_point`) when it
keeps one, else the measured one, whose noise would make the box correct the target almost
every cycle (``docs/design/time-aware-region.md``).

The swing foot bounds the set too: it moves along the cubic of (16) from its commanded state
``(x, v)`` (the COM stage's :class:`~controllers.types.SteppingView`), whose
acceleration is linear in time, ``6 e / T^2 - 4 v / T`` at the start and
``-6 e / T^2 + 2 v / T`` at touchdown for a landing ``e`` away. Bounding it by ``A``
(``swing_max_acceleration`` per horizontal world axis, ``swing_max_yaw_acceleration`` in
yaw) keeps ``e`` in an interval of width ``A T^2 / 3``
(:func:`~controllers.swing.reach_interval`) that shrinks onto the current landing point as
``T`` goes to 0. A rail point must lie in both sets; the fallback is clamped into the swing
reach (the physical limit) and then into the region. Without that bound a goal change late
in a step asks the swing foot for accelerations no leg has, and its reaction spins the
support foot on the floor. The constraint applies once the swing foot has lifted off:
before, the ZMP may still be anywhere in the double-support polygon, which the single-sole
box ignores. The stack ``rail-zmp-adaptive`` also freezes the target 20 ms before touchdown
(``freeze_time``), where the swing reach is +-0.7 mm and the collapsing box would only chase
the last millimetres of the capture point's tracking error. The measurements behind these
choices are in ``docs/design/time-aware-region.md``.

Capture step (``capture_step``, not in the paper). A robot standing at its goal is given no
step by the rails, and a step they give lands ``step_time`` later; a capture point out of the
hull of both soles (shrunk by ``capture_margin``), after a push, would topple it meanwhile:
no ZMP in the support polygon brings it back. Standing at the goal or just after a capture
step (or in the double support of a step the rails began from there) with the measured
capture point out, the stage asks instead for a step of ``capture_step_time`` from now to
touchdown, lifting off as soon as the support sole holds the capture point sideways. With
``T`` that time and the ZMP held at the support sole's centre ``P``, the capture point
reaches ``P + a (xi - P)``, ``a = exp(zeta T)``, at touchdown; the step's target puts its sole
centre there, projected into the allowable region (so the legs never cross), with the
support foot's yaw. Of the two feet the one whose target the region moves least swings. The
target follows the capture point every cycle (a push may still be on); the ZMP law (11)
carries the capture point onto it, or as near as the support sole allows: a target the
region cut short leaves the capture point beyond it, and the next step is a capture step
again. Then the rails take over: back to the goal. Not while walking, where the capture
point crosses that line in ordinary double supports (``docs/design/capture-step.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.base import FootstepStage
from controllers.footstep.params import VirtualRailParams
from controllers.geometry import contains, halfplanes, is_convex_ccw, project, shrunk_sole, support_polygon
from controllers.params import ParameterError
from controllers.registry import FOOTSTEP_STAGES
from controllers.swing import reach_interval
from controllers.types import Foot, FootstepPlan, Observation, Pose2, SteppingView, mid_pose, wrap_angle
from robots import RobotDescription


@dataclass(frozen=True)
class SwingReach:
    """World bounds on the landing pose a swing foot can still reach (time-aware region).

    Attributes:
        x_lo, x_hi, y_lo, y_hi: bounds on the foot frame's position [m].
        yaw0: reference yaw [rad]; the landing yaw minus ``yaw0`` (wrapped) lies in
            ``[d_lo, d_hi]`` [rad].
    """

    x_lo: float
    x_hi: float
    y_lo: float
    y_hi: float
    yaw0: float
    d_lo: float
    d_hi: float

    def contains(self, pose: Pose2, tol: float = 1e-9) -> bool:
        """Whether the swing foot can land at ``pose``."""
        d = wrap_angle(pose.yaw - self.yaw0)
        return (
            self.x_lo - tol <= pose.x <= self.x_hi + tol
            and self.y_lo - tol <= pose.y <= self.y_hi + tol
            and self.d_lo - tol <= d <= self.d_hi + tol
        )

    def contains_many(self, x: np.ndarray, y: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """:meth:`contains` for arrays of poses."""
        d = np.mod(yaw - self.yaw0 + math.pi, 2.0 * math.pi) - math.pi
        tol = 1e-9
        return (
            (x >= self.x_lo - tol) & (x <= self.x_hi + tol)
            & (y >= self.y_lo - tol) & (y <= self.y_hi + tol)
            & (d >= self.d_lo - tol) & (d <= self.d_hi + tol)
        )  # fmt: skip

    def clamp(self, pose: Pose2) -> Pose2:
        """The nearest pose (per coordinate) the swing foot can land at."""
        d = min(max(wrap_angle(pose.yaw - self.yaw0), self.d_lo), self.d_hi)
        return Pose2(
            min(max(pose.x, self.x_lo), self.x_hi), min(max(pose.y, self.y_lo), self.y_hi), self.yaw0 + d
        )


class StepRegion:
    """Allowable stepping region of a swing foot in its support foot's frame.

    Args:
        polygon: left-foot positions in the right-foot frame [m], convex, CCW.
        yaw_range: left-foot yaw relative to the right foot [rad].
    """

    def __init__(self, polygon: tuple[tuple[float, float], ...], yaw_range: tuple[float, float]):
        if not is_convex_ccw(polygon):
            raise ParameterError(
                f"region {polygon}: must be a convex polygon with vertices counter-clockwise"
            )
        lo, hi = yaw_range
        if not lo < hi:
            raise ParameterError(f"region_yaw {tuple(math.degrees(a) for a in yaw_range)}: needs min < max")
        self.polygon: tuple[tuple[float, float], ...] = tuple((float(v[0]), float(v[1])) for v in polygon)
        self.yaw_range = (float(lo), float(hi))
        rows: np.ndarray = np.array(halfplanes(self.polygon))
        self.A = rows[:, :2].copy()
        self.b = rows[:, 2].copy()
        self.b_tol = self.b[:, None] + 1e-12
        self.rows = halfplanes(self.polygon)

    def contains(self, x: float, y: float, tol: float = 1e-9) -> bool:
        """Whether a left-foot position (right-foot frame) lies in the polygon."""
        return all(ax * x + ay * y <= b + tol for ax, ay, b in self.rows)

    def local(self, support: Pose2, foot: Pose2, swing: Foot) -> tuple[float, float, float]:
        """Swing ``foot`` pose in the (mirrored) frame of ``support``: (x, y, yaw)."""
        x, y = support.inverse_apply(foot.x, foot.y)
        yaw = wrap_angle(foot.yaw - support.yaw)
        side = swing.side
        return x, side * y, side * yaw

    def admits(self, support: Pose2, foot: Pose2, swing: Foot, tol: float = 1e-7) -> bool:
        """Whether ``foot`` (the swing foot) is in the region of ``support``."""
        x, y, yaw = self.local(support, foot, swing)
        lo, hi = self.yaw_range
        return self.contains(x, y, tol) and lo - tol <= yaw <= hi + tol


class VirtualRail(FootstepStage):
    """The paper's discrete controller: next footstep on virtual rails, largest s wins."""

    Params = VirtualRailParams
    summary = "virtual rails, largest rail parameter s on the allowable region (Kobayashi 2009)"

    def __init__(self, params: VirtualRailParams, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        self.w = params.rail_half_width if params.rail_half_width is not None else robot.rail_half_width
        polygon = params.region if params.region is not None else robot.step_region
        yaw_range = params.region_yaw if params.region_yaw is not None else robot.step_yaw_range
        self.region = StepRegion(polygon, yaw_range)
        canonical = (0.0, 2.0 * self.w)
        if not (self.region.contains(*canonical) and yaw_range[0] <= 0.0 <= yaw_range[1]):
            region = "region" if params.region is not None else "region (the robot's)"
            region_yaw = "region_yaw" if params.region_yaw is not None else "region_yaw (the robot's)"
            raise ParameterError(
                f"{region} {self.region.polygon} m and {region_yaw} "
                f"[{math.degrees(yaw_range[0]):g}, {math.degrees(yaw_range[1]):g}] deg: must contain the "
                f"canonical stance (0, 2w) = (0, {2.0 * self.w:g}) m with yaw 0 (w = rail_half_width)"
            )
        self._unit = np.linspace(0.0, 1.0, params.samples)
        sole = robot.sole
        self._centre = (0.5 * (sole.x_min + sole.x_max), 0.5 * (sole.y_min + sole.y_max))
        m = params.reach_margin
        if not (sole.x_min + m < sole.x_max - m and sole.y_min + m < sole.y_max - m):
            raise ParameterError(
                f"reach_margin = {m} m: leaves nothing of the {sole.length} x {sole.width} m sole"
            )
        self._zmp_box = (sole.x_min + m, sole.x_max - m, sole.y_min + m, sole.y_max - m)
        self._zeta = robot.zeta
        self._max_yaw_acceleration = params.swing_max_yaw_acceleration
        self.constrained = 0  # cycles whose target the time-aware region moved
        self._tol = params.goal_tolerance
        self._tol_yaw = params.goal_tolerance_yaw
        self._deadband_yaw = params.stance_deadband_yaw
        self._anchor: list[Pose2 | None] = [None, None]
        self._cache_key: tuple | None = None
        self._cache_plan: FootstepPlan | None = None
        self._frozen: FootstepPlan | None = None  # the latched foot's last plan
        self._goal: Pose2 | None = None  # goal of the last plan() call, for predict()
        self._predictions: dict[tuple, FootstepPlan] = {}
        self.evaluations = 0  # cold evaluations (cache misses)
        if params.capture_step:
            self._capture_sole = shrunk_sole(robot.sole, params.capture_margin, "capture_margin")
        self._capture: FootstepPlan | None = None  # the capture step under way
        self._capture_due = False  # the COM stage has taken it (a touchdown time is set)
        self._capture_time: float | None = None  # the time to touchdown when it was asked for
        # when no step was last due: the rails stood at the goal, or a capture step had landed
        self._stood = False
        self._was_standing = False  # the last cycle stood at the goal
        self.capture_steps = 0

    def reset(self, obs: Observation) -> None:
        self._anchor = [obs.T_world_left, obs.T_world_right]
        self._cache_key = None
        self._cache_plan = None
        self._goal = None
        self._predictions = {}
        self.evaluations = 0
        self.constrained = 0
        self._capture = None
        self._capture_due = False
        self._stood = False
        self._was_standing = False
        self.capture_steps = 0

    def stats(self) -> dict:
        stats = {"footstep_evaluations": self.evaluations}
        if self.params.time_aware:
            stats["footstep_time_aware_corrections"] = self.constrained
        if self.params.capture_step:
            stats["capture_steps"] = self.capture_steps
        return stats

    # -- rails --------------------------------------------------------------------------

    def rail_end(self, goal: Pose2, foot: Foot) -> Pose2:
        """Rail end of ``foot``: its canonical placement at the goal."""
        return goal.compose(0.0, foot.side * self.w)

    def rail_point(self, body0: Pose2, goal: Pose2, foot: Foot, s: float) -> Pose2:
        """Point of ``foot``'s rail at parameter ``s`` (eqs. 2-6)."""
        yaw = body0.yaw + s * wrap_angle(goal.yaw - body0.yaw)
        off = foot.side * self.w
        return Pose2(
            body0.x + s * (goal.x - body0.x) - off * math.sin(yaw),
            body0.y + s * (goal.y - body0.y) + off * math.cos(yaw),
            yaw,
        )

    def largest_s(
        self,
        body0: Pose2,
        goal: Pose2,
        support: Pose2,
        swing: Foot,
        box: tuple[float, float, float, float] | None = None,
        reach: SwingReach | None = None,
    ) -> float | None:
        """Largest s in [0, 1] whose rail point of ``swing`` is allowable, None if none is.

        Args:
            box: optional (x_min, x_max, y_min, y_max) bounds on the target's sole centre in
                the (mirrored) support frame: the time-aware reachable set.
            reach: optional world bounds on the target the swing foot can still land on.
        """
        side = swing.side
        dyaw = wrap_angle(goal.yaw - body0.yaw)
        rel0 = wrap_angle(body0.yaw - support.yaw)
        lo, hi = self.region.yaw_range
        d = side * dyaw
        r0 = side * rel0
        if abs(d) < 1e-12:
            if not lo - 1e-12 <= r0 <= hi + 1e-12:
                return None
            s_a, s_b = 0.0, 1.0
        else:
            s1, s2 = (lo - r0) / d, (hi - r0) / d
            s_a, s_b = max(0.0, min(s1, s2)), min(1.0, max(s1, s2))
            if s_a > s_b:
                return None
        # the rail in the support frame: q(s) = b + s g + R(phi(s)) (0, side w), mirrored in y
        c, sn = math.cos(support.yaw), math.sin(support.yaw)
        dx, dy = body0.x - support.x, body0.y - support.y
        bx, by = c * dx + sn * dy, -sn * dx + c * dy
        gx0, gy0 = goal.x - body0.x, goal.y - body0.y
        gx, gy = c * gx0 + sn * gy0, -sn * gx0 + c * gy0
        off = side * self.w
        S = s_a + (s_b - s_a) * self._unit
        phi = rel0 + S * dyaw
        qx = bx + S * gx - off * np.sin(phi)
        qy = side * (by + S * gy + off * np.cos(phi))
        region = self.region
        inside = (region.A @ np.vstack((qx, qy)) <= region.b_tol).all(axis=0)
        if box is not None:
            ccx, ccy = self._centre
            cx = qx + ccx * np.cos(phi) - ccy * np.sin(phi)
            cy = qy + side * (ccx * np.sin(phi) + ccy * np.cos(phi))
            inside &= (cx >= box[0]) & (cx <= box[1]) & (cy >= box[2]) & (cy <= box[3])
        if reach is not None:
            phi_w = body0.yaw + S * dyaw
            wx = body0.x + S * gx0 - off * np.sin(phi_w)
            wy = body0.y + S * gy0 + off * np.cos(phi_w)
            inside &= reach.contains_many(wx, wy, phi_w)
        idx = np.flatnonzero(inside)
        if idx.size == 0:
            return None
        i = int(idx[-1])
        if i == len(S) - 1:
            return float(S[i])
        s_in, s_out = float(S[i]), float(S[i + 1])
        rows = region.rows
        for _ in range(self.params.refine):
            s_mid = 0.5 * (s_in + s_out)
            p = rel0 + s_mid * dyaw
            x = bx + s_mid * gx - off * math.sin(p)
            y = side * (by + s_mid * gy + off * math.cos(p))
            ok = all(ax * x + ay * y <= b + 1e-12 for ax, ay, b in rows)
            if ok and box is not None:
                ccx, ccy = self._centre
                cx = x + ccx * math.cos(p) - ccy * math.sin(p)
                cy = y + side * (ccx * math.sin(p) + ccy * math.cos(p))
                ok = box[0] <= cx <= box[1] and box[2] <= cy <= box[3]
            if ok and reach is not None:
                ok = reach.contains(self.rail_point(body0, goal, swing, s_mid))
            if ok:
                s_in = s_mid
            else:
                s_out = s_mid
        return s_in

    # -- decision ------------------------------------------------------------------------

    def _arrived(self, pose: Pose2, end: Pose2) -> bool:
        dist, dyaw = pose.distance(end)
        return dist <= self._tol and dyaw <= self._tol_yaw

    def _fallback(self, body0: Pose2, goal: Pose2, support: Pose2, swing: Foot) -> Pose2:
        """No rail point is allowable: the region point nearest to the rail start."""
        return self._into_region(support, swing, self.rail_point(body0, goal, swing, 0.0))

    def _into_region(self, support: Pose2, swing: Foot, pose: Pose2) -> Pose2:
        """``pose`` projected into the allowable region of ``support`` (position and yaw)."""
        x, y = support.inverse_apply(pose.x, pose.y)
        side = swing.side
        qx, qy = project(self.region.polygon, x, side * y)
        lo, hi = self.region.yaw_range
        rel = min(max(side * wrap_angle(pose.yaw - support.yaw), lo), hi)
        return support.compose(qx, side * qy, side * rel)

    def _nearest_reachable(
        self, body0: Pose2, goal: Pose2, support: Pose2, swing: Foot, box: tuple, reach: SwingReach | None
    ) -> Pose2:
        """The box point nearest the unconstrained target, into the swing reach and the region."""
        s = self.largest_s(body0, goal, support, swing)
        target = (
            self.rail_point(body0, goal, swing, s)
            if s is not None
            else self._fallback(body0, goal, support, swing)
        )
        side = swing.side
        rel = wrap_angle(target.yaw - support.yaw)
        c, sn = math.cos(rel), math.sin(rel)
        ccx, ccy = self._centre
        cx, cy = support.inverse_apply(*target.compose(ccx, ccy)[:2])
        cx = min(max(cx, box[0]), box[1])
        cy = side * min(max(side * cy, box[2]), box[3])
        # back from the sole centre to the foot frame, then into the region
        fx, fy = cx - (c * ccx - sn * ccy), cy - (sn * ccx + c * ccy)
        qx, qy = project(self.region.polygon, fx, side * fy)
        target = support.compose(qx, side * qy, rel)
        if reach is None or reach.contains(target):
            return target
        return self._into_region(support, swing, reach.clamp(target))

    def _update_anchors(self, obs: Observation, swing_latched: Foot | None) -> None:
        for foot in (Foot.LEFT, Foot.RIGHT):
            # the latched swing foot grazing the floor before its touchdown does not move
            # the rails: its target would jump in the last cycles of the swing
            if foot is swing_latched or not obs.in_contact(foot):
                continue
            pose = obs.foot(foot)
            anchor = self._anchor[foot]
            if anchor is None:
                self._anchor[foot] = pose
                continue
            dist, dyaw = anchor.distance(pose)
            if dist > self.params.stance_deadband or dyaw > self._deadband_yaw:
                self._anchor[foot] = pose

    @property
    def reads_com_state(self) -> bool:
        """Only the time-aware region reads the COM stage's capture point and swing state."""
        return self.params.time_aware

    def _capture_point(self, obs: Observation) -> tuple[float, float]:
        """The measured capture point: a push shows there first (a COM stage's own state may lag it)."""
        zeta = self._zeta
        return (
            obs.p_world_com[0] + obs.v_world_com[0] / zeta,
            obs.p_world_com[1] + obs.v_world_com[1] / zeta,
        )

    def plan(self, obs: Observation, goal: Pose2, view: SteppingView) -> FootstepPlan:
        swing_latched, time_to_touchdown = view.swing_latched, view.time_to_touchdown
        self._update_anchors(obs, swing_latched)
        self._goal = goal
        left, right = self._anchor
        assert left is not None and right is not None, "a footstep plan before the feet were seen"
        was_standing, self._was_standing = self._was_standing, False
        if self._capture is not None:
            capture = self._capture_under_way(obs, view)
            if capture is not None:
                return capture
            was_standing = True  # a capture step has just landed: the next step may be one too
        frozen = self._frozen
        if (
            frozen is not None
            and swing_latched is frozen.swing
            and time_to_touchdown is not None
            and time_to_touchdown < self.params.freeze_time
        ):
            return frozen
        self._frozen = None
        key = (goal, left, right, swing_latched)
        cached = self._cache_plan
        if key == self._cache_key and cached is not None:
            plan = cached
        else:
            plan = self.decide(goal, left, right, swing_latched)
            self._cache_key, self._cache_plan = key, plan
            self.evaluations += 1
        if self.params.time_aware and time_to_touchdown is not None and swing_latched is not None:
            xi = view.capture_point
            if xi is None:  # no COM stage state: the measured capture point
                xi = self._capture_point(obs)
            stance = (left, right)
            swing, target = plan.swing, plan.T_world_target
            assert swing is not None and target is not None  # the latched foot's plan
            # the COM stage's time is the last cycle's: from now on, one cycle less
            remaining = max(time_to_touchdown - self.dt, 0.0)
            box = self.reachable_box(stance[swing.other], swing, xi, remaining)
            reach = self.swing_reach(swing, stance[swing], remaining, view)
            if not (self.centre_in_box(stance[swing.other], target, swing, box) and reach.contains(target)):
                self.constrained += 1
                plan = self.decide(goal, left, right, swing, capture=(xi, remaining), reach=reach)
        if swing_latched is not None:
            self._frozen = plan
        elif self.params.capture_step:
            if time_to_touchdown is None:  # no step due: standing at the goal, or about to step
                self._stood = plan.swing is None or was_standing
                self._was_standing = plan.swing is None
            if self._stood:  # standing, or the step it started from standing not lifted off yet
                return self._capture_if_needed(obs, view, left, right, plan)
        return plan

    # -- capture step ---------------------------------------------------------------------

    def _capture_if_needed(
        self, obs: Observation, view: SteppingView, left: Pose2, right: Pose2, plan: FootstepPlan
    ) -> FootstepPlan:
        """Both feet down: a capture step when the capture point is outside the soles' hull, else ``plan``."""
        xi = self._capture_point(obs)
        if contains(support_polygon(left, right, self._capture_sole), xi[0], xi[1]):
            return plan
        remaining = self.params.capture_step_time
        options = []
        for foot, support in ((Foot.LEFT, right), (Foot.RIGHT, left)):
            target, moved = self.capture_target(support, foot, xi, remaining)
            options.append((moved, foot, target))
        _, foot, target = min(options, key=lambda o: o[0])
        self._capture = FootstepPlan(foot, target, 0.0, step_time=remaining)
        self._capture_due = False  # the next cycle's time to touchdown is the capture step's
        self._capture_time = view.time_to_touchdown  # a step of the rails' that was due, or None
        self.capture_steps += 1
        return self._capture

    def _capture_under_way(self, obs: Observation, view: SteppingView) -> FootstepPlan | None:
        """The capture step's plan this cycle (re-aimed every cycle), or None once it has landed."""
        capture = self._capture
        if view.time_to_touchdown is None:
            if self._capture_due:  # landed (or withdrawn): the rails take over
                self._capture = None
                return None
            return capture  # not yet taken by the COM stage
        if not self._capture_due and view.time_to_touchdown == self._capture_time:
            return capture  # the rails' step still due: the COM stage has not taken it yet
        self._capture_due = True
        assert capture is not None and capture.swing is not None
        foot = capture.swing
        support = self._anchor[foot.other]
        assert support is not None
        remaining = max(view.time_to_touchdown - self.dt, 0.0)
        target, _ = self.capture_target(support, foot, self._capture_point(obs), remaining)
        self._capture = FootstepPlan(foot, target, 0.0)
        return self._capture

    def capture_target(
        self, support: Pose2, swing: Foot, xi: tuple[float, float], remaining: float
    ) -> tuple[Pose2, float]:
        """Where ``swing`` steps to catch the capture point ``xi`` in ``remaining`` [s], and how far
        the region moved that pose [m] (module docstring, "Capture step")."""
        a = math.exp(self._zeta * remaining)
        ccx, ccy = self._centre
        c, s = math.cos(support.yaw), math.sin(support.yaw)
        px, py = support.x + c * ccx - s * ccy, support.y + s * ccx + c * ccy
        cx, cy = px + a * (xi[0] - px), py + a * (xi[1] - py)
        pose = Pose2(cx - (c * ccx - s * ccy), cy - (s * ccx + c * ccy), support.yaw)
        target = self._into_region(support, swing, pose)
        return target, math.hypot(target.x - pose.x, target.y - pose.y)

    # -- time-aware region ------------------------------------------------------------------

    def reachable_box(
        self, support: Pose2, swing: Foot, xi: tuple[float, float], remaining: float
    ) -> tuple[float, float, float, float]:
        """Sole-centre positions (mirrored support frame) the capture point reaches at touchdown."""
        a = math.exp(self._zeta * max(remaining, 0.0))
        lx, ly = support.inverse_apply(*xi)
        x_lo, x_hi, y_lo, y_hi = self._zmp_box
        bx = (a * lx - (a - 1.0) * x_hi, a * lx - (a - 1.0) * x_lo)
        by = (a * ly - (a - 1.0) * y_hi, a * ly - (a - 1.0) * y_lo)
        if swing.side < 0.0:
            by = (-by[1], -by[0])
        return bx[0], bx[1], by[0], by[1]

    def swing_reach(
        self, swing: Foot, resting: Pose2, remaining: float, view: SteppingView | None = None
    ) -> SwingReach:
        """Targets the swing foot can land on in ``remaining`` [s] within its acceleration bounds.

        From the COM stage's commanded swing-foot state when that foot is in the air (``view``),
        else from ``resting``, at rest.
        """
        if view is not None and view.swing_latched is swing and view.swing_pose is not None:
            pose, (vx, vy, vyaw) = view.swing_pose, view.swing_rates
        else:
            pose, (vx, vy, vyaw) = resting, (0.0, 0.0, 0.0)
        a, a_yaw = self.params.swing_max_acceleration, self._max_yaw_acceleration
        x_lo, x_hi = reach_interval(pose.x, vx, remaining, a)
        y_lo, y_hi = reach_interval(pose.y, vy, remaining, a)
        d_lo, d_hi = reach_interval(0.0, vyaw, remaining, a_yaw)
        return SwingReach(x_lo, x_hi, y_lo, y_hi, pose.yaw, d_lo, d_hi)

    def centre_in_box(self, support: Pose2, target: Pose2, swing: Foot, box: tuple) -> bool:
        """Whether ``target``'s sole centre lies in ``box`` (mirrored support frame)."""
        cx, cy = target.compose(*self._centre)[:2]
        x, y = support.inverse_apply(cx, cy)
        y *= swing.side
        return box[0] <= x <= box[1] and box[2] <= y <= box[3]

    def predict(self, T_world_left: Pose2, T_world_right: Pose2) -> FootstepPlan | None:
        """The decision from the stance (``T_world_left``, ``T_world_right``), cached."""
        if self._goal is None:
            return None
        key = (self._goal, T_world_left, T_world_right)
        plan = self._predictions.get(key)
        if plan is None:
            if len(self._predictions) > 64:
                self._predictions.clear()
            plan = self.decide(self._goal, T_world_left, T_world_right)
            self._predictions[key] = plan
        return plan

    def decide(
        self,
        goal: Pose2,
        left: Pose2,
        right: Pose2,
        swing_latched: Foot | None = None,
        capture: tuple[tuple[float, float], float] | None = None,
        reach: SwingReach | None = None,
    ) -> FootstepPlan:
        """The footstep decision from the stance (``left``, ``right``) towards ``goal``.

        Args:
            capture: (capture point [m], time to touchdown [s]) to restrict the targets to
                those reachable by touchdown (time-aware region); None: no restriction.
            reach: the swing foot's reach by touchdown (time-aware region, latched foot).
        """
        stance = (left, right)
        body0 = mid_pose(left, right)
        ends = (self.rail_end(goal, Foot.LEFT), self.rail_end(goal, Foot.RIGHT))
        if swing_latched is None:
            if self._arrived(left, ends[0]) and self._arrived(right, ends[1]):
                return FootstepPlan(None, None, 1.0, standing=True)
            candidates: tuple[Foot, ...] = (Foot.LEFT, Foot.RIGHT)
        else:
            candidates = (swing_latched,)
        options = []
        boxes = {}
        for foot in candidates:
            support = stance[foot.other]
            box = None
            if capture is not None:
                box = boxes[foot] = self.reachable_box(support, foot, capture[0], capture[1])
            s = self.largest_s(body0, goal, support, foot, box, reach if foot is swing_latched else None)
            if s is None:
                continue
            target = self.rail_point(body0, goal, foot, s)
            if swing_latched is None and self._arrived(stance[foot], target):
                continue  # stepping would not move this foot
            dist, dyaw = stance[foot].distance(ends[foot])
            options.append((s, dist + self.w * dyaw, foot, target))
        if not options and capture is not None and swing_latched is not None:
            foot = swing_latched
            return FootstepPlan(
                foot, self._nearest_reachable(body0, goal, stance[foot.other], foot, boxes[foot], reach), 0.0
            )
        if not options:
            if swing_latched is not None:
                foot = swing_latched
            else:
                # no allowable rail point: the foot further from its end recovers the stance
                gaps = [sum(stance[f].distance(ends[f])) for f in (Foot.LEFT, Foot.RIGHT)]
                foot = Foot.LEFT if gaps[0] >= gaps[1] else Foot.RIGHT
            target = self._fallback(body0, goal, stance[foot.other], foot)
            if swing_latched is None and self._arrived(stance[foot], target):
                return FootstepPlan(None, None, 0.0, standing=True)
            return FootstepPlan(foot, target, 0.0)
        options.sort(key=lambda o: (round(o[0], 9), o[1]), reverse=True)
        s, _, foot, target = options[0]
        return FootstepPlan(foot, target, s)


# registered after its definition, not by a class decorator: a decorated class is not a native
# class when this module is compiled (workbench compile)
FOOTSTEP_STAGES.register("virtual-rail")(VirtualRail)
