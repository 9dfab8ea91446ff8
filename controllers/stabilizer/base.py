"""The stabilizer stage: one feedback loop on the measured state, shared by every locomotion stage.

A locomotion stage is a pattern generator: from a COM state it decides a desired ZMP, the
COM reference after the cycle, the feet and the phase. The stabilizer closes the loop on
the measured state, with the same code and gains whatever generator runs above it
(BaselineWalkingController's structure; Kajita et al. 2010, Englsberger et al. 2015). Each
cycle it does two things:

1. :meth:`Stabilizer.planning_state`, before the locomotion stage: the COM state to plan
   from. A kind returns the measured state, its own reference (the last command's COM
   state), or a blend of both;
2. :meth:`Stabilizer.step`, after it: the command the IK follows. The command's COM state
   becomes the reference. A kind may then correct the COM target: an admittance offset,
   or DCM tracking. The commanded ZMP is mapped into the measured world, so that the trace
   compares it with the measured CoP.

**The two worlds** (``stance_relative``). The locomotion stage works where the feet were put
down (the IK's world: the grounded feet of its commands). The plant measures the robot in
its own world, where a landed foot sits a few millimetres off its target or has slipped.
The measured COM state and CoP are moved with the stance feet from their measured onto
their commanded poses before a kind reads them (:class:`~controllers.com.frames.TwoWorlds`).
On a plant that puts the feet where commanded (``lipm``) the map is the identity.

**The legs' angular momentum** (``momentum_gain``). The CoP of a multibody robot is the
LIPM ZMP of its COM motion plus ``d = (-dL_y/dt, dL_x/dt) / (m g)``
(:class:`~controllers.stabilizer.momentum.LegMomentum`). With a share of ``d`` compensated, the
planning state carries it (:attr:`~controllers.types.ComState.zmp_offset`), and the contract of
every locomotion stage is that its COM reference moves under its commanded ZMP (the CoP)
minus ``d``: ``x'' = zeta^2 (x - (z - d))``, so that the CoP, not the point-mass ZMP, lands
on the command. A stage may plan with it (``zmp-stepping`` solves its law for the support
centre minus ``d``); one that does not gets a bias that its own feedback corrects.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass

from mypy_extensions import mypyc_attr

from controllers.base import PlacedFeet, Stage
from controllers.com.frames import STANCE_FEET, TwoWorlds
from controllers.params import ParameterError, param
from controllers.stabilizer.damping import FootDamping
from controllers.stabilizer.momentum import LegMomentum
from controllers.types import Command, ComState, Foot, Observation, wrap_angle
from robots import RobotDescription


@mypyc_attr(allow_interpreted_subclasses=True)  # its subclasses may be interpreted (workbench compile)
@dataclass(frozen=True)
class StabilizerParams:
    """Parameters every stabilizer kind has: the two-worlds mapping and the momentum compensation."""

    stance_relative: bool = param(
        True,
        "-",
        "read the measured COM and CoP relative to the stance feet, moved onto where they were put "
        "down (a foot landing off its target does not read as a COM error)",
    )
    momentum_gain: float = param(
        0.0,
        "-",
        "share of the legs' angular-momentum CoP offset -dL/dt/(m g) compensated (0: none; needs the "
        "robot's URDF and measured joint states)",
        ge=0.0,
        le=1.0,
    )
    momentum_filter_time: float = param(0.015, "s", "time constant of the low-pass filter on dL/dt", gt=0.0)
    momentum_limit: float = param(0.03, "m", "bound on each component of the compensated offset", gt=0.0)
    foot_damping_gain: float = param(
        0.0,
        "rad/(s m)",
        "foot damping: sole tilt rate per metre of desired-minus-measured CoP at full weight (0: off; "
        "needs a plant that measures each foot's CoP)",
        ge=0.0,
    )
    foot_damping_time: float = param(0.1, "s", "time constant of a sole's return to flat", gt=0.0)
    foot_tilt_limit: float = param(6.0, "deg", "bound on each sole's roll and pitch", gt=0.0, le=30.0)
    foot_damping_filter_time: float = param(
        0.02, "s", "time constant of the low-pass filter on each foot's CoP error", ge=0.0
    )
    foot_damping_margin: float = param(
        0.01, "m", "each foot's desired CoP is kept this far inside its sole", ge=0.0
    )


@mypyc_attr(allow_interpreted_subclasses=True)  # its subclasses may be interpreted (workbench compile)
class Stabilizer(Stage):
    """Closes the loop on the measured state, the same for every locomotion stage.

    A kind implements :meth:`plan_from` (the state to plan from) and may override
    :meth:`correct` (the COM target and the ZMP the IK's command carries).
    """

    Params = StabilizerParams
    reads_measured: bool = True  # whether the kind reads the measured state

    def __init__(self, params: StabilizerParams, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        self.zeta = robot.zeta
        self._momentum = (
            LegMomentum(robot, dt, params.momentum_filter_time) if params.momentum_gain > 0.0 else None
        )
        self._damping = (
            FootDamping(
                robot,
                dt,
                params.foot_damping_gain,
                params.foot_damping_time,
                params.foot_tilt_limit,
                params.foot_damping_margin,
                params.foot_damping_filter_time,
            )
            if params.foot_damping_gain > 0.0
            else None
        )
        self.placed = PlacedFeet()  # the grounded feet of the last command
        self.worlds = TwoWorlds(self.placed)
        self.reference = ComState(0.0, 0.0, 0.0, 0.0)
        self.offset = (0.0, 0.0)  # momentum CoP offset d of this cycle [m]
        self._swing: Foot | None = None  # the foot in the air during this cycle

    def reset(self, obs: Observation) -> None:
        """Start from the measured state, both feet placed where they are measured."""
        self.placed.reset(obs)
        self._swing = None
        (x, y, _), (vx, vy, _) = obs.p_world_com, obs.v_world_com
        self.reference = ComState(x, y, vx, vy)
        self.offset = (0.0, 0.0)
        if self._momentum is not None:
            self._momentum.reset()
        if self._damping is not None:
            self._damping.reset()

    # -- the measured state ------------------------------------------------------------

    def measured(self, obs: Observation) -> tuple[ComState, tuple[float, float] | None]:
        """The measured COM state and CoP, in the IK's world (``stance_relative``)."""
        if not self.params.stance_relative:
            (x, y, _), (vx, vy, _) = obs.p_world_com, obs.v_world_com
            return ComState(x, y, vx, vy, measured=True), obs.p_world_zmp
        m = self.worlds.measured_state(obs, self._swing)
        (x, y, _), (vx, vy, _) = m.p_world_com, m.v_world_com
        return ComState(x, y, vx, vy, measured=True), m.p_world_zmp

    # -- one cycle ---------------------------------------------------------------------

    def planning_state(self, obs: Observation) -> ComState:
        """The COM state the locomotion stage plans from this cycle (IK's world)."""
        self.worlds.stance_feet = STANCE_FEET[self._swing]
        if self._momentum is not None:
            self._momentum_offset(obs)
        state = self.plan_from(obs)
        if self.offset != (0.0, 0.0):
            state = ComState(state.x, state.y, state.vx, state.vy, state.measured, self.offset)
        return state

    @abstractmethod
    def plan_from(self, obs: Observation) -> ComState:
        """The kind's state to plan from (called once per cycle, first)."""

    def step(self, command: Command, obs: Observation) -> Command:
        """The command the IK follows, from the locomotion stage's ``command``."""
        (x, y, z), (vx, vy, _) = command.p_world_com, command.v_world_com
        self.reference = ComState(x, y, vx, vy)
        target, zmp = self.correct(command, obs)
        self._remember(command)
        # the locomotion stage's command becomes the IK's (changed in place: one object a cycle)
        command.p_world_com = (target[0], target[1], z)
        command.v_world_com = (vx, vy, 0.0)
        command.p_world_zmp = self.worlds.to_measured(obs, zmp) if self.params.stance_relative else zmp
        if self._damping is not None:
            self._damping.update(command, obs)
        return command

    def correct(self, command: Command, obs: Observation) -> tuple[tuple[float, float], tuple[float, float]]:
        """COM target (x, y) [m] and commanded ZMP (IK's world) [m]; default: the reference, as commanded."""
        return (self.reference.x, self.reference.y), command.p_world_zmp

    def _remember(self, command: Command) -> None:
        """Keep the command's grounded feet and its swing foot for the next cycle's mapping."""
        support = command.phase.support
        if support is None or command.touchdown:
            self.placed.put(Foot.LEFT, command.T_world_left)
            self.placed.put(Foot.RIGHT, command.T_world_right)
            self._swing = None
        else:
            self.placed.put(support, command.foot(support))
            self._swing = support.other

    def _momentum_offset(self, obs: Observation) -> None:
        momentum = self._momentum
        if momentum is None:
            return
        if obs.q_joints is None or obs.dq_joints is None:
            raise ParameterError("stabilizer.momentum_gain > 0 needs a plant that measures the joint states")
        momentum.update(obs.q_joints, obs.dq_joints)
        left, right = obs.T_world_left, obs.T_world_right
        ox, oy = momentum.offset(right.yaw + 0.5 * wrap_angle(left.yaw - right.yaw))  # mid_pose's yaw
        k, limit = self.params.momentum_gain, self.params.momentum_limit
        ox, oy = k * ox, k * oy
        self.offset = (
            limit if ox > limit else -limit if ox < -limit else ox,
            limit if oy > limit else -limit if oy < -limit else oy,
        )
