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
the state are the stabilizer's planning state (the measured COM, a reference, or a blend);
the acceleration is the controller's own. Each cycle the commanded ZMP is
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
touchdown. A step from standing has the longer ``start_double_support_time`` and the same
single support, ``step_time - double_support_time``: it lands that much later. So has a
*re-step*, a step by the foot that has just landed (the footstep stage may name it when the
goal changes at a touchdown): the COM is then heading onto that foot, and its reference
starts there and ramps back to the other foot (``docs/design/stabilizer.md``).
Past the current touchdown, the footstep stage is asked what it would do from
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
reference commits to it), its touchdown time set ``step_time`` ahead (later from standing,
above). Lift-off comes at the
end of the initial double support, postponed (and the touchdown with it, counted) until
the commanded ZMP lies ``liftoff_margin`` inside the support sole. The swing foot follows
the minimum-acceleration law (16) in x, y and yaw
(:class:`~controllers.swing.SwingFoot`) and ``h sin^2(pi u)``
vertically; its target follows the footstep plan until ``freeze_time`` before touchdown
and is then held (counted), since a target moved in the last cycles is reached only with
huge accelerations (``docs/design/preview.md``). ``Command.touchdown`` is set in the
cycle at whose end it lands. With no step due (the plan says standing) the reference ramps
to the centre of the stance and stays there.

**Lifecycle** (:class:`~controllers.stepping.SteppingComStage`). The feet on the ground are
commanded where they were put down, the swing starts from there, and the ZMP reference is
built on those poses; the footstep target is commanded relative to the support foot
(``target_relative``), held once frozen. After a touchdown, the next step starts only once
the landed foot is measured in contact (at most ``double_support_time`` later): until then
the footstep stage has not re-anchored that foot and may name it again. The COM state the
law reads is the stabilizer's (:mod:`controllers.stabilizer`). A momentum offset ``d`` is
known now, not over the horizon: the law plans the model's ZMP only, and the command is the
CoP, the model's ZMP plus ``d`` (saturated, with the anti-windup on the CoP minus ``d``).
Previewed as held (the law on ``c + d``), ``d``, which follows the commanded acceleration,
would come back through the position gain and close a loop of gain above one
(``docs/design/stabilizer.md``). The predicted footsteps are asked of the footstep stage in
its (measured) world, the stance moved there with the support foot, and their targets moved
back, as the current target is.

**Walking from rest** is previewed: in the start double support of a walk whose reference
was at rest, the reference holds there, then ramps to the support sole over the last
``double_support_time``, as in every step, so that the law sees the ramp a horizon ahead.
A walk that starts while the reference still moves (a goal change just after a stop) ramps
from the start of its double support.

