"""The parameters of the ``herdt-mpc`` stage (Herdt et al. 2010, scaled to the robot)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from controllers.geometry import is_convex_ccw
from controllers.mpc.qp import check_solver
from controllers.params import ParameterError, param


@dataclass(frozen=True)
class HerdtMpcParams:
    """Parameters of the ``herdt-mpc`` stage (origin of each default in the module doc)."""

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
        1e-6,
        "-",
        "beta: ZMP centring weight (Herdt: 1e-6; the pybullet-mighty-herdt profile takes 10)",
        gt=0.0,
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
        "daqp", "-", "QP back-end: daqp, a qpsolvers name or casadi-PLUGIN (see controllers.mpc.qp)"
    )
    qp_eps: float = param(1e-5, "-", "OSQP / ProxQP absolute and relative tolerance", gt=0.0)
    qp_max_iter: int = param(4000, "-", "OSQP iteration limit", ge=1)
    position_gain: float = param(2.0, "1/s", "k_p of the velocity law v = k_p (p_goal - p_B)", gt=0.0)
    yaw_gain: float = param(1.5, "1/s", "k_yaw of the turning law w = k_yaw (yaw_goal - yaw_B)", gt=0.0)
    max_forward_speed: float = param(0.10, "m/s", "forward saturation of the reference", gt=0.0)
    max_backward_speed: float = param(0.05, "m/s", "backward saturation of the reference", gt=0.0)
    max_lateral_speed: float = param(0.045, "m/s", "lateral saturation of the reference", gt=0.0)
    max_turn_rate: float = param(20.0, "deg/s", "turning-rate saturation of the reference", gt=0.0)
    standing_centring: bool = param(
        True, "-", "standing, the velocity reference draws the COM to the middle of the soles (position_gain)"
    )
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
                f"start_tolerance_yaw = {math.degrees(self.start_tolerance_yaw):g} deg must be >= "
                f"stop_tolerance_yaw = {math.degrees(self.stop_tolerance_yaw):g} deg"
            )
        if self.step_yaw_range is not None and not self.step_yaw_range[0] <= 0.0 <= self.step_yaw_range[1]:
            degrees = tuple(round(math.degrees(a), 6) for a in self.step_yaw_range)
            raise ParameterError(f"step_yaw_range = {degrees} deg: must contain 0 deg")
        if self.step_region is not None and not is_convex_ccw(self.step_region):
            raise ParameterError(
                f"step_region = {self.step_region}: must be a convex polygon, vertices counter-clockwise"
            )
