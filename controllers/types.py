"""Types that cross the controller boundary: poses, observations, commands.

Per-cycle types are mutable ``slots`` dataclasses (cheap to build 1000 times a second);
angles are radians, lengths metres, frames named in the fields (``T_world_left`` is the
left foot's planar pose in the world frame).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap_angle(angle: float) -> float:
    """Wrap an angle to [-pi, pi) [rad]."""
    return (angle + math.pi) % TWO_PI - math.pi


class Foot(enum.IntEnum):
    """A foot."""

    LEFT = 0
    RIGHT = 1

    @property
    def other(self) -> Foot:
        """The opposite foot."""
        return Foot.RIGHT if self is Foot.LEFT else Foot.LEFT

    @property
    def side(self) -> float:
        """+1 for the left foot, -1 for the right (the sign of its lateral offset)."""
        return 1.0 if self is Foot.LEFT else -1.0

    @property
    def label(self) -> str:
        """Lower-case name."""
        return self.name.lower()


class Phase(enum.IntEnum):
    """Support phase."""

    DOUBLE = 0  # both feet on the ground
    LEFT_SUPPORT = 1  # single support on the left foot (the right foot swings)
    RIGHT_SUPPORT = 2  # single support on the right foot (the left foot swings)

    @staticmethod
    def single(support: Foot) -> Phase:
        """Single-support phase on ``support``."""
        return Phase.LEFT_SUPPORT if support is Foot.LEFT else Phase.RIGHT_SUPPORT

    @property
    def support(self) -> Foot | None:
        """The support foot in single support, None in double support."""
        if self is Phase.LEFT_SUPPORT:
            return Foot.LEFT
        if self is Phase.RIGHT_SUPPORT:
            return Foot.RIGHT
        return None


class Pose2(NamedTuple):
    """Planar configuration phi = {x, y, theta} of a body part in the world frame."""

    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]

    def compose(self, x: float, y: float, yaw: float = 0.0) -> Pose2:
        """This pose followed by a local offset (x, y, yaw) expressed in this frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2(self.x + c * x - s * y, self.y + s * x + c * y, self.yaw + yaw)

    def inverse_apply(self, x: float, y: float) -> tuple[float, float]:
        """Coordinates of the world point (x, y) in this frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = x - self.x, y - self.y
        return c * dx + s * dy, -s * dx + c * dy

    def distance(self, other: Pose2) -> tuple[float, float]:
        """Planar distance [m] and absolute wrapped yaw difference [rad] to ``other``."""
        return (
            math.hypot(other.x - self.x, other.y - self.y),
            abs(wrap_angle(other.yaw - self.yaw)),
        )


def mid_pose(a: Pose2, b: Pose2) -> Pose2:
    """Mid-feet frame: midpoint of the positions, mean of the (wrapped) yaws."""
    return Pose2(0.5 * (a.x + b.x), 0.5 * (a.y + b.y), b.yaw + 0.5 * wrap_angle(a.yaw - b.yaw))


@dataclass(slots=True)
class Observation:
    """What the controllers read from the plant each cycle."""

    t: float  # [s]
    p_world_com: tuple[float, float, float]  # [m]
    v_world_com: tuple[float, float, float]  # [m/s]
    T_world_left: Pose2  # left foot frame (sole centre below the ankle), planar
    T_world_right: Pose2
    z_left: float  # [m] height of the left sole above the ground
    z_right: float  # [m]
    contact_left: bool
    contact_right: bool
    p_world_zmp: tuple[float, float] | None = None  # [m] measured ZMP / CoP
    # [rad] joint positions, where the plant has them; possibly a view of the simulator's state,
    # valid until the plant's next step
    q_joints: np.ndarray | None = None
    dq_joints: np.ndarray | None = None  # [rad/s]
    # per-foot normal force [N] and centre of pressure [m], where the plant measures contacts
    f_left: float = 0.0
    f_right: float = 0.0
    p_world_cop_left: tuple[float, float] | None = None
    p_world_cop_right: tuple[float, float] | None = None

    def foot(self, foot: Foot) -> Pose2:
        """Planar pose of ``foot``."""
        return self.T_world_left if foot is Foot.LEFT else self.T_world_right

    def in_contact(self, foot: Foot) -> bool:
        """Whether ``foot`` touches the ground."""
        return self.contact_left if foot is Foot.LEFT else self.contact_right

    def foot_cop(self, foot: Foot) -> tuple[float, tuple[float, float] | None]:
        """Normal force [N] and centre of pressure [m] of ``foot`` (0 and None when unmeasured)."""
        if foot is Foot.LEFT:
            return self.f_left, self.p_world_cop_left
        return self.f_right, self.p_world_cop_right

    @property
    def T_world_body(self) -> Pose2:
        """Body configuration taken as the mid-feet frame."""
        return mid_pose(self.T_world_left, self.T_world_right)


@dataclass(slots=True)
class ComState:
    """Horizontal COM state a locomotion stage plans from, given by the stabilizer each cycle.

    In the IK's world (where the feet were put down). ``measured`` says whether it is the
    measured state itself (the ``measured`` stabilizer) or a reference the stabilizer keeps. A
    stage that plans the CoP may use ``zmp_offset`` to plan the reference's ZMP consistently.
    """

    x: float  # [m]
    y: float  # [m]
    vx: float  # [m/s]
    vy: float  # [m/s]
    measured: bool = False
    # [m] the robot's CoP minus the LIPM ZMP of its COM motion (the legs' angular momentum),
    # as far as the stabilizer compensates it: the COM reference moves under the CoP minus this
    zmp_offset: tuple[float, float] = (0.0, 0.0)

    def capture_point(self, zeta: float) -> tuple[float, float]:
        """Capture point ``p + v / zeta`` [m]."""
        return self.x + self.vx / zeta, self.y + self.vy / zeta

    @classmethod
    def measured_from(cls, obs: Observation) -> ComState:
        """The measured state of ``obs`` (what a stage plans from when no stabilizer gives one)."""
        (x, y, _), (vx, vy, _) = obs.p_world_com, obs.v_world_com
        return cls(x, y, vx, vy, measured=True)


@dataclass(slots=True)
class SteppingView:
    """What a footstep stage reads of the COM stage it is composed with, passed by value each cycle.

    Attributes:
        swing_latched: the foot in the air, which must stay the swing foot.
        time_to_touchdown: time left in the current step [s] as the COM stage reported it at
            the end of the last cycle (this cycle's motion has one cycle less), None when no
            step is due.
        capture_point: the COM stage's capture point (measured world) [m], None if it keeps none.
        swing_pose: commanded pose of the foot in the air (measured world), None on the ground.
        swing_rates: its rates (x, y [m/s], yaw [rad/s]).
    """

    swing_latched: Foot | None = None
    time_to_touchdown: float | None = None
    capture_point: tuple[float, float] | None = None
    swing_pose: Pose2 | None = None
    swing_rates: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(slots=True)
class FootstepPlan:
    """Output of a footstep stage: the next footstep and which foot takes it."""

    swing: Foot | None  # None: no step is due (stand)
    T_world_target: Pose2 | None  # target footstep of the swing foot
    s: float = 0.0  # rail parameter of the target (virtual rails), 1 at the goal
    standing: bool = False  # the goal is reached
    # [s] a capture step: it starts now, lands this soon and lifts off once the capture point is
    # over the support sole; None: a step of the COM stage's own timing
    step_time: float | None = None

    @property
    def support(self) -> Foot | None:
        """The support foot of the planned step."""
        return None if self.swing is None else self.swing.other


@dataclass(slots=True)
class Command:
    """Output of a locomotion stage: references for the IK or a reduced-model plant."""

    phase: Phase
    p_world_com: tuple[float, float, float]  # [m] COM reference (after this cycle)
    v_world_com: tuple[float, float, float]  # [m/s]
    p_world_zmp: tuple[float, float]  # [m] desired ZMP over this cycle
    T_world_left: Pose2  # left foot reference (after this cycle)
    T_world_right: Pose2
    z_left: float = 0.0  # [m] sole height reference
    z_right: float = 0.0
    swing: Foot | None = None  # the latched swing foot, or the foot about to swing
    T_world_target: Pose2 | None = None  # current footstep target
    time_to_touchdown: float | None = None  # [s]
    touchdown: bool = False  # the swing foot lands at the end of this cycle
    # [rad] (roll, pitch) of each sole about its own axes, set by the stabilizer's foot damping
    tilt_left: tuple[float, float] = (0.0, 0.0)
    tilt_right: tuple[float, float] = (0.0, 0.0)
    extras: dict[str, float] = field(default_factory=dict)  # stage-specific figures to trace

    def foot(self, foot: Foot) -> Pose2:
        """Reference planar pose of ``foot``."""
        return self.T_world_left if foot is Foot.LEFT else self.T_world_right
