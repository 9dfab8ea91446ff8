"""The plant interface: a simulator that takes commands and returns observations."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from mypy_extensions import mypyc_attr

from controllers.registry import Registry
from controllers.types import Command, Observation, Pose2
from robots import RobotDescription

PLANTS: Registry = Registry("plant")


@dataclass(frozen=True)
class FallStatus:
    """Whether and why the robot fell."""

    fell: bool = False
    time: float | None = None  # [s]
    reason: str = ""


@mypyc_attr(allow_interpreted_subclasses=True)  # its subclasses may be interpreted (workbench compile)
class Plant(ABC):
    """A simulated biped, advanced one control cycle at a time.

    Subclasses implement :meth:`reset`, :meth:`step` and :meth:`push`; the base keeps the
    fall status, which :meth:`step` sets through :meth:`_fall` the first time it happens.
    """

    Params: ClassVar[type]
    summary: ClassVar[str] = ""
    takes_joint_targets: ClassVar[bool] = False  # whether step() needs IK output
    default_ik: ClassVar[str] = "none"
    records_poses: ClassVar[bool] = False  # whether it fills keyframes (snapshots, animations)

    def __init__(self, params: Any, robot: RobotDescription, dt: float) -> None:
        self.params = params
        self.robot = robot
        self.dt = dt
        self.fall = FallStatus()
        self.sub_timings_ns: dict[str, int] = {}  # e.g. "physics", filled every step
        # (t, base position, base orientation (x, y, z, w), joint positions) now and then,
        # for snapshots; plants without a full model leave it empty
        self.keyframes: list[tuple[float, tuple, tuple, tuple]] = []

    @abstractmethod
    def reset(self, T_world_left: Pose2, T_world_right: Pose2) -> Observation:
        """Place the robot standing with its feet at the given poses; first observation."""

    @abstractmethod
    def step(self, command: Command, q_targets: np.ndarray | None) -> Observation:
        """Apply the command (or joint targets) over one cycle; observation after it."""

    @abstractmethod
    def push(self, impulse: tuple[float, float], duration: float) -> None:
        """Start a horizontal push of ``impulse`` [N s] spread over ``duration`` [s]."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release simulator resources."""

    def _fall(self, t: float, reason: str) -> None:
        if not self.fall.fell:
            self.fall = FallStatus(True, t, reason)

    def stats(self) -> dict[str, Any]:
        """Plant-specific figures for the run summary."""
        return {}