Kajita's published settings are the defaults (``preview_period`` 5 ms, a 1.6 s preview,
``Q_e`` 1, ``Q_x`` 0, ``R`` 1e-6). How the stage was made to walk on PyBullet is in
``docs/design/preview.md``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from controllers.com.frames import moved
from controllers.params import ParameterError, check_range, param
from controllers.registry import COM_STAGES
from controllers.stacks import register_stack
from controllers.stepping import DOUBLE, STAND, SWING, SteppingComStage, SteppingParams
from controllers.types import Command, ComState, Foot, FootstepPlan, Observation, Pose2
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
class PreviewParams(SteppingParams):
    """Parameters of the preview-control COM stage (the lifecycle's are inherited)."""

    preview_period: float = param(
        0.005,
        "s",
        "sampling period T of the cart-table model and of the law (a multiple of the cycle)",
        gt=0.0,
    )
    preview_horizon: float = param(1.6, "s", "preview horizon N T (Kajita: 1.6 s)", gt=0.0)
    weight_zmp: float = param(1.0, "1/m^2", "Q_e, weight of the ZMP tracking error", gt=0.0)
    weight_state: float = param(0.0, "-", "Q_x, weight of the state increments (Kajita: 0)", ge=0.0)
    weight_jerk: float = param(1e-6, "s^6/m^2", "R, weight of the jerk increments (Kajita: 1e-6)", gt=0.0)
    hold_tail: bool = param(
        True, "-", "hold the reference past the horizon (adds the tail gains; translation-invariant)"
    )
    replan_period: float = param(
        0.02, "s", "the ZMP reference is rebuilt from the current state at least this often", gt=0.0
    )
    double_support_time: float = param(
        0.1, "s", "initial double support of a step: the reference moves to the support sole", gt=0.0
    )
    start_double_support_time: float = param(
        0.5,
        "s",
        "initial double support of a step from standing (its single support is the nominal one)",
        gt=0.0,
    )
    freeze_time: float = param(
        0.1, "s", "the swing foot's target is frozen this long before touchdown (0: never)", ge=0.0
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


@COM_STAGES.register("preview")
class PreviewControl(SteppingComStage):
    """Kajita's ZMP preview control with a ZMP reference re-planned from the footstep plan."""

    Params = PreviewParams
    summary = "ZMP preview control on the cart-table model, DARE gains (Kajita 2003)"
    latch_at_start = True  # the reference commits to the step's foot from its start

    def __init__(self, params: PreviewParams, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        ratio = params.preview_period / dt
        self._every = int(round(ratio))
        if self._every < 1 or abs(ratio - self._every) > 1e-6:
            raise ParameterError(
                f"preview_period = {params.preview_period} s must be a whole multiple of the "
                f"control cycle plant.dt = {dt} s"
            )
        self.gains = preview_gains(
            params.preview_period,
            robot.com_height,
            params.horizon_steps,
            params.weight_zmp,
            params.weight_state,
            params.weight_jerk,
        )
        self._G_p = self.gains.preview_row(params.hold_tail)
        n = self.gains.steps
        self._extra = int(math.ceil(params.replan_period / params.preview_period)) + 2
        self._grid = np.arange(n + self._extra + 1) * params.preview_period
        self._reset_law()

    # -- state -------------------------------------------------------------------------

    def _reset_law(self) -> None:
        self._k = 0  # cycles since reset
        self._acc = [0.0, 0.0]  # cart-table accelerations (x, y) [m/s^2]
        self._jerk = [0.0, 0.0]  # jerk held over the current sample [m/s^3]
        self._err_sum = [0.0, 0.0]  # sum of ZMP errors over samples [m]
        self._mid = ((0.0, 0.0), (0.0, 0.0))  # (c_mid, a_mid) per axis of the current cycle
        self._hold: tuple[float, float] = (0.0, 0.0)  # where the reference was held
        self._t_hold = 0.0  # from when the current ramp starts
        self._postponed = False
        self._landed: Foot | None = None  # the foot whose touchdown no step followed yet
        self._ds = self.params.double_support_time  # initial double support of this step
        self._announced = False  # a walk from rest whose start ramp is previewed (holds first)
        self._samples: np.ndarray | None = None  # (M, 2) reference on the preview grid
        self._t_samples = 0.0
        self._replan_due = True
        self._planned_target: Pose2 | None = None
        self.liftoffs_postponed = 0
        self.replans = 0
        self.predictions = 0
        self.contact_waits = 0
        self.targets_frozen = 0

    def reset(self, obs: Observation) -> None:
        super().reset(obs)
        self._reset_law()
        self._hold = self.stepping.stance_centre()
        self._t_hold = obs.t

    def stats(self) -> dict:
        return {
            **super().stats(),
            "liftoffs_postponed": self.liftoffs_postponed,
            "zmp_reference_replans": self.replans,
            "footstep_predictions": self.predictions,
            "touchdown_contact_wait_cycles": self.contact_waits,
            "swing_target_frozen_cycles": self.targets_frozen,
        }

    def sole_centre(self, pose: Pose2) -> tuple[float, float]:
        """World position of the sole centre of a foot at ``pose``."""
        return self.stepping.sole_centre(pose)

    def _stance_centre(self, left: Pose2, right: Pose2) -> tuple[float, float]:
        lx, ly = self.sole_centre(left)
        rx, ry = self.sole_centre(right)
        return 0.5 * (lx + rx), 0.5 * (ly + ry)

    # -- ZMP reference -----------------------------------------------------------------

    def reference_knots(self, obs: Observation, t: float) -> list[tuple[float, float, float]]:
        """Breakpoints (t, x, y) of the piecewise-linear ZMP reference from the current state."""
        p, s = self.params, self.stepping
        ds, T_step = p.double_support_time, p.step_time
        placed = s.placed
        knots = [(self._t_hold, *self._hold)]
        if s.mode != STAND and self._announced and s.t_start + self._ds - ds > self._t_hold:
            # a walk from rest is previewed: the reference holds, then ramps as every step's
            knots.append((s.t_start + self._ds - ds, *self._hold))
        if s.mode == STAND:
            knots.append((self._t_hold + ds, *self._stance_centre(placed.left, placed.right)))
            return knots
        swing = s.foot
        stance = [placed.left, placed.right]
        support = self.sole_centre(stance[swing.other])
        knots.append((s.t_start + self._ds, *support))
        t_end = s.t_touchdown
        knots.append((t_end, *support))
        stance[swing] = s.target_ik
        last_swing = swing
        t_horizon = t + p.preview_horizon
        lookahead = self.lookahead
        # the footstep stage decides in the measured world: it is asked from the predicted
        # stance moved there with the support foot, and its targets are moved back, as the
        # current target is (``target_relative``)
        if s.target_relative:
            placed_support, measured_support = placed[swing.other], obs.foot(swing.other)
        else:
            placed_support = measured_support = placed[swing.other]
        for _ in range(p.max_predicted_steps):
            if t_end >= t_horizon:
                return knots
            plan = (
                lookahead.predict(
                    moved(stance[0], placed_support, measured_support),
                    moved(stance[1], placed_support, measured_support),
                )
                if lookahead is not None
                else None
            )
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
            stance[plan.swing] = moved(plan.T_world_target, measured_support, placed_support)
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
        self._planned_target = self.stepping.target
        self.replans += 1

    def reference_at(self, t: float) -> tuple[float, float]:
        """The stored ZMP reference at time ``t`` (held outside the stored samples)."""
        if self._samples is None:
            return self._hold
        i = int(round((t - self._t_samples) / self.params.preview_period))
        i = min(max(i, 0), len(self._samples) - 1)
        return float(self._samples[i, 0]), float(self._samples[i, 1])

    # -- the law -----------------------------------------------------------------------

    def _preview_sample(self, obs: Observation, com: ComState, t: float) -> None:
        p = self.params
        if (
            self._replan_due
            or self._samples is None
            or t - self._t_samples >= p.replan_period - 1e-9
            or self.stepping.target != self._planned_target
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
        inv_zeta2 = 1.0 / (self.zeta * self.zeta)
        jerk = self.gains.jerk
        # the model's (LIPM) ZMP tracks the reference; the CoP offset d enters the command
        # and the saturation only (not previewed: see the module docstring)
        for axis, (c, v) in enumerate(((com.x, com.vx), (com.y, com.vy))):
            a = self._acc[axis]
            self._err_sum[axis] += c - a * inv_zeta2 - now[axis]
            self._jerk[axis] = jerk(c, v, a, self._err_sum[axis], float(preview[axis]))

    def law(self, obs: Observation, com: ComState, t: float) -> tuple[float, float]:
        # the cart-table model's ZMP at mid-cycle, jerk held
        h = self.dt
        mid = []
        for axis, (c, v) in enumerate(((com.x, com.vx), (com.y, com.vy))):
            a, u = self._acc[axis], self._jerk[axis]
            mid.append((c + 0.5 * v * h + 0.125 * a * h * h, a + 0.5 * u * h))
        self._mid = (mid[0], mid[1])
        zeta2 = self.zeta * self.zeta
        dx, dy = com.zmp_offset  # the CoP: the model's ZMP plus d
        return mid[0][0] - mid[0][1] / zeta2 + dx, mid[1][0] - mid[1][1] / zeta2 + dy

    def integrate(self, com: ComState, z: tuple[float, float], zmp: tuple[float, float]) -> ComState:
        h, zeta2 = self.dt, self.zeta * self.zeta
        if zmp[0] != z[0] or zmp[1] != z[1]:
            # anti-windup: the acceleration the saturated ZMP (the CoP, minus d) actually gives
            for axis in (0, 1):
                model = zmp[axis] - com.zmp_offset[axis]
                self._acc[axis] = zeta2 * (self._mid[axis][0] - model) + 0.5 * self._jerk[axis] * h
        else:
            for axis in (0, 1):
                self._acc[axis] += self._jerk[axis] * h
        return super().integrate(com, z, zmp)

    # -- steps -------------------------------------------------------------------------

    def _start_step(self, foot: Foot, t: float, from_rest: bool) -> None:
        """Start a step of ``foot`` at ``t``; the reference ramps from ``self._hold``."""
        p = self.params
        self._ds = p.start_double_support_time if from_rest else p.double_support_time
        self._postponed = False
        self._t_hold = t
        # the single support keeps its nominal length: a longer start double support lands later
        self.stepping.begin(foot, t, t + p.step_time + (self._ds - p.double_support_time), t + self._ds)
        self._replan_due = True

    def _reference_static(self, t: float) -> bool:
        """Whether the ZMP reference is at rest at ``t``.

        At rest: standing, its ramp to the stance centre over (or none needed), or held
        before an announced start ramp. A walk is announced only from a reference at rest:
        held where a moving reference was, the law would first have to stop the COM there.
        """
        s, ds = self.stepping, self.params.double_support_time
        if s.mode == STAND:
            return t >= self._t_hold + ds - 1e-9 or self._hold == s.stance_centre()
        return self._announced and t <= s.t_start + self._ds - ds + 1e-9

    def _stand(self, t: float, hold: tuple[float, float]) -> None:
        self.stepping.stand()
        self._hold = hold
        self._t_hold = t
        self._replan_due = True

    def schedule(self, obs: Observation, plan: FootstepPlan, t: float) -> None:
        self._schedule(obs, plan, t)
        s = self.stepping
        # the target commanded (IK's world), held once frozen
        if s.mode != STAND and s.target is not None:
            frozen = s.mode == SWING and s.t_touchdown - t <= self.params.freeze_time + 1e-9
            if not (frozen and s.target_ik is not None):
                s.aim(obs, s.target)
        if self._k % self._every == 0:
            self._preview_sample(obs, self._com, t)
        self._k += 1

    def step(self, obs: Observation, plan: FootstepPlan, com: ComState | None = None) -> Command:
        self._com = com if com is not None else ComState.measured_from(obs)
        return super().step(obs, plan, self._com)

    def _schedule(self, obs: Observation, plan: FootstepPlan, t: float) -> None:
        """Start, cancel or switch the step per the footstep plan (before lift-off)."""
        s = self.stepping
        landed, self._landed = self._landed, None
        if (
            s.mode == STAND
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
        if s.mode == SWING:
            if plan.T_world_target is not None and plan.swing is s.foot:
                if s.t_touchdown - t > self.params.freeze_time + 1e-9:
                    s.target = plan.T_world_target
                elif plan.T_world_target != s.target:
                    self.targets_frozen += 1
            return
        if plan.swing is None or plan.T_world_target is None:
            if s.mode == DOUBLE:  # the plan withdrew the step
                self._stand(t, self.reference_at(t))
            return
        if s.mode == STAND:
            # a new step starts from where the reference is now (the support sole of the
            # step that just landed, or on the way to / at the centre of the stance)
            from_rest = landed is None  # not right after a touchdown
            static = self._reference_static(t)
            restep = plan.swing is landed
            if from_rest:
                self._hold = self.reference_at(t)
                self._t_hold = t
            elif restep:
                self._hold = self.sole_centre(s.placed[landed])
                self._t_hold = t
            self._start_step(plan.swing, t, from_rest or restep)
            self._announced = from_rest and static
        elif plan.swing is not s.foot:  # the plan switched feet before lift-off
            static = self._reference_static(t)
            self._hold = self.reference_at(t)
            self._start_step(plan.swing, t, self._ds == self.params.start_double_support_time)
            self._announced = self._ds > self.params.double_support_time and static
        s.target = plan.T_world_target

    def may_lift_off(self, t: float) -> bool:
        return t >= self.stepping.t_start + self._ds - 1e-9

    def on_liftoff(self, t: float) -> None:
        self._replan_due = True

    def on_postpone(self, t: float) -> None:
        # wait one more cycle, keeping the swing duration
        if not self._postponed:
            self._postponed = True
            self.liftoffs_postponed += 1
        self.stepping.t_touchdown = t + self.dt + self.params.step_time - self.params.double_support_time

    def on_touchdown(self, t: float, foot: Foot) -> None:
        self._hold = self.sole_centre(self.stepping.placed[foot.other])
        self._t_hold = t + self.dt
        self._landed = foot
        self._replan_due = True


register_stack(
    "preview",
    "virtual-rail",
    "preview",
    "Kajita's ZMP preview control on the footsteps of virtual rails",
)
