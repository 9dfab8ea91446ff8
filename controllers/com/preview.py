"""ZMP preview control on the cart-table model (Kajita et al., ICRA 2003).

**Model and law.** Per horizontal axis the cart-table state ``x = (c, cd, cdd)`` (COM
position, velocity, acceleration) is driven by the jerk ``u``, sampled with the period
``T`` (``preview_period``), and its ZMP is ``p = c - z_c / g cdd``::

    x(k+1) = A x(k) + B u(k),   p(k) = C x(k),   C = (1, 0, -z_c / g)

The preview servo of Katayama et al. (1985) minimises
``sum Q_e e^2 + dx' Q_x dx + R du^2`` with ``e = p - p_ref``; its gains come from the
discrete algebraic Riccati equation of the augmented system (``scipy.linalg.
solve_discrete_are``) and the law is::

    u(k) = -G_I sum_{i<=k} e(i) - G_x x(k) - sum_{j=1}^{N} G_p(j) p_ref(k + j)

with ``N = preview_horizon / T``. Beyond the horizon the reference is taken as held at its
last previewed value: the gains of the infinite tail sum to ``G_tail`` (closed form), added
on ``p_ref(k + N)``. Since ``G_x[0] + sum G_p + G_tail = 0``, the law is then exactly
invariant to translations (truncating the horizon would otherwise pull the COM towards
the world origin).

**Running it at the control cycle.** The law is evaluated every ``T`` (5 ms by default,
the control cycle is 1 ms); the jerk is held between samples. The position and velocity of
the state are the COM stage's reference state (the ``feedback`` scheme, see
:mod:`controllers.com.reference`: the measured COM, the stage's own integrated reference,
or a blend); the acceleration is the controller's own. Each cycle the commanded ZMP is
``p = c - cdd / zeta^2`` at mid-cycle, the ZMP that gives the COM-ZMP model the
acceleration the cart-table model asks for. It is saturated into the support polygon (the
support sole in single support, the hull of the soles in double support); when saturated,
the model's acceleration is reset to the one that ZMP actually produces (anti-windup), and
the cycle is counted.

**ZMP reference over the horizon**, from a footstep stage that decides one step at a time.
A step lasts ``step_time`` from its start to touchdown: an initial double support of
``double_support_time`` during which the reference moves linearly from where it was held
(the centre of the stance when starting from standing, else the previous support sole) to
the centre of the support sole, then single support with the reference on it until
touchdown. Past the current touchdown, the footstep stage is asked what it would do from
the stance after that touchdown (the swing foot on its target; ``FootstepStage.predict``,
side-effect free), and again from the stance after that predicted step, until the horizon
is covered: each predicted step adds its own ramp to its support sole and its hold; a
predicted stop ends the reference with a ramp to the centre of the final stance. A
footstep stage that cannot predict (``predict`` returns None) gets the assumption that the
walk goes on with the foot that just landed as the next support. The reference is sampled
on the preview grid at every *re-plan*: at least every ``replan_period`` (20 ms by
default, after Nishiwaki & Kagami), and at the next sample after any event that changes
its structure (a step starts, is cancelled or changes foot, lift-off, touchdown, standing).
Between re-plans the stored samples are used, so the current footstep target (which the
footstep stage may move any cycle) reaches the reference within ``replan_period``; the
swing foot follows the target every cycle.

**Steps** (the conventions of :mod:`controllers.com.zmp_stepping`): a step starts when
the footstep plan asks for one; its swing foot is latched from the start of the step (the
reference commits to it), its touchdown time set ``step_time`` ahead. Lift-off comes at the
end of the initial double support, postponed (and the touchdown with it, counted) until
the commanded ZMP lies ``liftoff_margin`` inside the support sole. The swing foot follows
the minimum-acceleration law (16) in x, y and yaw
(:func:`~controllers.com.zmp_stepping.min_acceleration_step`) and ``h sin^2(pi u)``
vertically; its target follows the footstep plan until ``freeze_time`` before touchdown
and is then held (counted), since a target moved in the last cycles is reached only with
huge accelerations (on ``pybullet`` a 10 deg re-target 12 ms before touchdown threw the
robot off the floor). ``Command.touchdown`` is set in the cycle at whose end it lands. With
no step due (the plan says standing) the reference ramps to the centre of the stance and
stays there.

**On a robot** (position-servoed joints, ``pybullet``): the feet on the ground are
commanded where they were put down (:class:`~controllers.base.PlacedFeet`), the swing
starting from there, and the ZMP reference is built on those poses; the IK's COM target is
the stage's own reference (:class:`~controllers.com.reference.ComReference`, the
``feedback`` scheme). After a touchdown, the next step starts only once the landed foot is
measured in contact (at most ``double_support_time`` later): until then the footstep stage
has not re-anchored that foot and may name it again, and latched it would never be
re-anchored (found on pybullet: the same foot was asked to step again and again; counted;
immediate on ``lipm``).

**Two worlds** (``stance_relative``, ``target_relative``; with ``blend`` or ``admittance``),
as in :mod:`controllers.com.zmp_stepping`, through the same mapping
(:class:`controllers.com.frames.TwoWorlds`): the measured COM and CoP are moved with the
stance feet (the support foot once the swing foot has lifted off) from their measured onto
their placed poses before the feedback scheme reads them; the ZMP reference, the support
polygon, the lift-off test and the saturation use the placed soles; the commanded ZMP is
mapped back into the measured world. The footstep target is commanded (swing foot, and
the reference built on it and on the predicted steps) at ``T_placed T_measured^-1
T_target`` of the support foot, held once frozen; a re-plan is still triggered by the
footstep stage's own target only, so measurement noise of the support foot does not
re-plan every sample. On ``lipm`` (``measured``) nothing changes.

Measured on ``pybullet`` (``mighty``, ``placo``; the plant suggests ``blend_gain`` 0.04 for
``preview``): paper_a reached (goal error 0.003 mm, ZMP RMS 18.7 mm; it fell at 5.8 s
before), paper_b reached (0.009 mm, 16.1 mm; before 17.7 mm), paper_c still falls (2.87 s:
the goal change 0.21 s before a touchdown moves the target 11 cm back, the law saturates
the ZMP at the toe to brake, the COM runs backwards, and the next lift-off waits for a
ZMP that never enters the support sole). Without the mapping paper_a is reached too, less
precisely (0.2 mm); with the mapping and the common 2 % blend it fell on paper_a (3.8 s)
and paper_b (8.2 s), with 6 % on paper_a. Not adopted: the legs' momentum compensation
of ``zmp-stepping`` (the preview reference shifted by ``-d``): the loop through the
servoed legs diverged in the first double support (``d`` at its 30 mm bound, the ZMP
saturated from 20 ms); the time-aware region of ``virtual-rail`` (fell on paper_a at
1.3 s: preview latches the swing foot from the start of the step, so the region applies
during the double support).

**Defaults** tuned on ``pybullet`` (``mighty``, paper_a and paper_b): ``weight_jerk``
5e-6 (Kajita's 1e-6 walks too, with more ZMP saturation; 2e-5 fell) and
``start_double_support_time`` 0.5 s (0.3 and 0.4 s fell at the start: from rest the
reference ramps with no anticipation and the law saturates the ZMP at the sole edges, which
the servoed robot follows late; 0.45-0.55 s walked).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from controllers.base import ComStage, PlacedFeet
from controllers.com.frames import TwoWorlds, TwoWorldsParams
from controllers.com.reference import ComReference
from controllers.geometry import clip_to_sole, in_sole, project, support_polygon
from controllers.params import ParameterError, check_range, param
from controllers.registry import COM_STAGES
from controllers.stacks import register_stack
from controllers.swing import SwingFoot
from controllers.types import Command, Foot, FootstepPlan, Observation, Phase, Pose2
from robots import GRAVITY, RobotDescription

# -- gains --------------------------------------------------------------------------------


@dataclass(frozen=True)
class PreviewGains:
    """Gains of the preview servo for one sampling period and COM height.

    Attributes:
        A: cart-table state matrix (3 x 3).
        B: jerk input vector (3,).
        C: ZMP output row (3,).
        G_I: gain on the integral of the ZMP error [1/s^3 per m].
        G_x: state feedback gains (3,).
        G_p: preview gains G_p(1..N) on p_ref(k + 1..k + N) (N,).
        G_tail: sum of the preview gains past the horizon, G_p(N + 1..infinity).
    """

    period: float
    com_height: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    G_I: float
    G_x: np.ndarray
    G_p: np.ndarray
    G_tail: float

    @property
    def steps(self) -> int:
        """Preview horizon N in samples."""
        return len(self.G_p)

    def preview_row(self, hold_tail: bool = True) -> np.ndarray:
        """Gains on p_ref(k + 1..k + N); with ``hold_tail`` the last one carries G_tail."""
        row = self.G_p.copy()
        if hold_tail:
            row[-1] += self.G_tail
        return row

    def jerk(self, c: float, cd: float, cdd: float, error_sum: float, preview: float) -> float:
        """The law u(k) [m/s^3].

        Args:
            c: COM position [m].
            cd: COM velocity [m/s].
            cdd: COM acceleration [m/s^2].
            error_sum: sum of the ZMP errors p(i) - p_ref(i) up to and including k [m].
            preview: ``preview_row() @ p_ref(k + 1..k + N)`` [m/s^3].
        """
        G_x = self.G_x
        return -(self.G_I * error_sum + G_x[0] * c + G_x[1] * cd + G_x[2] * cdd + preview)


def preview_gains(
    period: float,
    com_height: float,
    steps: int,
    weight_zmp: float = 1.0,
    weight_state: float = 0.0,
    weight_jerk: float = 1e-6,
    gravity: float = GRAVITY,
) -> PreviewGains:
    """Preview-servo gains (Katayama et al. 1985; Kajita et al. 2003) from the DARE.

    Args:
        period: sampling period T [s].
        com_height: cart-table height z_c [m].
        steps: preview horizon N in samples (>= 1).
        weight_zmp: Q_e, weight of the ZMP error (> 0).
        weight_state: Q_x, weight of the state increments (>= 0, times identity).
        weight_jerk: R, weight of the jerk increments (> 0).
        gravity: g [m/s^2].

    Raises:
        ParameterError: a value out of range, named with its value.
    """
    checks = (
        ("period", period, period > 0.0, "> 0 [s]"),
        ("com_height", com_height, com_height > 0.0, "> 0 [m]"),
        ("steps", steps, isinstance(steps, int) and steps >= 1, "an integer >= 1"),
        ("weight_zmp", weight_zmp, weight_zmp > 0.0, "> 0"),
        ("weight_state", weight_state, weight_state >= 0.0, ">= 0"),
        ("weight_jerk", weight_jerk, weight_jerk > 0.0, "> 0"),
        ("gravity", gravity, gravity > 0.0, "> 0 [m/s^2]"),
    )
    for name, value, ok, rule in checks:
        if not (ok and math.isfinite(value)):
            raise ParameterError(f"preview gains: {name} = {value!r}: must be {rule}")
    T = period
    A = np.array([[1.0, T, T * T / 2.0], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    B = np.array([[T**3 / 6.0], [T * T / 2.0], [T]])
    C = np.array([[1.0, 0.0, -com_height / gravity]])
    # augmented (incremental) system: state (e, dx), input du
    A_aug = np.block([[np.eye(1), C @ A], [np.zeros((3, 1)), A]])
    B_aug = np.vstack([C @ B, B])
    I_aug = np.array([[1.0], [0.0], [0.0], [0.0]])
    F_aug = np.vstack([C @ A, A])
    Q = np.zeros((4, 4))
    Q[0, 0] = weight_zmp
    Q[1:, 1:] = weight_state * np.eye(3)
    R = np.array([[weight_jerk]])
    try:
        P = scipy.linalg.solve_discrete_are(A_aug, B_aug, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ParameterError(
            f"preview gains: the Riccati equation has no solution for preview_period = {period} s, "
            f"weight_zmp = {weight_zmp}, weight_state = {weight_state}, weight_jerk = {weight_jerk} ({exc})"
        ) from None
    K = np.linalg.inv(R + B_aug.T @ P @ B_aug) @ B_aug.T  # (1, 4)
    G_I = float((K @ P @ I_aug)[0, 0])
    G_x = (K @ P @ F_aug).ravel()
    A_closed_T = (A_aug - B_aug @ K @ P @ A_aug).T
    G_p = np.empty(steps)
    G_p[0] = -G_I
    X = -A_closed_T @ P @ I_aug  # X(1)
    for j in range(1, steps):
        G_p[j] = (K @ X)[0, 0]  # G_p(j + 1) = K X(j)
        X = A_closed_T @ X
    # X is X(N): sum_{m >= N} K X(m) = K (I - A_c')^-1 X(N)
    G_tail = float((K @ np.linalg.solve(np.eye(4) - A_closed_T, X))[0, 0])
    return PreviewGains(period, com_height, A, B.ravel(), C.ravel(), G_I, G_x, G_p, G_tail)


# -- the COM stage ------------------------------------------------------------------------


@dataclass(frozen=True)
class PreviewParams(TwoWorldsParams):
    """Parameters of the preview-control COM stage (the feedback and two-worlds settings first)."""

    preview_period: float = param(
        0.005,
        "s",
        "sampling period T of the cart-table model and of the law (a multiple of the cycle)",
        gt=0.0,
    )
    preview_horizon: float = param(1.6, "s", "preview horizon N T (Kajita: 1.6 s)", gt=0.0)
    weight_zmp: float = param(1.0, "1/m^2", "Q_e, weight of the ZMP tracking error", gt=0.0)
    weight_state: float = param(0.0, "-", "Q_x, weight of the state increments (Kajita: 0)", ge=0.0)
    weight_jerk: float = param(
        5e-6, "s^6/m^2", "R, weight of the jerk increments (Kajita: 1e-6; 5e-6 tuned on pybullet)", gt=0.0
    )
    hold_tail: bool = param(
        True, "-", "hold the reference past the horizon (adds the tail gains; translation-invariant)"
    )
    replan_period: float = param(
        0.02, "s", "the ZMP reference is rebuilt from the current state at least this often", gt=0.0
    )
    step_time: float = param(0.8, "s", "time from the start of a step to touchdown", gt=0.0)
    double_support_time: float = param(
        0.1, "s", "initial double support of a step: the reference moves to the support sole", gt=0.0
    )
    start_double_support_time: float = param(
        0.5, "s", "initial double support of a step that starts from standing (no anticipation)", gt=0.0
    )
    swing_height: float | None = param(
        None, "m", "apex h of the vertical swing profile h sin^2(pi u); default: the robot's", ge=0.0
    )
    freeze_time: float = param(
        0.1, "s", "the swing foot's target is frozen this long before touchdown (0: never)", ge=0.0
    )
    liftoff_margin: float = param(
        0.0, "m", "lift-off once the commanded ZMP is this far inside the support sole", ge=0.0
    )
    max_liftoff_wait: float = param(
        1.0,
        "s",
        "lift-off is forced once a step has waited this long past its initial double support (the "
        "commanded ZMP may never enter the support sole)",
        gt=0.0,
    )
    max_predicted_steps: int = param(
        4, "-", "footsteps asked of the footstep stage past the current touchdown, at most", ge=0
    )

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            check_range(getattr(self, f.name), f, f.name)
        if not self.double_support_time < self.step_time:
            raise ParameterError(
                f"double_support_time = {self.double_support_time} s must be < step_time = {self.step_time} s"
            )
        if not self.start_double_support_time < self.step_time:
            raise ParameterError(
                f"start_double_support_time = {self.start_double_support_time} s must be < "
                f"step_time = {self.step_time} s"
            )
        if self.preview_horizon < self.preview_period:
            raise ParameterError(
                f"preview_horizon = {self.preview_horizon} s must be >= "
                f"preview_period = {self.preview_period} s"
            )

    @property
    def horizon_steps(self) -> int:
        """Preview horizon N in samples."""
        return max(1, int(round(self.preview_horizon / self.preview_period)))


# step states
_STAND, _DOUBLE, _SWING = 0, 1, 2


@COM_STAGES.register("preview")
class PreviewControl(ComStage):
    """Kajita's ZMP preview control with a ZMP reference re-planned from the footstep plan."""

    Params = PreviewParams
    summary = "ZMP preview control on the cart-table model, DARE gains (Kajita 2003)"

    def __init__(self, params: PreviewParams, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        ratio = params.preview_period / dt
        self._every = int(round(ratio))
        if self._every < 1 or abs(ratio - self._every) > 1e-6:
            raise ParameterError(
                f"preview_period = {params.preview_period} s must be a whole multiple of the "
                f"control cycle plant.dt = {dt} s"
            )
        self.zeta = robot.zeta
        self.gains = preview_gains(
            params.preview_period,
            robot.com_height,
            params.horizon_steps,
            params.weight_zmp,
            params.weight_state,
            params.weight_jerk,
        )
        self._G_p = self.gains.preview_row(params.hold_tail)
        self._height = robot.swing_height if params.swing_height is None else params.swing_height
        self._sole = robot.sole
        self._sole_c = (
            0.5 * (robot.sole.x_min + robot.sole.x_max),
            0.5 * (robot.sole.y_min + robot.sole.y_max),
        )
        n = self.gains.steps
        self._stance_relative, self._target_relative = params.maps_stance, params.maps_target
        self._extra = int(math.ceil(params.replan_period / params.preview_period)) + 2
        self._grid = np.arange(n + self._extra + 1) * params.preview_period
        self._reset_state()

    # -- state -------------------------------------------------------------------------

    def _reset_state(self) -> None:
        p = self.params
        self.reference = ComReference.from_params(p, self.zeta, self.dt)
        self.placed = PlacedFeet()  # where the feet were put down (commanded there)
        self._worlds = TwoWorlds(self.placed)  # the measured world and the IK's
        self._k = 0  # cycles since reset
        self._acc = [0.0, 0.0]  # cart-table accelerations (x, y) [m/s^2]
        self._jerk = [0.0, 0.0]  # jerk held over the current sample [m/s^3]
        self._err_sum = [0.0, 0.0]  # sum of ZMP errors over samples [m]
        self._mode = _STAND
        self._swing: Foot | None = None
        self._target: Pose2 | None = None  # the footstep stage's target (measured world)
        self._target_ik: Pose2 | None = None  # the target commanded (the IK's world)
        self._t_start = 0.0
        self._t_liftoff = 0.0
        self._t_touchdown: float | None = None
        self._hold: tuple[float, float] = (0.0, 0.0)  # where the reference was held
        self._t_hold = 0.0  # from when the current ramp starts
        self._swing_foot = SwingFoot(self._height, self.dt)
        self._postponed = False
        self._landed: Foot | None = None  # the foot whose touchdown no step followed yet
        self._ds = self.params.double_support_time  # initial double support of this step
        self._samples: np.ndarray | None = None  # (M, 2) reference on the preview grid
        self._t_samples = 0.0
        self._replan_due = True
        self._planned_target: Pose2 | None = None
        self.steps = 0
        self.liftoffs_postponed = 0
        self.liftoffs_forced = 0
        self.saturated_cycles = 0
        self.replans = 0
        self.predictions = 0
        self.contact_waits = 0
        self.targets_frozen = 0

    def reset(self, obs: Observation) -> None:
        self._reset_state()
        self.reference.reset(obs)
        self.placed.reset(obs)
        self._hold = self._stance_centre(obs.T_world_left, obs.T_world_right)
        self._t_hold = obs.t

    def stats(self) -> dict:
        return {
            "touchdowns": self.steps,
            "liftoffs_postponed": self.liftoffs_postponed,
            "liftoffs_forced": self.liftoffs_forced,
            "zmp_saturated_cycles": self.saturated_cycles,
            "zmp_reference_replans": self.replans,
            "footstep_predictions": self.predictions,
            "touchdown_contact_wait_cycles": self.contact_waits,
            "swing_target_frozen_cycles": self.targets_frozen,
        }

    @property
    def swing_latched(self) -> Foot | None:
        return self._swing

    @property
    def time_to_touchdown(self) -> float | None:
        return None if self._t_touchdown is None else self._t_touchdown - self._t_now

    _t_now = 0.0

    # -- geometry ----------------------------------------------------------------------

    def sole_centre(self, pose: Pose2) -> tuple[float, float]:
        """World position of the sole centre of a foot at ``pose``."""
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        cx, cy = self._sole_c
        return pose.x + c * cx - s * cy, pose.y + s * cx + c * cy

    def _stance_centre(self, left: Pose2, right: Pose2) -> tuple[float, float]:
        lx, ly = self.sole_centre(left)
        rx, ry = self.sole_centre(right)
        return 0.5 * (lx + rx), 0.5 * (ly + ry)

    # -- ZMP reference -----------------------------------------------------------------

    def reference_knots(self, obs: Observation, t: float) -> list[tuple[float, float, float]]:
        """Breakpoints (t, x, y) of the piecewise-linear ZMP reference from the current state."""
        p = self.params
        ds, T_step = p.double_support_time, p.step_time
        placed = self.placed
        knots = [(self._t_hold, *self._hold)]
        if self._mode == _STAND:
            knots.append((self._t_hold + ds, *self._stance_centre(placed.left, placed.right)))
            return knots
        swing = self._swing
        stance = [placed.left, placed.right]
        support = self.sole_centre(stance[swing.other])
        knots.append((self._t_start + self._ds, *support))
        t_end = self._t_touchdown
        knots.append((t_end, *support))
        stance[swing] = self._target_ik
        last_swing = swing
        t_horizon = t + p.preview_horizon
        lookahead = self.lookahead
        for _ in range(p.max_predicted_steps):
            if t_end >= t_horizon:
                return knots
            plan = lookahead.predict(stance[0], stance[1]) if lookahead is not None else None
            if plan is None:
                break
            self.predictions += 1
            if plan.standing or plan.swing is None or plan.T_world_target is None:
                knots.append((t_end + ds, *self._stance_centre(stance[0], stance[1])))
                return knots
            support = self.sole_centre(stance[plan.swing.other])
            knots.append((t_end + ds, *support))
            t_end += T_step
            knots.append((t_end, *support))
            stance[plan.swing] = plan.T_world_target
            last_swing = plan.swing
        # unknown continuation: the foot that landed last supports the next step
        knots.append((t_end + ds, *self.sole_centre(stance[last_swing])))
        return knots

    def _replan(self, obs: Observation, t: float) -> None:
        knots = self.reference_knots(obs, t)
        kt = np.array([k[0] for k in knots])
        grid = t + self._grid
        self._samples = np.column_stack(
            (np.interp(grid, kt, [k[1] for k in knots]), np.interp(grid, kt, [k[2] for k in knots]))
        )
        self._t_samples = t
        self._replan_due = False
        self._planned_target = self._target
        self.replans += 1

    def reference_at(self, t: float) -> tuple[float, float]:
        """The stored ZMP reference at time ``t`` (held outside the stored samples)."""
        if self._samples is None:
            return self._hold
        i = int(round((t - self._t_samples) / self.params.preview_period))
        i = min(max(i, 0), len(self._samples) - 1)
        return float(self._samples[i, 0]), float(self._samples[i, 1])

    # -- the law -----------------------------------------------------------------------

    def _preview_sample(self, obs: Observation, t: float) -> None:
        p = self.params
        if (
            self._replan_due
            or self._samples is None
            or t - self._t_samples >= p.replan_period - 1e-9
            or self._target != self._planned_target
        ):
            self._replan(obs, t)
        i = int(round((t - self._t_samples) / p.preview_period))
        n = self.gains.steps
        if i + 1 + n > len(self._samples):  # pragma: no cover - the re-plan period prevents it
            self._replan(obs, t)
            i = 0
        now = self._samples[i]
        future = self._samples[i + 1 : i + 1 + n]
        preview = self._G_p @ future  # (2,)
        ref = self.reference
        inv_zeta2 = 1.0 / (self.zeta * self.zeta)
        jerk = self.gains.jerk
        for axis, (c, v) in enumerate(((ref.x, ref.vx), (ref.y, ref.vy))):
            a = self._acc[axis]
            self._err_sum[axis] += c - a * inv_zeta2 - now[axis]
            self._jerk[axis] = jerk(c, v, a, self._err_sum[axis], float(preview[axis]))

    # -- steps -------------------------------------------------------------------------

    def _start_step(self, foot: Foot, t: float, from_rest: bool) -> None:
        """Start a step of ``foot`` at ``t``; the reference ramps from ``self._hold``."""
        p = self.params
        self._ds = p.start_double_support_time if from_rest else p.double_support_time
        self._mode = _DOUBLE
        self._postponed = False
        self._swing = foot
        self._t_start = t
        self._t_hold = t
        self._t_touchdown = t + p.step_time
        self._replan_due = True

    def _stand(self, t: float, hold: tuple[float, float]) -> None:
        self._mode = _STAND
        self._swing = None
        self._t_touchdown = None
        self._hold = hold
        self._t_hold = t
        self._replan_due = True

    def _schedule(self, obs: Observation, plan: FootstepPlan, t: float) -> None:
        """Start, cancel or switch the step per the footstep plan (before lift-off)."""
        landed, self._landed = self._landed, None
        if (
            self._mode == _STAND
            and landed is not None
            and not obs.in_contact(landed)
            and t - self._t_hold < self.params.double_support_time
        ):
            # the foot that has just landed is not measured on the ground yet, so the
            # footstep stage has not re-anchored it and may name it again: a step latched
            # now would keep it latched, never re-anchored (immediate on lipm; waits at
            # most double_support_time)
            self._landed = landed
            self.contact_waits += 1
            return
        if self._mode == _SWING:
            if plan.T_world_target is not None and plan.swing is self._swing:
                if self._t_touchdown - t > self.params.freeze_time + 1e-9:
                    self._target = plan.T_world_target
                elif plan.T_world_target != self._target:
                    self.targets_frozen += 1
            return
        if plan.swing is None or plan.T_world_target is None:
            if self._mode == _DOUBLE:  # the plan withdrew the step
                self._stand(t, self.reference_at(t))
            return
        if self._mode == _STAND:
            # a new step starts from where the reference is now (the support sole of the
            # step that just landed, or on the way to / at the centre of the stance)
            from_rest = landed is None  # not right after a touchdown
            if from_rest:
                self._hold = self.reference_at(t)
                self._t_hold = t
            self._start_step(plan.swing, t, from_rest)
        elif plan.swing is not self._swing:  # the plan switched feet before lift-off
            self._hold = self.reference_at(t)
            self._start_step(plan.swing, t, self._ds == self.params.start_double_support_time)
        self._target = plan.T_world_target

    def _liftoff(self, obs: Observation, t: float) -> None:
        self._mode = _SWING
        self._t_liftoff = t
        self._swing_foot.start(self.placed[self._swing])
        self._replan_due = True

    def _swing_motion(self, t: float) -> tuple[Pose2, float, bool]:
        """Advance the swing foot one cycle; returns its pose, height and touchdown flag."""
        progress = (t + self.dt - self._t_liftoff) / (self._t_touchdown - self._t_liftoff)
        return self._swing_foot.advance(self._target_ik, self._t_touchdown - t, progress)

    # -- one cycle ---------------------------------------------------------------------

    def _command_target(self, obs: Observation, t: float) -> None:
        """The target in the IK's world (``target_relative``), held with the target once frozen."""
        if self._mode == _STAND or self._target is None:
            self._target_ik = None
            return
        if self._mode == _SWING and self._t_touchdown - t <= self.params.freeze_time + 1e-9:
            if self._target_ik is not None:
                return
        if self._target_relative:
            self._target_ik = self._worlds.target_to_commanded(obs, self._swing.other, self._target)
        else:
            self._target_ik = self._target

    def step(self, obs: Observation, plan: FootstepPlan) -> Command:
        ref = self.reference
        relative = self._stance_relative
        if relative:
            ref.update(self._worlds.measured_state(obs, self._swing if self._mode == _SWING else None))
        else:
            ref.update(obs)
        t = obs.t
        self._t_now = t
        h = self.dt
        self._schedule(obs, plan, t)
        self._command_target(obs, t)
        if self._k % self._every == 0:
            self._preview_sample(obs, t)
        self._k += 1
        # ZMP of the cart-table model at mid-cycle, jerk held
        zeta2 = self.zeta * self.zeta
        mid = []
        for axis, (c, v) in enumerate(((ref.x, ref.vx), (ref.y, ref.vy))):
            a, u = self._acc[axis], self._jerk[axis]
            a_mid = a + 0.5 * u * h
            c_mid = c + 0.5 * v * h + 0.125 * a * h * h
            mid.append((c_mid, a_mid))
        zx = mid[0][0] - mid[0][1] / zeta2
        zy = mid[1][0] - mid[1][1] / zeta2
        # with stance_relative the ZMP lives in the IK's world, the feet where they were placed
        ground = self.placed.left, self.placed.right
        if not relative:
            ground = obs.T_world_left, obs.T_world_right
        left, right = ground
        sole = self._sole
        if self._mode == _DOUBLE and t >= self._t_start + self._ds - 1e-9:
            support = ground[self._swing.other]
            if t - (self._t_start + self._ds) >= self.params.max_liftoff_wait - 1e-9:
                self.liftoffs_forced += 1
                self._liftoff(obs, t)
            elif in_sole(support, sole, zx, zy, self.params.liftoff_margin):
                self._liftoff(obs, t)
            else:  # wait one more cycle, keeping the swing duration
                if not self._postponed:
                    self._postponed = True
                    self.liftoffs_postponed += 1
                self._t_touchdown = t + h + self.params.step_time - self._ds
        # grounded feet are commanded where they were put down, not at their measured poses
        T_world_left, T_world_right = self.placed.left, self.placed.right
        z_left = z_right = 0.0
        touchdown = False
        phase = Phase.DOUBLE
        if self._mode == _SWING:
            support_foot = self._swing.other
            T_world_support = ground[support_foot]
            if in_sole(T_world_support, sole, zx, zy):
                zmp = (zx, zy)
            else:
                zmp = clip_to_sole(T_world_support, sole, zx, zy)
            pose, z, touchdown = self._swing_motion(t)
            if self._swing is Foot.LEFT:
                T_world_left, z_left = pose, z
            else:
                T_world_right, z_right = pose, z
            phase = Phase.single(support_foot)
        else:
            zmp = project(support_polygon(left, right, sole), zx, zy)
        if zmp[0] != zx or zmp[1] != zy:
            self.saturated_cycles += 1
            # anti-windup: the acceleration the saturated ZMP actually gives
            for axis in (0, 1):
                c_mid = mid[axis][0]
                self._acc[axis] = zeta2 * (c_mid - zmp[axis]) + 0.5 * self._jerk[axis] * h
        else:
            for axis in (0, 1):
                self._acc[axis] += self._jerk[axis] * h
        ref.integrate(zmp)
        com_x, com_y = ref.com_target()
        swing = self._swing
        stepping = self._mode != _STAND
        command = Command(
            phase=phase,
            p_world_com=(com_x, com_y, self.robot.com_height),
            v_world_com=(ref.vx, ref.vy, 0.0),
            p_world_zmp=self._worlds.to_measured(obs, zmp) if relative else zmp,
            T_world_left=T_world_left,
            T_world_right=T_world_right,
            z_left=z_left,
            z_right=z_right,
            swing=swing if stepping else plan.swing,
            T_world_target=self._target if stepping else None,
            time_to_touchdown=(self._t_touchdown - t) if stepping else None,
            touchdown=touchdown,
        )
        if touchdown:
            self.steps += 1
            self.placed.put(swing, T_world_left if swing is Foot.LEFT else T_world_right)
            support = self.sole_centre(self.placed[swing.other])
            self._mode = _STAND
            self._swing = None
            self._t_touchdown = None
            self._hold = support
            self._t_hold = t + h
            self._landed = swing
            self._replan_due = True
            self._worlds.clear_support()
        return command


register_stack(
    "preview",
    "virtual-rail",
    "preview",
    "Kajita's ZMP preview control on the footsteps of virtual rails",
)
