"""ZMP manipulation that restores standing at touchdown (Sugihara 2016; the paper's section 3).

Per horizontal axis, with ``P`` the support sole centre, ``S`` the target footstep's sole
centre, ``xi = x + xd / zeta`` the capture point and ``T`` the time left to touchdown, the
ZMP minimising the integral of ``(x_Z - x_P)^2`` subject to ``xi(t + T) = S`` is eq. (11),
written here in the form that cannot overflow for large ``zeta T``::

    x_Z = P + 2 (xi - P - e (S - P)) / (1 - e^2),   e = exp(-zeta max(T, T_min))

``T_min`` (``min_remaining_time``, at least one control cycle) floors the remaining time,
since the gain grows as ``1 / sinh(zeta T)``. A floor longer than the cycle makes the law
aim at a touchdown later than the real one in the last cycles, which saturates the ZMP and
leaves the capture point short. The ZMP is then saturated into the support polygon: the
hull of both soles in double support, the support sole in single support.

A step runs as follows (the lifecycle is :class:`~controllers.stepping.SteppingComStage`'s).
When the footstep stage asks for a step, its touchdown time is set ``step_time`` ahead. The
law runs in double support until its (unsaturated) ZMP lies ``liftoff_margin`` inside the
support sole; the swing foot then lifts off and is latched. Touchdown is postponed while
the swing foot is still down so that a swing lasts at least ``min_swing_time``. While
postponed, the law's remaining time stays pinned at ``min_swing_time`` and its closed loop
settles where ``z = xi``, i.e. ``xi - P = 2 e (S - P) / (1 + e^2)`` with
``e = exp(-zeta min_swing_time)``: for a long step that ZMP is outside the sole and the foot
would never lift. So while postponed the ZMP is ``xi* + k (xi - xi*)`` with
``xi* = P + e (S - P)``, which settles the capture point on ``xi*``, from where the law's ZMP
is the support centre and the foot lifts off. A capture point that the saturated ZMP cannot
move any more (on the edge of the support polygon) never gets there: the lift-off is forced
after ``max_liftoff_wait``. The swing foot follows the minimum-acceleration law (16)
(:class:`~controllers.swing.SwingFoot`). With no step due, a capture-point regulator
``x_Z = x_d + k (xi - x_d)`` holds the COM over the centre of the feet (for ``k = 2`` it is
the ``T -> infinity`` limit of (11) and Sugihara's best regulator with ``q1 = q2 = 1``).

The COM state the law reads is the stabilizer's (:mod:`controllers.stabilizer`): the measured
one in the paper's closed loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controllers.params import ParameterError, param
from controllers.registry import COM_STAGES
from controllers.stepping import DOUBLE, STAND, SteppingComStage, SteppingParams
from controllers.swing import SwingFoot, min_acceleration_step  # noqa: F401 - re-exported
from controllers.types import ComState, Foot, FootstepPlan, Observation
from robots import RobotDescription


@dataclass(frozen=True)
class ZmpSteppingParams(SteppingParams):
    """Parameters of the ZMP-stepping COM stage (the lifecycle's are inherited)."""

    min_remaining_time: float = param(
        0.001, "s", "floor on the remaining time T in the ZMP law (11) (at least one cycle)", gt=0.0
    )
    min_swing_time: float = param(
        0.3, "s", "touchdown is postponed while the foot is down so a swing lasts this long", gt=0.0
    )
    standing_gain: float = param(
        2.0, "-", "gain k of the standing regulator x_Z = x_d + k (xi - x_d)", gt=1.0
    )
    capture_shift_gain: float = param(
        5.0,
        "-",
        "a capture step before lift-off: gain k of x_Z = x_d + k (xi - x_d) with x_d the capture "
        "point moved sideways onto the support sole's centre line",
        gt=1.0,
    )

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


class ZmpStepping(SteppingComStage):
    """The paper's continuous controller: closed-form ZMP law (11) and swing law (16)."""

    Params = ZmpSteppingParams
    summary = "closed-form ZMP law (11) placing the capture point on the target at touchdown"
    keep_inside = False  # as recorded traces have it

    def __init__(self, params: ZmpSteppingParams, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        self._floor = max(params.min_remaining_time, dt)
        self._pinned = math.exp(-self.zeta * params.min_swing_time)

    def stats(self) -> dict:
        return {**super().stats(), "touchdowns_postponed": self.stepping.postponed}

    def sole_centre(self, pose) -> tuple[float, float]:
        """World position of the sole centre of a foot at ``pose``."""
        return self.stepping.sole_centre(pose)

    # -- the law -----------------------------------------------------------------------

    def schedule(self, obs: Observation, plan: FootstepPlan, t: float) -> None:
        s, p = self.stepping, self.params
        if s.mode == STAND or s.mode == DOUBLE:
            if plan.swing is None:
                s.stand()
                return
            urgent = plan.step_time is not None  # a capture step (FootstepPlan.step_time)
            if s.mode == STAND or (urgent and not s.urgent):  # it begins now, in place of a step due
                T = p.step_time if plan.step_time is None else plan.step_time
                s.begin(plan.swing, t, t + T, t + T - p.min_swing_time, urgent)
            else:
                s.foot = plan.swing  # the plan may switch feet before lift-off
        target = plan.T_world_target if plan.T_world_target is not None else s.target
        assert target is not None, "a step without a target"
        s.aim(obs, target)

    def _law11(self, com: ComState, t: float) -> tuple[float, float]:
        s = self.stepping
        dx, dy = com.zmp_offset
        xi_x, xi_y = com.capture_point(self.zeta)
        px, py = s.sole_centre(s.placed[s.step_foot().other])
        sx, sy = s.sole_centre(s.aimed_target())
        remaining = max(s.touchdown_at() - t, self._floor)
        # the law for the reference, driven by the CoP minus d: support centre P - d, the CoP
        # the law's ZMP plus d
        return (
            zmp_law(xi_x, px - dx, sx, self.zeta, remaining) + dx,
            zmp_law(xi_y, py - dy, sy, self.zeta, remaining) + dy,
        )

    def liftoff_zmp(self, obs: Observation, com: ComState, t: float) -> tuple[float, float]:
        return self._law11(com, t)

    def law(self, obs: Observation, com: ComState, t: float) -> tuple[float, float]:
        s, k = self.stepping, self.params.standing_gain
        dx, dy = com.zmp_offset
        if s.mode == STAND:
            # no step due: capture-point regulator towards the centre of the feet
            xi_x, xi_y = com.capture_point(self.zeta)
            mx, my = s.stance_centre()
            mx, my = mx - dx, my - dy
            return mx + k * (xi_x - mx) + dx, my + k * (xi_y - my) + dy
        if s.mode == DOUBLE and s.urgent:
            # a capture step (FootstepPlan.step_time) before lift-off: carry the capture point
            # sideways over the support sole, fast, for the single support to hold it
            xi_x, xi_y = com.capture_point(self.zeta)
            mx, my = s.onto_support_centre_line(xi_x, xi_y)
            k = self.params.capture_shift_gain
            return mx + k * (xi_x - mx), my + k * (xi_y - my)
        if s.mode == DOUBLE and s.touchdown_at() - t <= self.params.min_swing_time + 1e-9:
            # postponed: pinned at min_swing_time, the law has its fixed point where z = xi,
            # outside the lift-off zone for long steps; regulate xi to xi* = P + e (S - P)
            # instead, from where the law's ZMP is P (lift-off)
            xi_x, xi_y = com.capture_point(self.zeta)
            px, py = s.sole_centre(s.placed[s.step_foot().other])
            px, py = px - dx, py - dy
            sx, sy = s.sole_centre(s.aimed_target())
            e = self._pinned
            tx, ty = px + e * (sx - px), py + e * (sy - py)
            return tx + k * (xi_x - tx) + dx, ty + k * (xi_y - ty) + dy
        return self._law11(com, t)

    def _keep_min_swing(self, t: float) -> None:
        s = self.stepping
        if s.touchdown_at() - t < self.params.min_swing_time:
            s.t_touchdown = t + self.params.min_swing_time
            s.postponed += 1

    def on_liftoff(self, t: float) -> None:
        self._keep_min_swing(t)

    def on_postpone(self, t: float) -> None:
        self._keep_min_swing(t)

    def on_touchdown(self, t: float, foot: Foot) -> None:
        return None


# registered after their definitions, not by a class decorator: a decorated class is not a native
# class when this module is compiled (workbench compile)
COM_STAGES.register("zmp-stepping")(ZmpStepping)
