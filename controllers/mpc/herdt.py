"""Herdt et al. 2010: walking MPC with automatic footstep placement (the ``herdt-mpc`` stage).

Model and QP (per horizontal axis, the LIPM with jerk input, :mod:`controllers.mpc.prediction`)
-------------------------------------------------------------------------------------------
Decision variables (as in Herdt et al.): the jerks ``U_x, U_y`` over the N samples and the
positions ``F_x, F_y`` of the previewed footsteps that support at least one sample of the
horizon (usually two with a 1.6 s horizon and 0.8 s steps). The solver sees them through an
exact change of variables, ordered ``[E_x, F_x, E_y, F_y]`` (see "Conditioning"). Cost::

    alpha/2 sum w_j |v_j - v_ref_j|^2 + beta/2 sum w_j |z_j - r_j|^2 + gamma/2 sum w_j |u_j|^2

with ``v_j`` the COM velocity, ``z_j`` the ZMP and ``r_j`` the centre of the sole supporting
sample ``j`` (a decision variable for a previewed footstep), ``w_j = d_j / T`` the sample's
interval over the sampling period (1 on the uniform grid of the original).
Constraints, all linear because every yaw is fixed before the QP:

- ZMP at each sample inside the supporting sole, shrunk by ``zmp_margin``, rotated by that
  foot's yaw. Which sole supports a sample follows from the step timeline: in single support
  the stance foot; at a lift-off or touchdown instant the foot in contact on both sides; in
  the *current* double support (both feet known) the convex hull of both soles; in a
  *previewed* double support, where the hull would depend on the decision variables, the
  sole of the foot that is about to support (the landed footstep), a conservative linear
  approximation (a subset of the hull). With the defaults (0.1 s double support, 0.1 s
  samples) a double support holds no sample inside it, only its two ends.
- Optional (``double_support = "transfer"``, a deviation, off by default): a sample inside a
  previewed double support, a share ``s = tau / T_ds`` of the way through it, is held by
  the sole *interpolated* between the sole the ZMP leaves (share ``1 - s``) and the one it
  moves to (share ``s``): the points ``(1 - s)(p_a + R_a u) + s (p_b + R_b u)`` for ``u`` in
  the shrunk sole, i.e. ``N M^-1 (z - (1 - s) p_a - s p_b) <= b`` with
  ``M = (1 - s) R_a + s R_b``: linear in both footstep positions and a subset of their hull.
  The ZMP reference there, and in the current double support (where the hull is kept), is
  the interpolated sole centre, from the sole about to lift off (from the middle of both
  soles after standing) to the support sole, so that a double support longer than a
  sample is a gradual transfer instead of a jump to the landed sole at its first sample.
  Measured: on ``pybullet`` with G1 and Herdt's ZMP weight, a 0.2 s double support walked
  paper_a and paper_b with it (``weight_zmp`` 0.1), while the ``landing`` support fell on
  paper_b at 10.3 s; with the ZMP weight the plant suggests (below) the 0.1 s original walks
  both with a lower ZMP error (44 against 64 mm RMS on paper_a), and on mighty a 0.2 s
  double support fell with either support, at any ZMP weight tried (2.4-5.1 s on paper_a;
  3.5 s with ``transfer`` at the suggested weight), hence off.
- Footstep ``i`` relative to footstep ``i-1`` (the first relative to the stance foot) inside
  the allowable stepping region, a convex polygon given for the left foot in the right
  foot's frame and mirrored for the right foot (the robot's by default), rotated by the
  previous foot's yaw.

- Optional (``terminal_constraint = "capture"``, a deviation, off by default): the capture
  point ``x + xd / zeta`` at the last sample inside that sample's support, shrunk by
  ``zmp_margin``, so that every accepted plan ends capturable (0-step) instead of letting
  the COM diverge past the horizon. Measured: it does not change the paper scenarios and
  helps only marginally against pushes (see "Known limitations"), hence off.

Sample grid: the samples lie on the grid ``t_origin + j T`` of the current step (its
start), so that with phase durations that are multiples of ``T`` every support switch falls
on a sample; the first interval is the time to the next grid point, however short (one
cycle at least), the others ``T``. Re-planning every 0.1 s on that grid is the original
scheme; re-planning more often shortens the first interval, so that each problem is the
previous one restricted to its remaining time (the previous plan stays feasible). An
earlier version skipped a grid point closer than 10 ms, merging two intervals under one
jerk: the previous plan was then not representable, and with re-planning every 1 or 2 ms
(one solve in ten inside that window) the COM drifted to the edge of the soles and fell
on ``paper_a``.

Conditioning (an exact reformulation, same optimum): in the jerks the problem is badly
scaled (weights 1 / 1e-6 / 1e-5, a ZMP row's entries spanning 1e-3 to 1 over the horizon)
and OSQP needed ~500 iterations (median, up to 2900) and sometimes reported a feasible
problem as primal infeasible. The solver's variables are instead the COM-ZMP offsets
``e_j = xdd_j / zeta^2`` [m] at the samples and the footstep positions [m]:
``u_j = zeta^2 (e_j - e_{j-1}) / d_j`` with ``e_0`` the current offset (a bidiagonal,
invertible map, :func:`offset_map`), and the objective is scaled so that its Hessian's
largest diagonal entry is ``OBJECTIVE_SCALE`` (1). OSQP then takes ~75 iterations (median,
at most ~225) with the same tolerance. :meth:`HerdtQp.jerks` maps a solution back. The
products that depend on the grid only are cached (:func:`_offset_prediction`).

Step timeline and orientation
-----------------------------
A step is a double support (``double_support_time``; ``start_double_support_time`` for the
first step after standing) followed by a single support (``single_support_time``); the feet
alternate. The first swing foot after standing is the one on the side of the commanded
lateral motion and turn. Footstep yaws are previewed before the QP: footstep ``i`` takes the
previewed body yaw at its touchdown, clamped to the hip-yaw limits, i.e. the robot's
relative-yaw range of the landing foot to its support foot (mirrored for the right foot).
The landing target of the swing foot moves with each solve until ``freeze_time`` before
touchdown, then is frozen (a known position in later QPs). The swing foot follows the
minimum-acceleration law (16) towards it (as :mod:`controllers.com.zmp_stepping`), with a
``h sin^2(pi u)`` vertical profile.

Velocity term (``velocity_tracking``)
-------------------------------------
``instant`` is the original: the COM velocity at each sample. On this robot (zeta = 6.1 1/s
against HRP-2's 3.5, with the same 0.8 s step) it barely walks sideways: the lateral sway
a step needs is itself a velocity error, so the QP prefers the narrowest steps, and the
robot does not reach the paper's goals. ``mean`` (the default) tracks instead the COM's
mean velocity over the ``velocity_window_steps`` steps before each sample (one gait
period, two steps, by default; past positions are measured ones), which the periodic sway
does not affect, against the reference's own mean over the same window (the reference
followed so far, zero while standing, then the previewed one: :func:`window_reference`),
so that starting or turning is not a velocity deficit the COM must make up for; everything
else is unchanged.

Velocity reference from the goal
--------------------------------
Herdt's generator tracks a velocity; here it is derived from the goal configuration by a
saturated proportional law, previewed over the horizon so that the reference decays as
the robot nears the goal:

- body estimate (``body_estimate``): ``stance`` (default), the mid-feet frame the current
  step will leave, ``mid(support, landing target)``; or ``com``, the COM averaged over the
  window, advanced by half the window at its mean velocity, less the sole-centre offset
  (sway-free, but it leaves the stance a centimetre or two from the goal). The yaw is an
  internal trunk yaw that follows the same saturated law each cycle;
- over each sample interval ``d`` the error ``e = p_goal - p`` decays as the unsaturated
  law ``p' = k_p e`` would (``e <- e exp(-k_p d)``), giving the mean velocity of the
  interval, which is then scaled down, keeping its direction, so that its forward, backward
  and lateral components in the previewed body frame stay below ``max_forward_speed``,
  ``max_backward_speed`` and ``max_lateral_speed``; the yaw error likewise with ``k_yaw``
  and ``max_turn_rate``;
- the speed limits follow from the stepping region and the step period: a step may move the
  body by at most the region's forward reach 0.09 m, backward 0.05 m, sideways
  (0.18 - 0.10) / 2 = 0.04 m per step on average, and the yaw range allows
  (25 + 15) deg per two steps; the limits are about 90 % of these per 0.8 s.

Stopping: at the start of a step (both feet down) the robot stands (no stepping in place)
once the stance, the mid-feet frame, is within ``stop_tolerance`` and ``stop_tolerance_yaw``
of the goal and the capture point is inside the support hull shrunk by ``zmp_margin``.
Standing, the QP keeps the ZMP in the hull of both soles, with a zero velocity reference and
the ZMP centred between the soles. It walks again when the goal moves beyond
``start_tolerance`` or ``start_tolerance_yaw``.

Reference between solves: each successful solve restarts the reference from the measured
COM position and velocity, with the acceleration ``zeta^2 (x - z)`` where ``z`` is the ZMP
*now*: the last applied (measured) ZMP, which held over the last cycle and so stands for
its middle, advanced by the planned ZMP change over the half cycle since. (Restarting from
the applied ZMP alone set the ZMP back by half a cycle at every solve: negligible every
0.1 s, but re-planning every cycle it made the ZMP move at half the planned rate and fell on
``paper_a`` at 0.92 s.) Between solves the reference is the LIPM integrated with the
planned jerk, and the commanded ZMP is its value at mid-cycle. A solve that fails (status
not solved, error, non-finite) keeps the previous plan and is counted.

Measured state (``feedback``, :mod:`controllers.com.reference`)
-----------------------------------------------------------------
``measured`` (the default, the original and the behaviour on ``lipm``): every solve restarts
from the measured COM state as above. With any other scheme the stage keeps a
:class:`~controllers.com.reference.ComReference`: its position and velocity are the LIPM
integrated with the commanded ZMP, the acceleration the planned jerk's; every cycle the
measured state is folded in per the scheme (``blend``: pulled towards it by ``blend_gain``;
``reference``: never; ``admittance``: the IK's COM target offset by the ZMP error), and a solve
restarts from that reference, not from the measured state. Its COM (plus any admittance
offset) is the IK's COM target, and the past positions of the ``mean`` velocity term are the
reference's. On a position-servoed robot (``pybullet``, whose suggestion is ``blend``) the
measured COM state is the servos' lag plus contact vibration, and the measured CoP that the
restart acceleration uses jumps between sole corners: restarting from it every solve fell on
``paper_a`` at 0.7 s. Blend gains 0.02 / 0.005 reached 1.9 s / 3.9-5.6 s there (module
"Known limitations"), hence 0.005, the value ``placo-walk`` uses too. On ``pybullet`` the feet
on the ground are commanded where they were put down (:class:`~controllers.base.PlacedFeet`),
swings start from there, and the QP's soles are those poses (identical on ``lipm``).

Disturbances (a tuning of the original's fixed period): besides every ``replan_period``, a
solve runs at once when the measured capture point is farther than ``replan_tolerance``
from the reference's (a push; counted as ``disturbance_solves``). Only with the ``measured``
restart: with a reference scheme a solve starts from the reference, which holds of a push
only what the scheme has folded in, so solving at once adds nothing, while the measured
capture point differs from the reference's by the servo lag and contact noise (on
``pybullet`` 2 mm was exceeded nearly every cycle: a solve every cycle, the footstep target
moving with each, and falls on ``paper_a`` / ``paper_b`` at 3.9 / 5.4 s that the 0.1 s period
alone avoided or postponed, module "Measured state"). With the 0.1 s period
alone a 0.01 m/s lateral push 150 ms into the first double support was answered 50 ms
later, when one jerk per axis remained before lift-off, too little to bring the capture
point back: the robot fell; answered at once it absorbs 0.1 m/s.

ZMP centring on a servoed robot (``weight_zmp``; ``pybullet`` suggests 10 to this stage,
a suggestion qualified ``herdt-mpc.weight_zmp`` because ``preview``'s ``weight_zmp`` is
another weight). With Herdt's ``beta = 1e-6`` against ``alpha = 1`` the velocity term
decides alone: the ZMP sits at the sole margins through every single support and moves
10-15 cm (mighty; 25 cm on G1) within each 0.1 s double support, the measured CoP, which
runs about 8 mm outside the commanded ZMP in single support (the swing leg's momentum),
reaches the sole edge, the stance foot rolls and the robot falls (mighty: paper_a at 6.0 s,
trunk tilted; G1: 4.5 s). Measured on paper_a: 0.01, 0.1 and 1 still fell on mighty
(4.3, 8.5, 8.6 s); 3, 10, 30 and 100 walked it (ZMP error 19, 12, 12, 11 mm RMS), and 3
to 30 walked paper_b on both robots; 10 walks paper_a/b/c on mighty (12, 10, 14 mm) and
G1 (44, 70, 70 mm), and on ``lipm`` still reaches the three goals. The ZMP then stays
near the sole centres and the footsteps are placed under the COM's path, at the price of
a looser velocity tracking (the goals are still reached). None of the other settings
tried on mighty (``liftoff_margin`` 0.01-0.02, 0.15-0.3 s double supports, the other
feedback schemes and blend gains, the capture terminal constraint, slower speed limits,
stiffer servos) made it walk paper_a with Herdt's weight.

Known limitations: the cost (velocity tracking dominant, little sway) puts the capture
point at lift-off within a few millimetres of the viable set's edge on this robot
(``zeta T_ss`` = 4.3 against HRP-2's 2.5): a 0.01 m/s lateral push towards the swing side
50 ms before lift-off topples it even when re-planning every cycle, with or without the
terminal constraint (which rescues 0.005 m/s).

Scaling from HRP-2 (digest: Herdt et al. 2010, jrl-walkgen) to the bundled robot
---------------------------------------------------------------------------------
- Time: the paper runs mighty with HRP-2's step period T = 0.8 s, so the time scale is
  kept: sampling 0.1 s, N = 16 (1.6 s, two steps), 0.7 s single + 0.1 s double support.
- Weights: with times kept and lengths scaled by one factor (COM height 0.26 / 0.814), all
  three terms (velocity, ZMP, jerk) are quadratic in lengths, so their balance is unchanged:
  alpha = 1, beta = 1e-6, gamma = 1e-5 as for HRP-2 (the stage's defaults; ``pybullet``
  suggests beta = 10, see "ZMP centring on a servoed robot").
- Stepping polygon: HRP-2's (-0.28, -0.2) ... (0.28, -0.2) m scaled by 0.26/0.814 = 0.32
  would put the ankles 0.064 m apart laterally, less than mighty's 0.072 m sole width (its
  feet are relatively wider), so the robot's own allowable region is used instead (0.10 to
  0.18 m lateral, -0.05 to 0.09 m forward, see :mod:`robots.mighty`).
- ZMP margin 5 mm (7 % of the sole width; jrl-walkgen keeps a few cm on HRP-2's 0.14 m).
  ``liftoff_margin`` (0 by default; ``pybullet`` suggests 15 mm) raises it for the samples
  held by a single sole while walking: with the tiny centring weight the QP puts the ZMP
  against the margin of the new support sole's outer edge as it transfers, and on
  ``pybullet`` the foot then rolls on that edge as it takes the whole weight (measured CoP
  at the sole corner, then a fall outwards on ``paper_a`` at 3.1 s). The hull of the current
  double support keeps ``zmp_margin``.
- Hip-yaw limits: the robot's relative foot yaw range (-15, +25) deg.
"""

