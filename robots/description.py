"""What a robot is, as far as the walking controllers and plants are concerned."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path


class RobotError(ValueError):
    """A robot description is inconsistent or unknown."""


@dataclass(frozen=True)
class Sole:
    """Rectangular sole in the foot frame (origin below the ankle, x forward, y left)."""

    x_min: float  # [m] heel edge
    x_max: float  # [m] toe edge
    y_min: float  # [m] right edge
    y_max: float  # [m] left edge

    def __post_init__(self) -> None:
        if not (self.x_min < 0.0 < self.x_max and self.y_min < 0.0 < self.y_max):
            raise RobotError(f"sole {self} must contain the foot frame origin")

    @property
    def length(self) -> float:
        """Sole length [m]."""
        return self.x_max - self.x_min

    @property
    def width(self) -> float:
        """Sole width [m]."""
        return self.y_max - self.y_min

    @property
    def corners(self) -> tuple[tuple[float, float], ...]:
        """The four corners in the foot frame, counter-clockwise [m]."""
        return (
            (self.x_min, self.y_min),
            (self.x_max, self.y_min),
            (self.x_max, self.y_max),
            (self.x_min, self.y_max),
        )


@dataclass(frozen=True)
class RobotDescription:
    """Parameters shared by the reduced model and the full model of a biped.

    Angles are in radians. The allowable stepping region is given for the left foot
    in the right (support) foot's frame; the right foot's region is its mirror image.
    """

    name: str
    mass: float  # [kg] total mass
    com_height: float  # [m] COM height above the ground used by the controllers
    sole: Sole
    rail_half_width: float  # [m] half stance width w of the virtual rails
    leg_reach: float  # [m] largest horizontal COM-to-ankle distance the leg can span
    swing_height: float  # [m] foot lift during a swing
    step_region: tuple[tuple[float, float], ...]  # [m] polygon, left foot in right-foot frame
    step_yaw_range: tuple[float, float]  # [rad] left-foot yaw relative to the right foot
    urdf: Path | None = None  # full model, when there is one
    description: str = ""
    # the full model (when there is one): actuated joints in the order joint vectors use,
    # and the knee-bent posture [rad] it starts from (the straight-leg pose is singular)
    joint_names: tuple[str, ...] = ()
    q_initial: tuple[float, ...] = ()
    trunk_frame: str = "trunk"
    foot_frames: tuple[str, str] = ("left_foot", "right_foot")  # on the soles, below the ankles

    def __post_init__(self) -> None:
        for name in ("mass", "com_height", "rail_half_width", "leg_reach"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise RobotError(f"robot {self.name!r}: {name} = {value!r} must be positive")
        if not self.swing_height >= 0.0:
            raise RobotError(f"robot {self.name!r}: swing_height must be >= 0")
        if len(self.q_initial) != len(self.joint_names):
            raise RobotError(
                f"robot {self.name!r}: q_initial has {len(self.q_initial)} values for "
                f"{len(self.joint_names)} joints"
            )
        lo, hi = self.step_yaw_range
        if not lo <= 0.0 <= hi:
            raise RobotError(f"robot {self.name!r}: step_yaw_range {self.step_yaw_range} must contain 0")

    @property
    def zeta(self) -> float:
        """LIPM natural frequency sqrt(g / z) [1/s]."""
        return math.sqrt(GRAVITY / self.com_height)


GRAVITY = 9.81  # [m/s^2]
