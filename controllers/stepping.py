"""The stepping lifecycle every stepping stage shares: steps, lift-off, the swing foot, touchdown.

A step of foot ``F`` runs ``STAND -> DOUBLE -> SWING -> STAND``:

- ``DOUBLE``: the step is due (:meth:`Stepping.begin`), both feet on the ground; its
  touchdown time is set; a stage may still switch the foot or withdraw the step;
- ``SWING``: the foot has lifted off (:meth:`Stepping.lift_off`) and is latched; it moves
  from where it was put down towards the target along the minimum-acceleration law (16)
  (:class:`~controllers.swing.SwingFoot`), touching down when the time is up;
- touchdown (:meth:`Stepping.land`): the landing pose becomes the foot's placed pose.

**Placed feet.** A stage commands the feet on the ground where they were put down
(:class:`~controllers.base.PlacedFeet`), never at their measured poses: fed back through the
IK, the measured pose of a loaded foot closes a loop through the servos. On ``lipm`` both
are the same.

**Two worlds** (``target_relative``). A footstep stage decides its target from the measured
feet (the measured world); the stage commands it relative to the support foot where it was
put down: at ``T_placed T_measured^-1 T_target`` of the support foot
(:class:`~controllers.com.frames.TwoWorlds`), so that a support foot that slipped does not
offset the landing. :meth:`Stepping.view` gives the footstep stage the stage's capture point
and swing state back in its (measured) world.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

from mypy_extensions import mypyc_attr

from controllers.base import ComStage, PlacedFeet
from controllers.com.frames import TwoWorlds
from controllers.geometry import clip_to_sole, in_sole, project, shrunk_sole, support_polygon
from controllers.lipm import LipmStepper
from controllers.params import param
from controllers.swing import SwingFoot
from controllers.types import Command, ComState, Foot, FootstepPlan, Observation, Phase, Pose2, SteppingView
from robots import RobotDescription

STAND, DOUBLE, SWING = 0, 1, 2


class Stepping:
    """Phase machine, placed feet, swing foot and touchdown bookkeeping of a stepping stage.

    Args:
        robot: the robot description (sole, COM height, swing height).
        dt: control cycle [s].
        swing_height: apex h of the swing foot's ``h sin^2(pi u)`` lift [m].
        target_relative: command the target relative to the support foot's placed pose.
        zmp_margin: the ZMP is saturated into the soles shrunk by this much [m].
    """

    def __init__(
        self,
        robot: RobotDescription,
        dt: float,
        swing_height: float,
        target_relative: bool,
        zmp_margin: float = 0.0,
    ) -> None:
        self.robot = robot
        self.dt = dt
        sole = robot.sole
        self.sole = shrunk_sole(sole, zmp_margin, "locomotion.zmp_margin")
        self.full_sole = sole
        self.sole_centre_local = (
            0.5 * (robot.sole.x_min + robot.sole.x_max),
            0.5 * (robot.sole.y_min + robot.sole.y_max),
        )
        self.target_relative = target_relative
        self.placed = PlacedFeet()
        self.worlds = TwoWorlds(self.placed)
        self.swing_foot = SwingFoot(swing_height, dt)
        self.reset_state()

    def reset_state(self) -> None:
        """Standing, no step, counters at zero."""
        self.mode = STAND
        self.foot: Foot | None = None  # the foot of the step under way (due or in the air)
        self.t_start = 0.0  # when the step became due [s]
        self.t_liftoff = 0.0  # [s]
        self.t_touchdown: float | None = None  # [s]
        self.nominal_liftoff = 0.0  # from when a lift-off counts as waited [s]
        self.urgent = False  # a capture step: it lifts off once the capture point is over the support sole
        self.target: Pose2 | None = None  # the footstep stage's target (measured world)
        self.target_ik: Pose2 | None = None  # the target commanded (the IK's world)
        self.time_left: float | None = None  # time to touchdown at the start of the last cycle [s]
        self.touchdowns = 0
        self.liftoffs_forced = 0
        self.postponed = 0
        self.saturated_cycles = 0

    def reset(self, obs: Observation) -> None:
        """Both feet placed where they are measured, standing."""
        self.reset_state()
        self.placed.reset(obs)
        self.worlds.clear_support()

    # -- geometry ----------------------------------------------------------------------

    def sole_centre(self, pose: Pose2) -> tuple[float, float]:
        """World position of the sole centre of a foot at ``pose``."""
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        cx, cy = self.sole_centre_local
        return pose.x + c * cx - s * cy, pose.y + s * cx + c * cy

    def stance_centre(self) -> tuple[float, float]:
        """Midpoint of the placed soles' centres."""
        lx, ly = self.sole_centre(self.placed.left)
        rx, ry = self.sole_centre(self.placed.right)
        return 0.5 * (lx + rx), 0.5 * (ly + ry)

    @property
    def support(self) -> Foot | None:
        """The support foot of the step under way."""
        return None if self.foot is None else self.foot.other

    def step_foot(self) -> Foot:
        """The foot of the step under way (one is due or in the air)."""
        foot = self.foot
        assert foot is not None, "no step under way"
        return foot

    def touchdown_at(self) -> float:
        """When the step under way lands [s]."""
        t_touchdown = self.t_touchdown
        assert t_touchdown is not None, "no step under way"
        return t_touchdown

    def aimed_target(self) -> Pose2:
        """The target of the step under way, as commanded (the IK's world)."""
        target = self.target_ik
        assert target is not None, "a step without a target"
        return target

    def in_support_sole(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether (x, y) lies ``margin`` inside the support foot's placed sole."""
        return in_sole(self.placed[self.step_foot().other], self.full_sole, x, y, margin)

    def _support_lateral(self, x: float, y: float) -> tuple[float, float, float]:
        """The support foot's placed yaw's cosine and sine, and (x, y)'s lateral coordinate in its frame."""
        support = self.placed[self.step_foot().other]
        c, s = math.cos(support.yaw), math.sin(support.yaw)
        return c, s, -s * (x - support.x) + c * (y - support.y)

    def over_support_sole(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether (x, y) lies across the support foot's placed sole ``margin`` inside its sides
        (anywhere along it): the lateral half of :meth:`in_support_sole`."""
        ly = self._support_lateral(x, y)[2]
        return self.full_sole.y_min + margin <= ly <= self.full_sole.y_max - margin

    def onto_support_centre_line(self, x: float, y: float) -> tuple[float, float]:
        """(x, y) moved sideways (in the support foot's frame) onto its sole's centre line."""
        c, s, ly = self._support_lateral(x, y)
        shift = self.sole_centre_local[1] - ly
        return x - s * shift, y + c * shift

    def saturate(self, x: float, y: float, keep_inside: bool = True) -> tuple[float, float]:
        """The ZMP saturated into the support polygon: the support sole in a swing, else both soles.

        ``keep_inside``: a point inside the sole is returned as it is (else it goes through
        the sole's frame and back, at round-off).
        """
        if self.mode == SWING:
            support = self.placed[self.step_foot().other]
            if keep_inside and in_sole(support, self.sole, x, y):
                zmp = (x, y)
            else:
                zmp = clip_to_sole(support, self.sole, x, y)
        else:
            zmp = project(support_polygon(self.placed.left, self.placed.right, self.sole), x, y)
        if zmp[0] != x or zmp[1] != y:
            self.saturated_cycles += 1
        return zmp

    # -- the phase machine ---------------------------------------------------------------

    def begin(
        self, foot: Foot, t: float, t_touchdown: float, nominal_liftoff: float, urgent: bool = False
    ) -> None:
        """A step of ``foot`` is due from ``t``, landing at ``t_touchdown`` (``urgent``: a capture step)."""
        self.mode = DOUBLE
        self.foot = foot
        self.t_start = t
        self.t_touchdown = t_touchdown
        self.nominal_liftoff = nominal_liftoff
        self.urgent = urgent

    def stand(self) -> None:
        """No step due."""
        self.mode = STAND
        self.foot = None
        self.t_touchdown = None
        self.target = self.target_ik = None
        self.urgent = False

    def aim(self, obs: Observation, target: Pose2) -> None:
        """Aim the step at ``target`` (measured world), commanded relative to the support foot."""
        self.target = target
        if self.target_relative:
            self.target_ik = self.worlds.target_to_commanded(obs, self.step_foot().other, target)
        else:
            self.target_ik = target

    def liftoff_overdue(self, t: float, max_wait: float) -> bool:
        """Whether the step has waited ``max_wait`` [s] past its nominal lift-off."""
        return t - self.nominal_liftoff >= max_wait - 1e-9

    def lift_off(self, t: float, forced: bool = False) -> None:
        """The foot of the step lifts off at ``t`` from where it was put down, and is latched."""
        self.mode = SWING
        self.t_liftoff = t
        self.swing_foot.start(self.placed[self.step_foot()])
        if forced:
            self.liftoffs_forced += 1

    def swing(self, t: float) -> tuple[Pose2, float, bool]:
        """Advance the swing foot over the cycle starting at ``t``: its pose, sole height, touchdown flag."""
        t_touchdown, target = self.touchdown_at(), self.aimed_target()
        progress = (t + self.dt - self.t_liftoff) / (t_touchdown - self.t_liftoff)
        return self.swing_foot.advance(target, t_touchdown - t, progress)

    def land(self, pose: Pose2) -> Foot:
        """Touchdown of the swing foot at ``pose``; returns the foot, now standing."""
        foot = self.step_foot()
        self.placed.put(foot, pose)
        self.worlds.clear_support()
        self.touchdowns += 1
        self.mode = STAND
        self.urgent = False
        self.foot = None
        self.t_touchdown = None
        self.time_left = None
        return foot

    # -- what the stage tells ------------------------------------------------------------

    @property
    def swing_latched(self) -> Foot | None:
        """The foot in the air."""
        return self.foot if self.mode == SWING else None

    def view(
        self, reference: ComState | None, zeta: float, latched: Foot | None, state: bool = True
    ) -> SteppingView:
        """What the footstep stage reads: latched foot, time left, capture point, swing state (measured).

        ``state``: with the capture point and the swing state (else the footstep stage reads neither).
        """
        view = SteppingView(latched, self.time_left)
        if not state:
            return view
        if reference is not None:
            view.capture_point = self.worlds.point_to_measured(reference.capture_point(zeta))
        if self.mode == SWING:
            pose, rates = self.worlds.swing_to_measured(*self.swing_foot.state())
            view.swing_pose, view.swing_rates = pose, rates
        return view

    def command(
        self,
        com: ComState,
        zmp: tuple[float, float],
        swing_pose: tuple[Pose2, float] | None = None,
        touchdown: bool = False,
        swing: Foot | None = None,
        target: Pose2 | None = None,
        time_left: float | None = None,
    ) -> Command:
        """The cycle's command: grounded feet where they were put down, the swing foot at ``swing_pose``."""
        T_left, T_right = self.placed.left, self.placed.right
        z_left = z_right = 0.0
        phase = Phase.DOUBLE
        if swing_pose is not None:
            pose, z = swing_pose
            if self.foot is Foot.LEFT:
                T_left, z_left = pose, z
            else:
                T_right, z_right = pose, z
            phase = Phase.single(self.step_foot().other)
        self.time_left = time_left
        return Command(
            phase=phase,
            p_world_com=(com.x, com.y, self.robot.com_height),
            v_world_com=(com.vx, com.vy, 0.0),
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

    def stats(self) -> dict[str, int]:
        """Counters of the lifecycle."""
        return {
            "touchdowns": self.touchdowns,
            "liftoffs_forced": self.liftoffs_forced,
            "zmp_saturated_cycles": self.saturated_cycles,
        }


@mypyc_attr(allow_interpreted_subclasses=True)  # its subclasses may be interpreted (workbench compile)
@dataclass(frozen=True)
class SteppingParams:
    """Parameters of the stepping lifecycle, for a stepping stage's parameters to inherit."""

    swing_height: float | None = param(
        None, "m", "apex h of the vertical swing profile h sin^2(pi u); default: the robot's", ge=0.0
    )
    liftoff_margin: float = param(
        0.0, "m", "lift-off once the ZMP is this far inside the support sole", ge=0.0
    )
    max_liftoff_wait: float = param(
        1.0,
        "s",
        "lift-off is forced once a step has waited this long past its nominal lift-off (a capture "
        "point the saturated ZMP cannot move any more needs the step)",
        gt=0.0,
    )
    target_relative: bool = param(
        True,
        "-",
        "command the footstep target relative to the support foot where it was put down (a slipped "
        "support foot does not offset the landing)",
    )
    step_time: float = param(0.8, "s", "time from the start of a step to touchdown", gt=0.0)
    zmp_margin: float = param(
        0.0, "m", "the commanded ZMP is saturated into the soles shrunk by this much", ge=0.0
    )


@mypyc_attr(allow_interpreted_subclasses=True)  # its subclasses may be interpreted (workbench compile)
class SteppingComStage(ComStage):
    """A COM stage that steps: the lifecycle here, the stage's law in a few hooks.

    Each cycle :meth:`step` runs: :meth:`schedule` (start, switch, withdraw or re-aim the step
    from the footstep plan), :meth:`law` (the unsaturated ZMP of the current phase), the
    lift-off test in a due step (the ZMP of :meth:`liftoff_zmp` ``liftoff_margin`` inside the
    support sole, or forced after ``max_liftoff_wait``; else :meth:`on_postpone`), the
    saturation into the support polygon, :meth:`integrate` (the COM state after the cycle),
    the swing foot's motion, the command and the touchdown.
    """

    latch_at_start: ClassVar[bool] = False  # the step's foot is latched from its start, not at lift-off
    keep_inside: ClassVar[bool] = True  # a ZMP inside the support sole is kept bit for bit

    def __init__(self, params: Any, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        self.zeta = robot.zeta
        height = robot.swing_height if params.swing_height is None else params.swing_height
        self.stepping = Stepping(robot, dt, height, params.target_relative, params.zmp_margin)
        self._lipm = LipmStepper(robot.zeta, dt)

    def reset(self, obs: Observation) -> None:
        self.stepping.reset(obs)

    def view(self, com: ComState | None, state: bool = True) -> SteppingView:
        s = self.stepping
        latched = (s.foot if s.mode != STAND else None) if self.latch_at_start else s.swing_latched
        return s.view(com, self.zeta, latched, state)

    def stats(self) -> dict[str, Any]:
        return self.stepping.stats()

    # -- hooks -------------------------------------------------------------------------

    def schedule(self, obs: Observation, plan: FootstepPlan, t: float) -> None:
        """Start, switch, withdraw or re-aim the step from ``plan`` (through :attr:`stepping`).

        Default: a step the plan asks for lands ``step_time`` after it became due (the plan's
        own ``step_time`` when it gives one; its nominal lift-off half-way); before lift-off the
        plan may switch feet or withdraw the step; the target follows the plan every cycle.
        """
        s = self.stepping
        urgent = plan.step_time is not None  # a capture step
        T = self.params.step_time if plan.step_time is None else plan.step_time
        if s.mode != SWING:
            if plan.swing is None:
                s.stand()
                return
            if s.mode == STAND or (urgent and not s.urgent):  # it begins now, in place of a step due
                s.begin(plan.swing, t, t + T, t + 0.5 * T, urgent)
            else:
                s.foot = plan.swing
        target = plan.T_world_target if plan.T_world_target is not None else s.target
        assert target is not None, "a step without a target"
        s.aim(obs, target)

    @abstractmethod
    def law(self, obs: Observation, com: ComState, t: float) -> tuple[float, float]:
        """The stage's (unsaturated) ZMP for the cycle starting at ``t``, in the IK's world [m]."""

    def liftoff_zmp(self, obs: Observation, com: ComState, t: float) -> tuple[float, float]:
        """The ZMP the lift-off test reads (default: the law's)."""
        return self.law(obs, com, t)

    def may_lift_off(self, t: float) -> bool:
        """Whether a due step may lift off in this cycle (default: as soon as it is due)."""
        return True

    def on_liftoff(self, t: float) -> None:
        """Called in the cycle of a lift-off, after it (default: a swing lasts half a step at least)."""
        s, half = self.stepping, 0.5 * self.params.step_time
        if s.touchdown_at() - t < half:
            s.t_touchdown = t + half
            s.postponed += 1

    def on_postpone(self, t: float) -> None:  # noqa: B027 - optional hook
        """Called in a cycle whose lift-off test failed."""

    def on_touchdown(self, t: float, foot: Foot) -> None:  # noqa: B027 - optional hook
        """Called after the touchdown of ``foot`` in the cycle starting at ``t``."""

    def integrate(self, com: ComState, z: tuple[float, float], zmp: tuple[float, float]) -> ComState:
        """The COM state after the cycle, the law's ZMP ``z`` saturated into ``zmp``.

        The LIPM under the commanded ZMP (the CoP) minus the planning state's ``zmp_offset``.
        """
        dx, dy = com.zmp_offset
        x, vx = self._lipm.step(com.x, com.vx, zmp[0] - dx if dx else zmp[0])
        y, vy = self._lipm.step(com.y, com.vy, zmp[1] - dy if dy else zmp[1])
        return ComState(x, y, vx, vy)

    # -- the cycle ---------------------------------------------------------------------

    def step(self, obs: Observation, plan: FootstepPlan, com: ComState | None = None) -> Command:
        if com is None:
            com = ComState.measured_from(obs)
        s, p, t = self.stepping, self.params, obs.t
        self.schedule(obs, plan, t)
        z = self.law(obs, com, t)
        if s.mode == DOUBLE and self.may_lift_off(t):
            forced = s.liftoff_overdue(t, p.max_liftoff_wait)
            if s.urgent:  # a capture step: once single support holds the capture point sideways
                xi = com.capture_point(self.zeta)
                ready = s.over_support_sole(xi[0], xi[1], p.liftoff_margin)
            else:
                zl = self.liftoff_zmp(obs, com, t)
                ready = s.in_support_sole(zl[0], zl[1], p.liftoff_margin)
            if forced or ready:
                s.lift_off(t, forced)
                self.on_liftoff(t)
            else:
                self.on_postpone(t)
            z = self.law(obs, com, t)
        zmp = s.saturate(z[0], z[1], self.keep_inside)
        com_next = self.integrate(com, z, zmp)
        swing_pose, touchdown = None, False
        if s.mode == SWING:
            pose, height, touchdown = s.swing(t)
            swing_pose = (pose, height)
        stepping = s.mode != STAND
        command = s.command(
            com_next,
            zmp,
            swing_pose,
            touchdown,
            swing=s.foot if stepping else plan.swing,
            target=s.target if stepping else None,
            time_left=(s.touchdown_at() - t) if stepping else None,
        )
        if touchdown:
            assert swing_pose is not None
            self.on_touchdown(t, s.land(swing_pose[0]))
        return command