from __future__ import annotations

import bisect
import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from controllers.base import LocomotionStage, PlacedFeet
from controllers.com.reference import ComReference, FeedbackParams
from controllers.geometry import contains, halfplanes, is_convex_ccw, support_polygon
from controllers.mpc.prediction import advance, prediction
from controllers.mpc.qp import QpOutcome, check_solver, make_backend
from controllers.params import ParameterError, param
from controllers.registry import LOCOMOTION_STAGES
from controllers.swing import SwingFoot
from controllers.types import Command, Foot, Observation, Phase, Pose2, mid_pose, wrap_angle
from robots import RobotDescription, Sole


@dataclass(frozen=True)
class HerdtMpcParams(FeedbackParams):
    """Parameters of the ``herdt-mpc`` stage (origin of each default in the module doc).

    The feedback settings (first, :class:`~controllers.com.reference.FeedbackParams`) choose
    the state a solve starts from (module docstring, "Measured state"): ``measured``, the
    original, restarts from the measured COM; the other schemes from the stage's own
    reference, which the measured state enters per the scheme.
    """

    blend_gain: float = param(
        0.005,
        "-",
        "share of the measured-minus-reference error removed per cycle (blend; 0.005 measured on "
        "pybullet, module docstring)",
        ge=0.0,
        le=1.0,
    )
    sampling_period: float = param(0.1, "s", "MPC sampling period T (Herdt: 0.1 s)", gt=0.0)
    horizon: int = param(16, "-", "number N of samples in the horizon (Herdt: 16)", ge=1)
    single_support_time: float = param(0.7, "s", "single-support duration (Herdt: 0.7 s)", gt=0.0)
    double_support_time: float = param(
        0.1, "s", "double-support duration between steps (Herdt: 0.1 s)", gt=0.0
    )
    start_double_support_time: float = param(
        0.3, "s", "double support before the first step after standing", gt=0.0
    )
    weight_velocity: float = param(1.0, "-", "alpha: COM velocity tracking weight (Herdt: 1)", ge=0.0)
    velocity_window_steps: int = param(
        2, "-", "window of the 'mean' velocity and of the body estimate, in steps (2: one gait period)", ge=1
    )
    body_estimate: str = param(
        "stance",
        "-",
        "body position entering the velocity law: 'com' (sway-free COM) or 'stance'",
        choices=("com", "stance"),
    )
    velocity_tracking: str = param(
        "mean",
        "-",
        "velocity term: 'instant' COM velocity at each sample (the original) or its 'mean' over "
        "the last step period",
        choices=("mean", "instant"),
    )
    terminal_constraint: str = param(
        "none",
        "-",
        "'capture': the capture point at the last sample inside its support sole (a deviation, "
        "module docstring); 'none': the original",
        choices=("capture", "none"),
    )
    weight_zmp: float = param(
        1e-6, "-", "beta: ZMP centring weight (Herdt: 1e-6; pybullet suggests 10, module docstring)", gt=0.0
    )
    double_support: str = param(
        "landing",
        "-",
        "ZMP support and reference inside a double support: 'landing', the landed sole in a "
        "previewed one and the support sole's centre (the original); 'transfer', a sole and "
        "centre moving linearly from the sole left to the sole landed on (a deviation, module "
        "docstring)",
        choices=("landing", "transfer"),
    )
    weight_jerk: float = param(1e-5, "-", "gamma: jerk weight (Herdt: 1e-5)", gt=0.0)
    zmp_margin: float = param(0.005, "m", "the ZMP is kept this far inside the soles", ge=0.0)
    liftoff_margin: float = param(
        0.0,
        "m",
        "while walking, the ZMP is kept at least this far inside a single supporting sole, from "
        "lift-off on (0: zmp_margin everywhere; module docstring)",
        ge=0.0,
    )
    step_region: tuple[tuple[float, float], ...] | None = param(
        None,
        "m",
        "footstep polygon: left foot in the right foot's frame, convex, counter-clockwise "
        "(mirrored for the right foot); default: the robot's",
    )
    step_yaw_range: tuple[float, float] | None = param(
        None,
        "deg",
        "hip-yaw limits: left-foot yaw relative to the right foot [min, max]; default: the robot's",
    )
    freeze_time: float = param(0.1, "s", "the landing target is frozen this long before touchdown", ge=0.0)
    replan_period: float = param(
        0.1, "s", "time between QP solves (0.1 s in the original; the cycle for every cycle)", gt=0.0
    )
    replan_tolerance: float = param(
        0.002,
        "m",
        "re-plan at once when the measured capture point is this far from the reference's "
        "(a disturbance), not at the next period",
        gt=0.0,
    )
    solver: str = param(
        "osqp", "-", "QP back-end: a qpsolvers name or casadi-PLUGIN (see controllers.mpc.qp)"
    )
    qp_eps: float = param(1e-5, "-", "OSQP / ProxQP absolute and relative tolerance", gt=0.0)
    qp_max_iter: int = param(4000, "-", "OSQP iteration limit", ge=1)
    position_gain: float = param(2.0, "1/s", "k_p of the velocity law v = k_p (p_goal - p_B)", gt=0.0)
    yaw_gain: float = param(1.5, "1/s", "k_yaw of the turning law w = k_yaw (yaw_goal - yaw_B)", gt=0.0)
    max_forward_speed: float = param(0.10, "m/s", "forward saturation of the reference", gt=0.0)
    max_backward_speed: float = param(0.05, "m/s", "backward saturation of the reference", gt=0.0)
    max_lateral_speed: float = param(0.045, "m/s", "lateral saturation of the reference", gt=0.0)
    max_turn_rate: float = param(20.0, "deg/s", "turning-rate saturation of the reference", gt=0.0)
    stop_tolerance: float = param(0.01, "m", "stand once the stance is this close to the goal", gt=0.0)
    stop_tolerance_yaw: float = param(2.0, "deg", "and within this yaw", gt=0.0)
    start_tolerance: float = param(0.02, "m", "walk again once the goal is this far from the stance", gt=0.0)
    start_tolerance_yaw: float = param(3.0, "deg", "or this far in yaw", gt=0.0)
    swing_height: float | None = param(
        None, "m", "apex h of the swing profile h sin^2(pi u); default: the robot's", ge=0.0
    )

    def __post_init__(self) -> None:
        check_solver(self.solver)
        if not self.freeze_time < self.single_support_time:
            raise ParameterError(
                f"freeze_time = {self.freeze_time} s must be < "
                f"single_support_time = {self.single_support_time} s"
            )
        if self.start_tolerance < self.stop_tolerance:
            raise ParameterError(
                f"start_tolerance = {self.start_tolerance} m must be >= "
                f"stop_tolerance = {self.stop_tolerance} m"
            )
        if self.start_tolerance_yaw < self.stop_tolerance_yaw:
            raise ParameterError(
                f"start_tolerance_yaw = {self.start_tolerance_yaw} deg must be >= "
                f"stop_tolerance_yaw = {self.stop_tolerance_yaw} deg"
            )
        if self.step_yaw_range is not None and not self.step_yaw_range[0] <= 0.0 <= self.step_yaw_range[1]:
            raise ParameterError(f"step_yaw_range = {self.step_yaw_range}: must contain 0 deg")
        if self.step_region is not None and not is_convex_ccw(self.step_region):
            raise ParameterError(
                f"step_region = {self.step_region}: must be a convex polygon, vertices counter-clockwise"
            )


