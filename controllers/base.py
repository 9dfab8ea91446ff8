"""Stage interfaces: footstep, COM, locomotion and IK stages, each with a few methods.

A *locomotion* stage turns an observation and a goal into a :class:`Command` every cycle.
It is either monolithic (an MPC deciding footsteps and COM together) or a
:class:`ComposedLocomotion` of a discrete *footstep* stage and a continuous *COM* stage,
so that either half can be swapped. An *IK* stage turns a command into joint targets.

Every stage takes its frozen parameter dataclass, the robot description and the control
cycle. A stage that has sub-stages worth timing fills ``sub_timings_ns`` every cycle.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from mypy_extensions import mypyc_attr

from controllers.types import Command, ComState, Foot, FootstepPlan, Observation, Pose2, SteppingView
from robots import RobotDescription


@dataclass(frozen=True)
class NoParams:
    """A stage without parameters."""


@mypyc_attr(allow_interpreted_subclasses=True)  # its subclasses may be interpreted (workbench compile)
class Stage(ABC):  # noqa: B024 - a base with no abstract method of its own
    """Shared base of all stages: parameters, robot, cycle and per-cycle sub-timings."""

    Params: ClassVar[type] = NoParams
    summary: ClassVar[str] = ""  # one line for `workbench list`

    def __init__(self, params: Any, robot: RobotDescription, dt: float) -> None:
        self.params = params
        self.robot = robot
        self.dt = dt
        self.sub_timings_ns: dict[str, int] = {}

    def reset(self, obs: Observation) -> None:  # noqa: B027 - optional hook
        """Prepare for a run starting from ``obs``."""

    def stats(self) -> dict[str, Any]:
        """Figures a run summary should report (counters, solver outcomes)."""
        return {}


class PlacedFeet:
    """Where each foot was last put down: the poses at which a stage commands grounded feet.

    On a position-servoed robot a stage commands the feet on the ground where it put them
    (the IK's own poses), not at their measured poses: fed back through the IK every
    cycle, the measured pose of a loaded foot closes a loop through the servos, and the
    feet creep (``docs/design/ik.md``).
    A swing starts from the placed pose of its foot, and its landing pose becomes the
    foot's placed pose. On a plant that puts the feet exactly where commanded (``lipm``)
    the placed and the measured poses are the same.
    """

    __slots__ = ("_poses",)

    def __init__(self) -> None:
        self._poses: list[Pose2] = [Pose2(0.0, 0.0, 0.0), Pose2(0.0, 0.0, 0.0)]

    def reset(self, obs: Observation) -> None:
        """Both feet placed where they are measured at the start of a run."""
        self._poses = [obs.T_world_left, obs.T_world_right]

    def put(self, foot: Foot, pose: Pose2) -> None:
        """``foot`` was put down at ``pose`` (a touchdown)."""
        self._poses[foot] = pose

    def __getitem__(self, foot: Foot) -> Pose2:
        return self._poses[foot]

    @property
    def left(self) -> Pose2:
        """Placed pose of the left foot."""
        return self._poses[Foot.LEFT]

    @property
    def right(self) -> Pose2:
        """Placed pose of the right foot."""
        return self._poses[Foot.RIGHT]


@mypyc_attr(allow_interpreted_subclasses=True)  # its subclasses may be interpreted (workbench compile)
class FootstepStage(Stage):
    """Discrete stage: which foot steps next, and where."""

    @property
    def reads_com_state(self) -> bool:
        """Whether :meth:`plan` reads the view's capture point and swing-foot state.

        When it does not, the COM stage it is composed with leaves them out of the view
        (they cost a few mappings a cycle). Default: it does.
        """
        return True

    @abstractmethod
    def plan(self, obs: Observation, goal: Pose2, view: SteppingView) -> FootstepPlan:
        """Decide the next footstep.

        Args:
            obs: current observation.
            goal: goal body configuration.
            view: what the COM stage tells of its step (the latched swing foot, the time to
                touchdown, its capture point and swing-foot state), by value.
        """

    def predict(self, T_world_left: Pose2, T_world_right: Pose2) -> FootstepPlan | None:
        """What-if, without side effects: the plan from this stance (both feet down).

        The goal is the one of the last :meth:`plan` call. A COM stage that previews
        (preview control) asks this to look past the next touchdown. None: this stage
        cannot say (the default).
        """
        return None


@mypyc_attr(allow_interpreted_subclasses=True)  # its subclasses may be interpreted (workbench compile)
class ComStage(Stage):
    """Continuous stage: the ZMP and COM reference and the swing-foot motion."""

    # the footstep stage it is composed with (set by ComposedLocomotion), for predict()
    lookahead: FootstepStage | None = None

    @abstractmethod
    def step(self, obs: Observation, plan: FootstepPlan, com: ComState | None = None) -> Command:
        """Command for this cycle, given the footstep plan and the COM state to plan from (None: measured)."""

    @abstractmethod
    def view(self, com: ComState | None, state: bool = True) -> SteppingView:
        """What the footstep stage reads this cycle, before :meth:`step` (``com``: the planning state).

        ``state``: with the capture point and the swing-foot state (else left at their defaults).
        """


@mypyc_attr(allow_interpreted_subclasses=True)  # its subclasses may be interpreted (workbench compile)
class LocomotionStage(Stage):
    """Observation, goal and the stabilizer's COM state in, command out, every cycle."""

    @abstractmethod
    def step(self, obs: Observation, goal: Pose2, com: ComState | None = None) -> Command:
        """Command for this cycle, planned from ``com`` (the IK's world; None: the measured state)."""


class ComposedLocomotion(LocomotionStage):
    """A footstep stage followed by a COM stage, each timed on its own."""

    def __init__(self, footstep: FootstepStage, com: ComStage, name: str = "") -> None:
        super().__init__(None, footstep.robot, footstep.dt)
        self.footstep = footstep
        self.com = com
        com.lookahead = footstep
        self.name = name
        self._view_state = footstep.reads_com_state
        self.sub_timings_ns = {"footstep": 0, "com": 0}

    def reset(self, obs: Observation) -> None:
        self.footstep.reset(obs)
        self.com.reset(obs)

    def step(self, obs: Observation, goal: Pose2, com: ComState | None = None) -> Command:
        if com is None:
            com = ComState.measured_from(obs)
        clock = time.perf_counter_ns
        t0 = clock()
        plan = self.footstep.plan(obs, goal, self.com.view(com, self._view_state))
        t1 = clock()
        command = self.com.step(obs, plan, com)
        t2 = clock()
        timings = self.sub_timings_ns
        timings["footstep"] = t1 - t0
        timings["com"] = t2 - t1
        return command

    def stats(self) -> dict[str, Any]:
        return {**self.footstep.stats(), **self.com.stats()}


@mypyc_attr(allow_interpreted_subclasses=True)  # its subclasses may be interpreted (workbench compile)
class IkStage(Stage):
    """Whole-body inverse kinematics: command in, joint position targets out."""

    produces_joint_targets: ClassVar[bool] = True

    @abstractmethod
    def solve(self, command: Command, obs: Observation) -> np.ndarray | None:
        """Joint position targets [rad] for this cycle."""