# ---------------------------------------------------------------------------------------
# The QP of one solve


@dataclass(frozen=True)
class FootRef:
    """A sole in the QP: a known pose, or previewed footstep ``index`` (position unknown)."""

    yaw: float  # [rad], fixed before the QP
    pose: Pose2 | None = None  # known pose, or None for a decision variable
    index: int = 0  # footstep number (1 = the current swing's landing) when unknown


@dataclass(frozen=True)
class SampleSupport:
    """What holds the ZMP at one sample: one sole, the hull of two known soles, or a transfer.

    A *transfer* sample (``previous`` set, ``double_support = "transfer"``) lies inside a
    previewed double support: the ZMP is held by the sole interpolated between ``previous``
    (share ``1 - share``) and ``foot`` (share ``share``), the set of the points
    ``(1 - s) (p_prev + R_prev u) + s (p_foot + R_foot u)`` for ``u`` in the shrunk sole, a
    subset of the hull of both soles that is linear in both positions; its centre is the ZMP
    reference (module docstring).
    """

    foot: FootRef  # the sole (or, with a hull, the sole whose centre the ZMP is drawn to)
    hull: tuple[tuple[float, float], ...] | None = None  # world polygon, CCW, when both known
    centre: tuple[float, float] | None = None  # ZMP reference override (standing: mid-soles)
    previous: FootRef | None = None  # a transfer: the sole the ZMP leaves
    share: float = 1.0  # [-] a transfer: how far it has moved from ``previous`` to ``foot``


@dataclass(frozen=True)
class StepPreview:
    """A previewed footstep: its number, landing foot, yaw and the foot it is relative to."""

    index: int
    foot: Foot
    yaw: float
    known: Pose2 | None  # frozen landing pose, or None for a decision variable


@dataclass
class HerdtQp:
    """The matrices of one solve and what is needed to read and check its solution.

    The solver's variables ``y = [E_x, F_x, E_y, F_y]`` are the COM-ZMP offsets
    ``e_j = xdd_j / zeta^2`` at the samples and the footstep positions, all in metres
    (module docstring, "Conditioning"); the jerks are ``U = T_e E + t`` per axis.
    """

    P: np.ndarray
    q: np.ndarray
    G: np.ndarray
    h: np.ndarray
    intervals: tuple[float, ...]  # [s]
    c_x: tuple[float, float, float]
    c_y: tuple[float, float, float]
    supports: tuple[SampleSupport, ...]
    steps: tuple[StepPreview, ...]  # previewed footsteps in order (known ones included)
    variables: tuple[int, ...]  # footstep numbers that are decision variables, in order
    support_pose: Pose2 | None  # stance foot the first footstep is relative to
    v_ref: np.ndarray  # (N, 2) [m/s], the tracked reference (the window mean with 'mean')
    zeta: float
    x0: np.ndarray | None = None  # warm start
    v_preview: np.ndarray | None = None  # (N, 2) [m/s], the previewed reference over the intervals

    @property
    def n_jerk(self) -> int:
        """Number of samples N."""
        return len(self.intervals)

    def jerks(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Jerks along x and y [m/s^3] over the N intervals, from the solver variables ``x``."""
        n, m = self.n_jerk, len(self.variables)
        z2 = self.zeta * self.zeta
        d = np.asarray(self.intervals)
        out = []
        for c, e in ((self.c_x, x[:n]), (self.c_y, x[n + m : 2 * n + m])):
            previous = np.concatenate(([c[2] / z2], e[:-1]))
            out.append(z2 * (e - previous) / d)
        return out[0], out[1]

    def variables_from(self, ux: np.ndarray, uy: np.ndarray, fx: np.ndarray, fy: np.ndarray) -> np.ndarray:
        """Solver variables of jerks ``ux, uy`` and footstep positions ``fx, fy`` (:meth:`jerks` inverted)."""
        z2 = self.zeta * self.zeta
        d = np.asarray(self.intervals)
        ex = self.c_x[2] / z2 + np.cumsum(d * ux) / z2
        ey = self.c_y[2] / z2 + np.cumsum(d * uy) / z2
        return np.concatenate((ex, fx, ey, fy))

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[int, Pose2]]:
        """Jerks along x and y [m/s^3] and every previewed footstep pose by number."""
        n, m = self.n_jerk, len(self.variables)
        ux, uy = self.jerks(x)
        fx, fy = x[n : n + m], x[2 * n + m :]
        poses = {}
        col = {index: i for i, index in enumerate(self.variables)}
        for step in self.steps:
            if step.known is not None:
                poses[step.index] = step.known
            elif step.index in col:
                i = col[step.index]
                poses[step.index] = Pose2(float(fx[i]), float(fy[i]), step.yaw)
        return ux, uy, poses

    def zmp(self, x: np.ndarray) -> np.ndarray:
        """ZMP at the samples, (N, 2) [m]."""
        pr = prediction(self.intervals, self.zeta)
        ux, uy, _ = self.unpack(x)
        return np.column_stack((pr.Pzs @ self.c_x + pr.Pzu @ ux, pr.Pzs @ self.c_y + pr.Pzu @ uy))


def _sole_rows(yaw: float, sole: Sole, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (4, 2) and bounds of the shrunk sole rectangle, in the world orientation."""
    c, s = math.cos(yaw), math.sin(yaw)
    normals = np.array([[c, s], [-c, -s], [-s, c], [s, -c]])
    bounds = np.array(
        [sole.x_max - margin, -(sole.x_min + margin), sole.y_max - margin, -(sole.y_min + margin)]
    )
    return normals, bounds


@lru_cache(maxsize=256)
def offset_map(intervals: tuple[float, ...], zeta: float) -> tuple[np.ndarray, np.ndarray]:
    """Jerks from COM-ZMP offsets: ``U = T E + t xdd_0`` per axis (cached on the grid).

    ``u_j = zeta^2 (e_j - e_{j-1}) / d_j`` with ``e_0 = xdd_0 / zeta^2`` the current offset.

    Returns:
        ``(T, t)``: the (N, N) lower-bidiagonal map and the (N,) column of ``xdd_0``.
    """
    d = np.asarray(intervals)
    z2 = zeta * zeta
    T = np.diag(z2 / d) - np.diag(z2 / d[1:], -1)
    t = np.zeros(len(d))
    t[0] = -1.0 / d[0]
    T.flags.writeable = False
    t.flags.writeable = False
    return T, t


@dataclass(frozen=True)
class _OffsetPrediction:
    """Grid-only products of the offset formulation (cached): ``M U = (M T) E + (M t) xdd_0``."""

    T: np.ndarray  # (N, N) jerks from offsets
    t: np.ndarray  # (N,) jerks from xdd_0
    Zu: np.ndarray  # ZMP rows on E
    zt: np.ndarray  # ZMP column of xdd_0
    Vu: np.ndarray  # instantaneous velocity rows on E
    vt: np.ndarray
    Cu: np.ndarray  # (N,) capture point at the last sample, on E
    ct: float
    Cs: np.ndarray  # (3,) capture point at the last sample, on the initial state
    H_jerk: np.ndarray  # T' W T, W = diag(d / T_s)
    w: np.ndarray  # (N,) sample weights d / T_s


@lru_cache(maxsize=256)
def _offset_prediction(
    intervals: tuple[float, ...], zeta: float, sampling_period: float
) -> _OffsetPrediction:
    """The grid-only products of the offset formulation for ``intervals`` [s] (cached)."""
    pr = prediction(intervals, zeta)
    T, t = offset_map(intervals, zeta)
    w = np.asarray(intervals) / sampling_period
    cu = pr.Ppu[-1] + pr.Pvu[-1] / zeta
    return _OffsetPrediction(
        T=T, t=t, Zu=pr.Pzu @ T, zt=pr.Pzu @ t, Vu=pr.Pvu @ T, vt=pr.Pvu @ t,
        Cu=cu @ T, ct=float(cu @ t), Cs=pr.Pps[-1] + pr.Pvs[-1] / zeta, H_jerk=T.T @ (w[:, None] * T), w=w,
    )  # fmt: skip


OBJECTIVE_SCALE = 1.0
"""Largest diagonal entry of the solver's Hessian after the objective is scaled (module doc)."""


def build_qp(
    *,
    intervals: tuple[float, ...],
    sampling_period: float,
    zeta: float,
    c_x: tuple[float, float, float],
    c_y: tuple[float, float, float],
    supports: tuple[SampleSupport, ...],
    steps: tuple[StepPreview, ...],
    support_pose: Pose2 | None,
    v_ref: np.ndarray,
    sole: Sole,
    sole_centre: tuple[float, float],
    region: tuple[tuple[float, float], ...],
    margin: float,
    weights: tuple[float, float, float],
    sole_margin: float | None = None,
    velocity_map: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    terminal_capture: bool = False,
) -> HerdtQp:
    """Assemble the QP of one solve (see the module docstring for the formulation).

    Args:
        intervals: the N sample intervals [s].
        sampling_period: T [s], the unit of the per-sample weights.
        zeta: LIPM natural frequency [1/s].
        c_x: initial (x, xd, xdd) along x; ``c_y`` along y.
        supports: what holds the ZMP at each sample.
        steps: the previewed footsteps, in order.
        support_pose: the stance foot the first footstep is relative to (None: no step).
        v_ref: (N, 2) velocity reference at the samples [m/s].
        sole: sole rectangle in the foot frame; ``sole_centre`` its centre there.
        region: footstep polygon (left foot in the right foot's frame).
        margin: ZMP margin [m].
        sole_margin: ZMP margin in a single supporting sole (a sample without a hull) [m];
            None: ``margin``.
        weights: (alpha, beta, gamma).
        velocity_map: ``(A, b_x, b_y)`` with the tracked velocity ``V = A U + b`` per axis
            (see :func:`mean_velocity_map`); None tracks the instantaneous velocity.
        terminal_capture: also keep the capture point ``x + xd / zeta`` at the last sample
            inside that sample's support (sole or hull), shrunk by ``margin``.
    """
    alpha, beta, gamma = weights
    n = len(intervals)
    pr = prediction(intervals, zeta)
    op = _offset_prediction(intervals, zeta, sampling_period)
    T, t, w = op.T, op.t, op.w
    used = sorted(
        {f.index for s in supports for f in (s.foot, s.previous) if f is not None and f.pose is None}
    )
    variables = tuple(used)
    m = len(variables)
    col = {index: i for i, index in enumerate(variables)}
    nv = 2 * n + 2 * m
    ox, oy = 0, n + m  # column offsets of E_x and E_y; F_x at n, F_y at 2n + m
    cx, cy = np.asarray(c_x), np.asarray(c_y)

    # in the offsets E: U = T E + t xdd_0, so every map M U + M_s c becomes (M T) E + (M_s c + M t xdd_0)
    Zu = op.Zu
    zs_x = pr.Pzs @ cx + op.zt * cx[2]
    zs_y = pr.Pzs @ cy + op.zt * cy[2]
    if velocity_map is None:
        Vu, At = op.Vu, op.vt
        bvx, bvy = pr.Pvs @ cx, pr.Pvs @ cy
    else:
        Av, bvx, bvy = velocity_map
        Vu, At = Av @ T, Av @ t
    bvx, bvy = bvx + At * cx[2], bvy + At * cy[2]
    jx, jy = t * cx[2], t * cy[2]  # jerk offsets

    # ZMP reference: known part r and selection E of the footstep variables
    yaws = np.array([s.foot.yaw for s in supports])
    cos, sin = np.cos(yaws), np.sin(yaws)
    r = np.zeros((n, 2))
    E = np.zeros((n, m))
    for j, s in enumerate(supports):
        if s.centre is not None:
            r[j] = s.centre
            continue
        shares = ((s.foot, 1.0),) if s.previous is None else ((s.previous, 1.0 - s.share), (s.foot, s.share))
        for foot, share in shares:
            c, sn = math.cos(foot.yaw), math.sin(foot.yaw)
            r[j, 0] += share * (c * sole_centre[0] - sn * sole_centre[1])
            r[j, 1] += share * (sn * sole_centre[0] + c * sole_centre[1])
            if foot.pose is not None:
                r[j, 0] += share * foot.pose.x
                r[j, 1] += share * foot.pose.y
            else:
                E[j, col[foot.index]] += share

    # cost: identical Hessian blocks for x and y
    Wv = w[:, None]
    WZu = Wv * Zu
    H_uu = alpha * Vu.T @ (Wv * Vu) + beta * Zu.T @ WZu + gamma * op.H_jerk
    H_uf = -beta * WZu.T @ E
    H_ff = beta * E.T @ (Wv * E)
    P = np.zeros((nv, nv))
    for o in (ox, oy):  # identical blocks for x and y
        P[o : o + n, o : o + n] = H_uu
        P[o : o + n, o + n : o + n + m] = H_uf
        P[o + n : o + n + m, o : o + n] = H_uf.T
        P[o + n : o + n + m, o + n : o + n + m] = H_ff
    q = np.zeros(nv)
    for axis, off, bv, zs, jo in ((0, ox, bvx, zs_x, jx), (1, oy, bvy, zs_y, jy)):
        wdv = w * (bv - v_ref[:, axis])
        wdz = w * (zs - r[:, axis])
        q[off : off + n] = alpha * Vu.T @ wdv + beta * Zu.T @ wdz + gamma * T.T @ (w * jo)
        q[off + n : off + n + m] = -beta * E.T @ wdz
    scale = OBJECTIVE_SCALE / max(float(np.max(np.diag(P))), 1e-300)
    P *= scale
    q *= scale

    # ZMP constraints, stacked: normals (R, 2), bounds (R,), sample (R,), footstep column (R,)
    normals_list: list[np.ndarray] = []
    bounds_list: list[np.ndarray] = []
    sample: list[int] = []
    foot_col: list[int] = []
    foot_share: list[float] = []
    # a transfer's second footstep variable (the sole it leaves): column and share per row
    foot_col2: list[int] = []
    foot_share2: list[float] = []
    hulls: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    sole_bounds = _sole_rows(0.0, sole, margin if sole_margin is None else sole_margin)[1]
    local_normals, transfer_bounds = _sole_rows(0.0, sole, margin)
    for j, s in enumerate(supports):
        fc2, w1, w2 = -1, 1.0, 0.0
        if s.hull is not None:
            key = id(s.hull)
            if key not in hulls:
                hp = np.array(halfplanes(s.hull))
                hulls[key] = (hp[:, :2], hp[:, 2] - margin)
            normals, bounds = hulls[key]
            fc = -1
        elif s.previous is not None:
            # z = (1 - s) p_prev + s p_foot + M u, M = (1 - s) R_prev + s R_foot, u in the sole:
            # local normals N give N M^-1 (z - (1 - s) p_prev - s p_foot) <= b
            prev, w2, w1 = s.previous, 1.0 - s.share, s.share
            rotation = np.zeros((2, 2))
            for foot, share in ((prev, w2), (s.foot, w1)):
                c, sn = math.cos(foot.yaw), math.sin(foot.yaw)
                rotation += share * np.array([[c, -sn], [sn, c]])
            normals = local_normals @ np.linalg.inv(rotation)
            bounds = transfer_bounds.copy()
            fc = -1
            for foot, share in ((prev, w2), (s.foot, w1)):
                if foot.pose is not None:
                    bounds = bounds + share * (normals @ np.array([foot.pose.x, foot.pose.y]))
                elif foot is prev:
                    fc2 = col[foot.index]
                else:
                    fc = col[foot.index]
        else:
            normals = np.array([[cos[j], sin[j]], [-cos[j], -sin[j]], [-sin[j], cos[j]], [sin[j], -cos[j]]])
            bounds = sole_bounds
            if s.foot.pose is not None:
                bounds = bounds + normals @ np.array([s.foot.pose.x, s.foot.pose.y])
                fc = -1
            else:
                fc = col[s.foot.index]
        normals_list.append(normals)
        bounds_list.append(bounds)
        sample += [j] * len(bounds)
        foot_col += [fc] * len(bounds)
        foot_share += [w1] * len(bounds)
        foot_col2 += [fc2] * len(bounds)
        foot_share2 += [w2] * len(bounds)
    # the terminal capture point: rows of the last sample's support on an extra "sample" n
    point_u, point_x, point_y = Zu, zs_x, zs_y
    if terminal_capture:
        point_u = np.vstack((Zu, op.Cu))
        point_x = np.append(zs_x, op.Cs @ cx + op.ct * cx[2])
        point_y = np.append(zs_y, op.Cs @ cy + op.ct * cy[2])
        count = len(bounds_list[-1])
        normals_list.append(normals_list[-1])
        bounds_list.append(bounds_list[-1])
        sample += [n] * count
        foot_col += foot_col[-count:]
        foot_share += foot_share[-count:]
        foot_col2 += foot_col2[-count:]
        foot_share2 += foot_share2[-count:]
    nrm = np.vstack(normals_list)
    js = np.array(sample)
    G_zmp = np.zeros((len(js), nv))
    G_zmp[:, ox : ox + n] = nrm[:, :1] * point_u[js]
    G_zmp[:, oy : oy + n] = nrm[:, 1:] * point_u[js]
    for cols, shares in ((foot_col, foot_share), (foot_col2, foot_share2)):
        fcs, ws = np.array(cols), np.array(shares)
        rows_f = np.nonzero(fcs >= 0)[0]
        G_zmp[rows_f, n + fcs[rows_f]] -= ws[rows_f] * nrm[rows_f, 0]
        G_zmp[rows_f, 2 * n + m + fcs[rows_f]] -= ws[rows_f] * nrm[rows_f, 1]
    rows = [G_zmp]
    rhs = [np.concatenate(bounds_list) - nrm[:, 0] * point_x[js] - nrm[:, 1] * point_y[js]]

    # footstep constraints, each relative to the previous foot
    hp = np.array(halfplanes(tuple(tuple(v) for v in region)))
    prev_pose, prev_yaw, prev_index = support_pose, None if support_pose is None else support_pose.yaw, 0
    for step in steps:
        if step.index not in col and step.known is None:
            break
        if step.known is None:
            side = step.foot.side
            c, s_ = math.cos(prev_yaw), math.sin(prev_yaw)
            cdx = hp[:, 0] * c - hp[:, 1] * side * s_
            cdy = hp[:, 0] * s_ + hp[:, 1] * side * c
            block_rows = np.zeros((len(hp), nv))
            i = col[step.index]
            block_rows[:, n + i] = cdx
            block_rows[:, 2 * n + m + i] = cdy
            bound = hp[:, 2].copy()
            if prev_pose is not None:
                bound += cdx * prev_pose.x + cdy * prev_pose.y
            else:
                ip = col[prev_index]
                block_rows[:, n + ip] = -cdx
                block_rows[:, 2 * n + m + ip] = -cdy
            rows.append(block_rows)
            rhs.append(bound)
        prev_pose, prev_yaw, prev_index = step.known, step.yaw, step.index
    G = np.vstack(rows)
    h = np.concatenate(rhs)
    return HerdtQp(
        P=P, q=q, G=G, h=h, intervals=intervals, c_x=c_x, c_y=c_y, supports=supports, steps=steps,
        variables=variables, support_pose=support_pose, v_ref=v_ref, zeta=zeta,
    )  # fmt: skip


@lru_cache(maxsize=256)
def _window_backs(
    intervals: tuple[float, ...], window: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where the window before each sample starts: ``(times, t_back, past, i, u)`` (cached).

    ``times`` are 0 and the sample times; ``t_back = t_j - window``; ``past`` marks those
    at or before now; for the others the start lies between the sample times
    ``times[i - 1]`` and ``times[i]`` at fraction ``u``.
    """
    times = np.concatenate(([0.0], np.cumsum(intervals)))
    t_back = times[1:] - window
    past = t_back <= 1e-9
    i = np.clip(np.searchsorted(times, t_back - 1e-9), 1, len(times) - 1)
    u = np.clip((t_back - times[i - 1]) / (times[i] - times[i - 1]), 0.0, 1.0)
    return times, t_back, past, i, u


def mean_velocity_map(
    intervals: tuple[float, ...],
    zeta: float,
    c_x: tuple[float, float, float],
    c_y: tuple[float, float, float],
    window: float,
    past: Any,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The COM's mean velocity over the ``window`` [s] before each sample, ``V = A U + b``.

    Args:
        intervals: the N sample intervals [s].
        zeta: LIPM natural frequency [1/s].
        c_x: initial state along x; ``c_y`` along y.
        window: averaging window, one step period [s].
        past: callable ``past(t) -> (K, 2)``, the COM positions at the times ``t <= 0`` s
            from now (an array).

    Returns:
        ``(A, b_x, b_y)``: the mean velocity at sample j is ``A[j] U + b[j]`` per axis.
    """
    pr = prediction(intervals, zeta)
    n = len(intervals)
    # position rows at t = 0 and at the samples: X(t_i) = rows[i] U + (s[i, 0], s[i, 1])
    rows = np.vstack((np.zeros(n), pr.Ppu))
    s = np.column_stack((np.concatenate(([c_x[0]], pr.Pps @ np.asarray(c_x))),
                         np.concatenate(([c_y[0]], pr.Pps @ np.asarray(c_y)))))  # fmt: skip
    _, t_back, is_past, i, u = _window_backs(intervals, window)
    back_row = (1.0 - u)[:, None] * rows[i - 1] + u[:, None] * rows[i]
    back_s = (1.0 - u)[:, None] * s[i - 1] + u[:, None] * s[i]  # between samples: linear interpolation
    back_row[is_past] = 0.0
    if np.any(is_past):
        back_s[is_past] = past(t_back[is_past])
    A = (pr.Ppu - back_row) / window
    b = (s[1:] - back_s) / window
    return A, b[:, 0], b[:, 1]


def window_reference(intervals: tuple[float, ...], v_ref: np.ndarray, window: float, past: Any) -> np.ndarray:
    """The reference's own mean velocity over the ``window`` [s] before each sample, (N, 2).

    What the ``mean`` term compares the COM's window mean with: the previewed reference
    ahead (constant over each interval) and, before now, the reference the stage followed
    (zero while standing), so that a start or a turn of the reference is not a velocity
    error the COM would have to make up for (module docstring).

    Args:
        intervals: the N sample intervals [s].
        v_ref: (N, 2) previewed reference over the intervals [m/s].
        window: averaging window [s].
        past: callable ``past(t) -> (K, 2)``, the reference displacement from each ``t <= 0``
            s to now [m] (an array).
    """
    ahead = np.vstack(
        (np.zeros(2), np.cumsum(v_ref * np.asarray(intervals)[:, None], axis=0))
    )  # R(t_i) - R(0)
    _, t_back, is_past, i, u = _window_backs(intervals, window)
    back = (1.0 - u)[:, None] * ahead[i - 1] + u[:, None] * ahead[i]  # R linear within an interval
    if np.any(is_past):
        back[is_past] = -past(t_back[is_past])
    return (ahead[1:] - back) / window


# ---------------------------------------------------------------------------------------
# Velocity and yaw references


def saturate_body(
    vx: float, vy: float, yaw: float, fwd: float, back: float, lat: float
) -> tuple[float, float]:
    """Scale (vx, vy) down, keeping its direction, to the speed limits of the body frame ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    f, l = c * vx + s * vy, -s * vx + c * vy
    scale = 1.0
    limit = fwd if f > 0.0 else back
    if abs(f) > limit:
        scale = limit / abs(f)
    if abs(l) > lat:
        scale = min(scale, lat / abs(l))
    return vx * scale, vy * scale


@dataclass(frozen=True)
class Reference:
    """The previewed body path: velocity at each sample interval and yaw at each sample."""

    v: np.ndarray  # (N, 2) [m/s]
    yaw: np.ndarray  # (N + 1,) [rad], at t0 and the N samples
    times: np.ndarray  # (N + 1,) [s] from t0


def preview_reference(body: Pose2, goal: Pose2, intervals: tuple[float, ...], p: HerdtMpcParams) -> Reference:
    """The saturated goal law previewed over the sample intervals (module docstring)."""
    n = len(intervals)
    v = np.zeros((n, 2))
    yaws = np.zeros(n + 1)
    times = np.zeros(n + 1)
    x, y, yaw = body.x, body.y, body.yaw
    yaws[0] = yaw
    goal_yaw = yaw + wrap_angle(goal.yaw - yaw)
    w_max = math.radians(p.max_turn_rate)
    t = 0.0
    for j, d in enumerate(intervals):
        decay = 1.0 - math.exp(-p.position_gain * d)
        vx, vy = (goal.x - x) * decay / d, (goal.y - y) * decay / d
        vx, vy = saturate_body(vx, vy, yaw, p.max_forward_speed, p.max_backward_speed, p.max_lateral_speed)
        w = (goal_yaw - yaw) * (1.0 - math.exp(-p.yaw_gain * d)) / d
        w = max(-w_max, min(w_max, w))
        x, y, yaw = x + vx * d, y + vy * d, yaw + w * d
        t += d
        v[j] = (vx, vy)
        yaws[j + 1] = yaw
        times[j + 1] = t
    return Reference(v, yaws, times)


# ---------------------------------------------------------------------------------------
# The stage


@dataclass
class _Plan:
    """A solved plan: jerks on absolute cycle boundaries and the footsteps by number."""

    boundaries: list[int]  # absolute cycle index of each sample
    ux: np.ndarray
    uy: np.ndarray
    footsteps: dict[int, Pose2]  # absolute footstep number -> pose
    x: np.ndarray  # the QP solution (solver variables)
    variables: tuple[int, ...]  # absolute footstep numbers of the variables
    n: int
    v_ref: np.ndarray  # (N, 2) previewed reference velocity over the intervals [m/s]

    def reference_velocity(self, k: int) -> tuple[float, float]:
        """Previewed reference velocity over cycle ``k`` (0 after the horizon)."""
        j = bisect.bisect_right(self.boundaries, k)
        if j >= len(self.boundaries):
            return 0.0, 0.0
        return float(self.v_ref[j, 0]), float(self.v_ref[j, 1])

    def jerk(self, k: int) -> tuple[float, float]:
        """Planned jerk over cycle ``k`` (0 after the horizon)."""
        j = bisect.bisect_right(self.boundaries, k)
        if j >= len(self.boundaries):
            return 0.0, 0.0
        return float(self.ux[j]), float(self.uy[j])


@dataclass
class _Stats:
    solves: int = 0
    failures: int = 0
    failure_statuses: dict[str, int] = field(default_factory=dict)
    failure_log: list[dict[str, Any]] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    solve_us: list[float] = field(default_factory=list)
    touchdowns: int = 0
    stops: int = 0
    starts: int = 0
    frozen_targets: int = 0
    disturbance_solves: int = 0


class _History:
    """The last ``size`` measured COM positions (one per cycle), with their running sum."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._xy = np.zeros((size, 2))
        self._i = 0  # index of the newest entry
        self._sum = [0.0, 0.0]  # Python floats: a cheap update every cycle

    def fill(self, xy: tuple[float, float]) -> None:
        """Reset to a robot that stood still at ``xy``."""
        self._xy[:] = xy
        self._sum = [float(v) for v in self._xy.sum(axis=0)]
        self._i = 0

    def append(self, xy: tuple[float, float]) -> None:
        """Record this cycle's position, dropping the oldest."""
        self._i = i = (self._i + 1) % self.size
        row = self._xy[i]
        x, y = float(xy[0]), float(xy[1])
        self._sum[0] += x - float(row[0])
        self._sum[1] += y - float(row[1])
        row[0] = x
        row[1] = y

    def back(self, cycles: int) -> tuple[float, float]:
        """Position ``cycles`` cycles ago (the oldest kept beyond the window)."""
        row = self._xy[(self._i - min(cycles, self.size - 1)) % self.size]
        return float(row[0]), float(row[1])

    def back_many(self, cycles: np.ndarray) -> np.ndarray:
        """Positions (K, 2) ``cycles[i]`` cycles ago (the oldest kept beyond the window)."""
        return self._xy[(self._i - np.minimum(cycles, self.size - 1)) % self.size]

    def mean(self) -> tuple[float, float]:
        """Mean position over the window."""
        return float(self._sum[0] / self.size), float(self._sum[1] / self.size)


class _Ring:
    """The last ``size`` points (one per cycle), no running sum: a cheap append."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._xy = np.zeros((size, 2))
        self._i = 0  # index of the newest entry

    def append(self, x: float, y: float) -> None:
        """Record this cycle's point, dropping the oldest."""
        self._i = i = (self._i + 1) % self.size
        row = self._xy[i]
        row[0] = x
        row[1] = y

    def back_many(self, cycles: np.ndarray) -> np.ndarray:
        """Points (K, 2) ``cycles[i]`` cycles ago (the oldest kept beyond the window)."""
        return self._xy[(self._i - np.minimum(cycles, self.size - 1)) % self.size]


WALK, STAND = "walk", "stand"


@LOCOMOTION_STAGES.register("herdt-mpc")
class HerdtMpc(LocomotionStage):
    """Herdt et al. 2010 MPC: jerk LIPM, previewed footsteps as variables, velocity from the goal."""

    Params = HerdtMpcParams
    summary = "Herdt et al. 2010 MPC with automatic footstep placement (QP per solve, qpsolvers/CasADi)"

    def __init__(self, params: HerdtMpcParams, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        p = params
        self.zeta = robot.zeta
        self.sole = robot.sole
        self.sole_centre = (
            0.5 * (robot.sole.x_min + robot.sole.x_max),
            0.5 * (robot.sole.y_min + robot.sole.y_max),
        )
        self.region = p.step_region if p.step_region is not None else robot.step_region
        self.yaw_range = (
            tuple(math.radians(a) for a in p.step_yaw_range)
            if p.step_yaw_range is not None
            else robot.step_yaw_range
        )
        self.swing_height = robot.swing_height if p.swing_height is None else p.swing_height
        cycles = {}
        for name in (
            "sampling_period", "single_support_time", "double_support_time", "start_double_support_time",
            "replan_period",
        ):  # fmt: skip
            value = getattr(p, name)
            count = int(round(value / dt))
            if count < 1:
                raise ParameterError(
                    f"locomotion.{name} = {value} s: must be at least one control cycle (plant.dt = {dt} s)"
                )
            cycles[name] = count
        self.k_T = cycles["sampling_period"]
        self.k_ss = cycles["single_support_time"]
        self.k_ds = cycles["double_support_time"]
        self.k_start = cycles["start_double_support_time"]
        self.k_replan = cycles["replan_period"]
        self.k_freeze = int(round(p.freeze_time / dt))
        self.backend = make_backend(p.solver, p.qp_eps, p.qp_max_iter)
        self.sub_timings_ns = {"qp": 0, "qp_build": 0}
        self._reset_state()

    # -- bookkeeping -------------------------------------------------------------------

    def _reset_state(self) -> None:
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
        # the COM reference the measured state enters (None: 'measured', restart at each solve)
        self.reference = (
            None
            if self.params.feedback == "measured"
            else ComReference.from_params(self.params, self.zeta, self.dt)
        )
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
        if self.reference is not None:
            self.reference.reset(obs)
        self._cx, self._cy = self._measured_state(obs)
        self._history.fill(obs.p_world_com[:2])
        self._trunk_yaw = obs.T_world_body.yaw

    def _past_reference(self, t: np.ndarray) -> np.ndarray:
        """Reference displacements (K, 2) from each ``t <= 0`` s ago to now [m] (zero while standing)."""
        cycles = np.rint(-t / self.dt).astype(int)
        return np.asarray(self._ref_path) - self._ref_history.back_many(cycles)

    def _past(self, t: np.ndarray) -> np.ndarray:
        """Measured COM positions (K, 2) at each ``t <= 0`` s from now (the oldest kept before that)."""
        return self._history.back_many(np.rint(-t / self.dt).astype(int))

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
        if self.reference is not None:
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

    def _init_reference(self, obs: Observation) -> None:
        self._cx, self._cy = self._restart_state(obs)

    def _fold_in_measured(self, obs: Observation) -> None:
        """Fold the measured state into the reference, per the feedback scheme (every cycle)."""
        ref = self.reference
        if ref is None:
            return
        ref.update(obs)
        self._cx = (ref.x, ref.vx, self._cx[2])
        self._cy = (ref.y, ref.vy, self._cy[2])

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
            if self._mode == WALK and self._target is not None:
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

    def _advance_trunk_yaw(self, obs: Observation, goal: Pose2) -> None:
        """The trunk yaw follows the turning law while walking, the stance while standing."""
        if self._mode == STAND:
            self._trunk_yaw = obs.T_world_body.yaw
            return
        p = self.params
        w = p.yaw_gain * wrap_angle(goal.yaw - self._trunk_yaw)
        w_max = math.radians(p.max_turn_rate)
        self._trunk_yaw += max(-w_max, min(w_max, w)) * self.dt

    def _step_cycles(self, i: int) -> tuple[int, int]:
        """(double-support, whole) length in cycles of step ``i`` from the current one."""
        ds = self._ds_cycles if i == 0 else self.k_ds
        return ds, ds + self.k_ss

    @property
    def _touchdown_cycle(self) -> int:
        return self._origin + self._ds_cycles + self.k_ss

    # -- modes -------------------------------------------------------------------------

    def _stance_error(self, obs: Observation, goal: Pose2) -> tuple[float, float]:
        return obs.T_world_body.distance(goal)

    def _choose_first_swing(self, obs: Observation, goal: Pose2) -> Foot:
        body = self.body_estimate(obs)
        lx, ly = body.inverse_apply(goal.x, goal.y)
        p = self.params
        lateral = max(-1.0, min(1.0, p.position_gain * ly / p.max_lateral_speed))
        turn = max(
            -1.0, min(1.0, p.yaw_gain * wrap_angle(goal.yaw - body.yaw) / math.radians(p.max_turn_rate))
        )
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
        if err_m > self.params.stop_tolerance or err_yaw > math.radians(self.params.stop_tolerance_yaw):
            return False
        x, y, _ = obs.p_world_com
        vx, vy, _ = obs.v_world_com
        hull = support_polygon(self.placed.left, self.placed.right, self.sole)
        return contains(hull, x + vx / self.zeta, y + vy / self.zeta, self.params.zmp_margin)

    # -- the QP of one solve -------------------------------------------------------------

    def _grid(self, k: int) -> list[int]:
        """Absolute cycle indices of the N samples after cycle ``k``."""
        rel = k - self._origin
        first = (rel // self.k_T + 1) * self.k_T
        return [self._origin + first + j * self.k_T for j in range(self.params.horizon)]

    def _foot_yaws(self, ref: Reference, grid: list[int], k: int) -> list[StepPreview]:
        """Previewed footsteps landing within the horizon, with their yaws (before the QP)."""
        lo, hi = self.yaw_range
        steps: list[StepPreview] = []
        prev_yaw = self._support_pose.yaw
        foot = self._swing
        origin = self._origin
        i = 0
        end = grid[-1]
        number = self._stats.touchdowns + 1
        while True:
            _, length = self._step_cycles(i)
            touchdown = origin + length
            if touchdown >= end:
                break
            t = (touchdown - k) * self.dt
            yaw_ref = float(np.interp(t, ref.times, ref.yaw))
            rel = wrap_angle(yaw_ref - prev_yaw) * foot.side
            rel = min(max(rel, lo), hi)
            yaw = prev_yaw + foot.side * rel
            known = None
            if i == 0 and self._frozen and self._target is not None:
                known = self._target
                yaw = known.yaw
            steps.append(StepPreview(number + i, foot, yaw, known))
            prev_yaw = yaw
            foot = foot.other
            origin = touchdown
            i += 1
        return steps

    def _supports(self, grid: list[int], steps: list[StepPreview], obs: Observation) -> list[SampleSupport]:
        """What holds the ZMP at each walking sample (module docstring)."""
        supports = []
        starts = [self._origin]
        ds_list = []
        for i in range(len(steps) + 1):
            ds, length = self._step_cycles(i)
            ds_list.append(ds)
            starts.append(starts[-1] + length)
        support_ref = FootRef(self._support_pose.yaw, pose=self._support_pose)
        refs = [support_ref]
        for step in steps:
            refs.append(FootRef(step.yaw, pose=step.known, index=step.index))
        transfer = self.params.double_support == "transfer"
        hull_now = None
        for s in grid:
            i = bisect.bisect_right(starts, s) - 1
            i = min(i, len(refs) - 1)
            tau = s - starts[i]
            if tau == 0 and i >= 1:
                supports.append(SampleSupport(refs[i - 1]))
            elif tau < ds_list[i] and i == 0:
                if hull_now is None:
                    hull_now = support_polygon(self._support_pose, self.placed[self._swing], self.sole)
                centre = self._transfer_centre(tau / ds_list[0]) if transfer else None
                supports.append(SampleSupport(refs[0], hull=hull_now, centre=centre))
            elif transfer and tau < ds_list[i]:
                supports.append(SampleSupport(refs[i], previous=refs[i - 1], share=tau / ds_list[i]))
            else:
                supports.append(SampleSupport(refs[i]))
        return supports

    def _transfer_centre(self, share: float) -> tuple[float, float]:
        """ZMP reference in the current double support, ``share`` [-] of the way to the support sole.

        It leaves the centre of the sole about to lift off, or, in the first double support
        after standing, the middle of both soles, where the standing ZMP was.
        """
        end = self.sole_centre_world(self._support_pose)
        start = self.sole_centre_world(self.placed[self._swing])
        if self._from_standing:
            start = (0.5 * (start[0] + end[0]), 0.5 * (start[1] + end[1]))
        return start[0] + share * (end[0] - start[0]), start[1] + share * (end[1] - start[1])

    def _build(self, obs: Observation, goal: Pose2, k: int) -> tuple[HerdtQp, list[int]]:
        p = self.params
        grid = self._grid(k)
        intervals = tuple((b - a) * self.dt for a, b in zip([k, *grid[:-1]], grid, strict=True))
        body = self.body_estimate(obs)
        c_x, c_y = self._restart_state(obs)
        if self._mode == STAND:
            ref_v = np.zeros((len(grid), 2))
            left, right = self.placed.left, self.placed.right
            hull = support_polygon(left, right, self.sole)
            lc = self.sole_centre_world(left)
            rc = self.sole_centre_world(right)
            centre = (0.5 * (lc[0] + rc[0]), 0.5 * (lc[1] + rc[1]))
            foot = FootRef(left.yaw, pose=left)
            supports = [SampleSupport(foot, hull=hull, centre=centre)] * len(grid)
            steps: list[StepPreview] = []
            support_pose = None
        else:
            ref = preview_reference(body, goal, intervals, p)
            ref_v = ref.v
            steps = self._foot_yaws(ref, grid, k)
            supports = self._supports(grid, steps, obs)
            support_pose = self._support_pose
        velocity_map = None
        tracked_v = ref_v
        if self._mode == WALK and p.velocity_tracking == "mean":
            window = p.velocity_window_steps * (self.k_ds + self.k_ss) * self.dt
            velocity_map = mean_velocity_map(intervals, self.zeta, c_x, c_y, window, self._past)
            tracked_v = window_reference(intervals, ref_v, window, self._past_reference)
        qp = build_qp(
            velocity_map=velocity_map,
            intervals=intervals,
            sampling_period=p.sampling_period,
            zeta=self.zeta,
            c_x=c_x,
            c_y=c_y,
            supports=tuple(supports),
            steps=tuple(steps),
            support_pose=support_pose,
            v_ref=tracked_v,
            sole=self.sole,
            sole_centre=self.sole_centre,
            region=self.region,
            margin=p.zmp_margin,
            sole_margin=max(p.zmp_margin, p.liftoff_margin) if self._mode == WALK else None,
            weights=(p.weight_velocity, p.weight_zmp, p.weight_jerk),
            terminal_capture=p.terminal_constraint == "capture",
        )
        qp.v_preview = ref_v
        qp.x0 = self._warm_start(qp, grid, k)
        return qp, grid

    def problem(self, obs: Observation, goal: Pose2) -> HerdtQp:
        """The QP a solve would build in this state for ``obs`` (the stage is left unchanged)."""
        qp, _ = self._build(obs, goal, self._cycle(obs))
        return qp

    def _warm_start(self, qp: HerdtQp, grid: list[int], k: int) -> np.ndarray | None:
        """The previous plan resampled on the new grid (jerks) and by footstep number."""
        plan = self._plan
        if plan is None:
            return None
        n, m = qp.n_jerk, len(qp.variables)
        ux, uy, fx, fy = np.zeros(n), np.zeros(n), np.zeros(m), np.zeros(m)
        for j, b in enumerate(grid):
            mid = (grid[j - 1] if j else k) + b
            ux[j], uy[j] = plan.jerk(mid // 2)
        for i, number in enumerate(qp.variables):
            pose = plan.footsteps.get(number)
            if pose is None:
                pose = self._support_pose
            fx[i], fy[i] = pose.x, pose.y
        return qp.variables_from(ux, uy, fx, fy)

    def _solve(self, obs: Observation, goal: Pose2, k: int) -> None:
        clock = time.perf_counter_ns
        t0 = clock()
        qp, grid = self._build(obs, goal, k)
        t1 = clock()
        outcome: QpOutcome = self.backend.solve(qp.P, qp.q, qp.G, qp.h, qp.x0)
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
        ux, uy, poses = qp.unpack(outcome.x)
        self._plan = _Plan(
            grid, ux.copy(), uy.copy(), poses, outcome.x, qp.variables, qp.n_jerk, qp.v_preview
        )
        self._init_reference(obs)
        if self._mode == WALK and not self._frozen:
            target = poses.get(self._stats.touchdowns + 1)
            if target is not None:
                self._target = target

    # -- the cycle -----------------------------------------------------------------------

    def step(self, obs: Observation, goal: Pose2) -> Command:
        p = self.params
        k = self._cycle(obs)
        self._fold_in_measured(obs)
        ref = self.reference
        # past COM positions of the 'mean' velocity term: the measured ones, or the
        # reference's when solves start from the reference (one consistent COM path)
        self._history.append(obs.p_world_com[:2] if ref is None else (ref.x, ref.y))
        self._advance_trunk_yaw(obs, goal)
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
            if err_m > p.start_tolerance or err_yaw > math.radians(p.start_tolerance_yaw):
                self._start_walking(obs, goal, k)
        walking = self._mode == WALK
        k_td = self._touchdown_cycle
        if walking and not self._frozen and k_td - k <= self.k_freeze and self._target is not None:
            self._frozen = True
            st.frozen_targets += 1
        due = self._force_solve or self._last_solve is None or k - self._last_solve >= self.k_replan
        if not due and ref is None and self._capture_point_error(obs) > p.replan_tolerance:
            due = True  # a disturbance: re-plan now rather than at the next period
            st.disturbance_solves += 1
        if due:
            self._solve(obs, goal, k)

        # reference: the LIPM integrated with the planned jerk, ZMP at mid-cycle
        h = self.dt
        if walking and self._plan is not None:
            vrx, vry = self._plan.reference_velocity(k)
            self._ref_path = (self._ref_path[0] + vrx * h, self._ref_path[1] + vry * h)
        self._ref_history.append(*self._ref_path)
        jx, jy = self._plan.jerk(k) if self._plan is not None else (0.0, 0.0)
        inv = 1.0 / (self.zeta * self.zeta)
        mx, my = advance(self._cx, jx, 0.5 * h), advance(self._cy, jy, 0.5 * h)
        zmp = (mx[0] - inv * mx[2], my[0] - inv * my[2])
        self._cx, self._cy = advance(self._cx, jx, h), advance(self._cy, jy, h)
        ref = self.reference
        if ref is not None:
            # the reference's position and velocity: the LIPM under the commanded ZMP
            ref.integrate(zmp)
            self._cx = (ref.x, ref.vx, self._cx[2])
            self._cy = (ref.y, ref.vy, self._cy[2])
            p_world_com = ref.com_target()
        else:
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
            p_world_zmp=zmp,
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
