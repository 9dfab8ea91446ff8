"""The full model of the bundled *mighty*-like humanoid: dimensions and the URDF generator.

One frozen :class:`MightyDimensions` holds every length and mass of the model; the reduced
model's parameters (COM height, sole, rail half-width, leg reach) in :mod:`robots.mighty`
are derived from the same instance, and :func:`urdf_text` writes the URDF from it. The
committed file ``robots/data/mighty.urdf`` is the generator's output (a test checks it);
regenerate it with ``python -m robots.mighty_model``.

Kinematics (all hip axes meet at the hip point, both ankle axes at the ankle point)::

    trunk (floating base, origin at the mid-hip point)
      {side}_hip_yaw (z) -> {side}_hip_roll (x) -> {side}_hip_pitch (y)   at (0, +-hip_half_width, 0)
      {side}_knee (y)                       thigh_length below the hip point
      {side}_ankle_pitch (y) -> {side}_ankle_roll (x)   shin_length below the knee
      {side}_foot (fixed frame)             ankle_height below the ankle, ON the sole

Joint signs: a positive pitch (hip, knee, ankle) rotates the link below backwards, so a
bent knee is positive and the knee-bent posture is ``hip = -a, knee = 2 a, ankle = -a``.
The foot frames ``left_foot`` and ``right_foot`` sit on the sole plane, below the ankle
axes, which is the planar foot frame of :mod:`controllers.types`; ``trunk`` is the base link.
Inertias are those of solid boxes and cylinders (the thigh and shin cylinders spanning
joint to joint; their visual and collision shapes stop short of the joints), the same
shapes serving as visual and collision geometry (the sole box is the only shape meant to
touch the ground). Frame links carry a tiny inertial so that no simulator gives them a
default mass.

This is a model *after* the paper's robot (figures of the public ``mi-lib/roki`` model,
see the paper digest), not the robot itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

DATA_DIR = Path(__file__).resolve().parent / "data"
URDF_PATH = DATA_DIR / "mighty.urdf"

LEG_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
SIDES = ("left", "right")
JOINT_NAMES = tuple(f"{side}_{joint}" for side in SIDES for joint in LEG_JOINTS)

FRAME_MASS = 1e-5  # [kg] inertial of frame-only links
FRAME_INERTIA = 1e-9  # [kg m^2]


@dataclass(frozen=True)
class JointLimits:
    """Limits of one leg joint (left leg; roll and yaw limits are mirrored on the right)."""

    lower: float  # [rad]
    upper: float  # [rad]
    effort: float  # [N m]
    velocity: float  # [rad/s]


@dataclass(frozen=True)
class MightyDimensions:
    """Every length [m] and mass [kg] of the model (after the paper's *mighty*)."""

    # lengths after the roki model (see the digest)
    thigh_length: float = 0.141  # hip point to knee axis
    shin_length: float = 0.113  # knee axis to ankle point
    ankle_height: float = 0.058  # ankle point above the sole
    sole_x_min: float = -0.043  # heel edge in the foot frame
    sole_x_max: float = 0.056  # toe edge
    sole_half_width: float = 0.036
    sole_thickness: float = 0.012  # the sole box, its bottom on the foot frame
    hip_half_width: float = 0.042  # half of the straight-leg foot spacing 0.084
    # trunk: a uniform box above the hip point (height 0.56 m with straight legs)
    trunk_size: tuple[float, float, float] = (0.09, 0.15, 0.22)  # x, y, z
    trunk_bottom: float = 0.028  # box bottom above the hip point
    # masses, 5.5 kg in all
    trunk_mass: float = 2.5  # the roki trunk (2.2 kg) plus lumped arms and head
    hip_yaw_mass: float = 0.08
    hip_roll_mass: float = 0.12
    thigh_mass: float = 0.45
    shin_mass: float = 0.35
    ankle_pitch_mass: float = 0.10
    foot_mass: float = 0.40
    # link shapes (cylinders: radius; the thigh and shin also a length fraction)
    hip_block_size: tuple[float, float, float] = (0.05, 0.04, 0.04)
    thigh_radius: float = 0.022
    shin_radius: float = 0.02
    ankle_block_size: tuple[float, float, float] = (0.04, 0.04, 0.03)
    # the controllers' figures
    com_height: float = 0.26  # COM height used in control (knees bent)
    rail_half_width: float = 0.06  # the paper's w
    swing_height: float = 0.02  # the roki figure for the foot lift
    # initial knee-bent posture: hip pitch -a, knee 2 a, ankle pitch -a
    knee_bend: float = 0.5  # [rad] a, which puts the COM close to com_height
    # left-leg joint limits in LEG_JOINTS order (roll and yaw mirrored on the right);
    # efforts of miniature-robot servos, velocities about 75 rpm
    limits: tuple[JointLimits, ...] = (
        JointLimits(math.radians(-45.0), math.radians(60.0), 6.0, 8.0),  # hip yaw
        JointLimits(math.radians(-30.0), math.radians(45.0), 10.0, 8.0),  # hip roll
        JointLimits(math.radians(-110.0), math.radians(45.0), 10.0, 8.0),  # hip pitch
        JointLimits(math.radians(0.0), math.radians(140.0), 10.0, 8.0),  # knee
        JointLimits(math.radians(-75.0), math.radians(75.0), 10.0, 8.0),  # ankle pitch
        JointLimits(math.radians(-40.0), math.radians(40.0), 10.0, 8.0),  # ankle roll
    )

    def limit(self, joint: str) -> JointLimits:
        """Limits of leg joint ``joint`` (a name of :data:`LEG_JOINTS`) of the left leg."""
        return self.limits[LEG_JOINTS.index(joint)]

    @property
    def leg_mass(self) -> float:
        """Mass of one leg [kg]."""
        return (
            self.hip_yaw_mass
            + self.hip_roll_mass
            + self.thigh_mass
            + self.shin_mass
            + self.ankle_pitch_mass
            + self.foot_mass
        )

    @property
    def mass(self) -> float:
        """Total mass [kg]."""
        return self.trunk_mass + 2.0 * self.leg_mass

    @property
    def leg_length(self) -> float:
        """Hip point to sole with the leg straight [m]."""
        return self.thigh_length + self.shin_length + self.ankle_height

    @property
    def leg_reach(self) -> float:
        """Horizontal hip-to-sole span of the straight leg at a hip height of ``com_height`` [m]."""
        return math.sqrt(self.leg_length**2 - self.com_height**2)

    def initial_posture(self) -> tuple[float, ...]:
        """Knee-bent joint positions [rad] in :data:`JOINT_NAMES` order."""
        a = self.knee_bend
        leg = (0.0, 0.0, -a, 2.0 * a, -a, 0.0)
        return leg + leg


DIMENSIONS = MightyDimensions()


# --------------------------------------------------------------------------- inertias
def box_inertia(mass: float, size: tuple[float, float, float]) -> tuple[float, float, float]:
    """Principal inertias (ixx, iyy, izz) [kg m^2] of a solid box of ``size`` (x, y, z) [m]."""
    x, y, z = size
    k = mass / 12.0
    return k * (y * y + z * z), k * (x * x + z * z), k * (x * x + y * y)


def cylinder_inertia(mass: float, radius: float, length: float) -> tuple[float, float, float]:
    """Principal inertias (ixx, iyy, izz) [kg m^2] of a solid cylinder along z."""
    side = mass * (3.0 * radius * radius + length * length) / 12.0
    return side, side, 0.5 * mass * radius * radius


# --------------------------------------------------------------------------- URDF text
def _num(value: float) -> str:
    text = f"{value:.9g}"
    return "0" if text in ("-0", "0") else text


def _vec(*values: float) -> str:
    return " ".join(_num(v) for v in values)


def _inertial(mass: float, xyz: tuple[float, float, float], inertia: tuple[float, float, float]) -> str:
    ixx, iyy, izz = inertia
    return (
        "    <inertial>\n"
        f'      <origin xyz="{_vec(*xyz)}" rpy="0 0 0"/>\n'
        f'      <mass value="{_num(mass)}"/>\n'
        f'      <inertia ixx="{_num(ixx)}" ixy="0" ixz="0" iyy="{_num(iyy)}" iyz="0" izz="{_num(izz)}"/>\n'
        "    </inertial>\n"
    )


def _shape(geometry: str, xyz: tuple[float, float, float], material: str | None, collision: bool) -> str:
    text = (
        "    <visual>\n"
        f'      <origin xyz="{_vec(*xyz)}" rpy="0 0 0"/>\n'
        f"      <geometry>{geometry}</geometry>\n"
        + (f'      <material name="{material}"/>\n' if material else "")
        + "    </visual>\n"
    )
    if collision:
        text += (
            "    <collision>\n"
            f'      <origin xyz="{_vec(*xyz)}" rpy="0 0 0"/>\n'
            f"      <geometry>{geometry}</geometry>\n"
            "    </collision>\n"
        )
    return text


def _box(size: tuple[float, float, float]) -> str:
    return f'<box size="{_vec(*size)}"/>'


def _cylinder(radius: float, length: float) -> str:
    return f'<cylinder radius="{_num(radius)}" length="{_num(length)}"/>'


def _frame_link(name: str) -> str:
    tiny = (FRAME_INERTIA, FRAME_INERTIA, FRAME_INERTIA)
    return f'  <link name="{name}">\n' + _inertial(FRAME_MASS, (0.0, 0.0, 0.0), tiny) + "  </link>\n"


def _joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: tuple[float, float, float],
    axis: tuple[float, float, float] | None = None,
    limits: JointLimits | None = None,
) -> str:
    text = (
        f'  <joint name="{name}" type="{kind}">\n'
        f'    <parent link="{parent}"/>\n'
        f'    <child link="{child}"/>\n'
        f'    <origin xyz="{_vec(*xyz)}" rpy="0 0 0"/>\n'
    )
    if axis is not None:
        text += f'    <axis xyz="{_vec(*axis)}"/>\n'
    if limits is not None:
        text += (
            f'    <limit lower="{_num(limits.lower)}" upper="{_num(limits.upper)}"'
            f' effort="{_num(limits.effort)}" velocity="{_num(limits.velocity)}"/>\n'
            '    <dynamics damping="0.01" friction="0"/>\n'
        )
    return text + "  </joint>\n"


def _side_limits(limits: JointLimits, joint: str, side: str) -> JointLimits:
    """Mirror roll and yaw limits for the right leg."""
    if side == "right" and joint in ("hip_yaw", "hip_roll", "ankle_roll"):
        return JointLimits(-limits.upper, -limits.lower, limits.effort, limits.velocity)
    return limits


def _leg(d: MightyDimensions, side: str) -> str:
    sign = 1.0 if side == "left" else -1.0
    lim = {j: _side_limits(d.limit(j), j, side) for j in LEG_JOINTS}
    n = {j: f"{side}_{j}" for j in LEG_JOINTS}
    hip_block = d.hip_block_size
    thigh_len = d.thigh_length - 0.05  # shapes stop short of the joints
    shin_len = d.shin_length - 0.045
    sole_size = (d.sole_x_max - d.sole_x_min, 2.0 * d.sole_half_width, d.sole_thickness)
    sole_centre = (0.5 * (d.sole_x_min + d.sole_x_max), 0.0, -d.ankle_height + 0.5 * d.sole_thickness)
    text = ""
    # hip yaw link: a small block at the hip point
    text += f'  <link name="{n["hip_yaw"]}_link">\n'
    text += _inertial(d.hip_yaw_mass, (0.0, 0.0, 0.0), box_inertia(d.hip_yaw_mass, hip_block))
    text += _shape(_box(hip_block), (0.0, 0.0, 0.0), "grey", False)
    text += "  </link>\n"
    text += f'  <link name="{n["hip_roll"]}_link">\n'
    text += _inertial(d.hip_roll_mass, (0.0, 0.0, 0.0), box_inertia(d.hip_roll_mass, hip_block))
    text += "  </link>\n"
    # thigh: a cylinder from the hip to the knee
    mid = -0.5 * d.thigh_length
    text += f'  <link name="{side}_thigh">\n'
    text += _inertial(
        d.thigh_mass, (0.0, 0.0, mid), cylinder_inertia(d.thigh_mass, d.thigh_radius, d.thigh_length)
    )
    text += _shape(_cylinder(d.thigh_radius, thigh_len), (0.0, 0.0, mid), "blue", True)
    text += "  </link>\n"
    mid = -0.5 * d.shin_length
    text += f'  <link name="{side}_shin">\n'
    text += _inertial(
        d.shin_mass, (0.0, 0.0, mid), cylinder_inertia(d.shin_mass, d.shin_radius, d.shin_length)
    )
    text += _shape(_cylinder(d.shin_radius, shin_len), (0.0, 0.0, mid), "blue", True)
    text += "  </link>\n"
    block = d.ankle_block_size
    text += f'  <link name="{n["ankle_pitch"]}_link">\n'
    text += _inertial(d.ankle_pitch_mass, (0.0, 0.0, 0.0), box_inertia(d.ankle_pitch_mass, block))
    text += _shape(_box(block), (0.0, 0.0, 0.0), "grey", False)
    text += "  </link>\n"
    # foot: the sole box (the contact shape) and a post up to the ankle
    text += f'  <link name="{side}_foot_link">\n'
    text += _inertial(d.foot_mass, sole_centre, box_inertia(d.foot_mass, sole_size))
    text += _shape(_box(sole_size), sole_centre, "dark", True)
    text += "  </link>\n"
    text += _frame_link(f"{side}_foot")
    # joints
    y = sign * d.hip_half_width
    text += _joint(
        n["hip_yaw"], "revolute", "trunk", f"{n['hip_yaw']}_link", (0.0, y, 0.0), (0, 0, 1), lim["hip_yaw"]
    )
    text += _joint(
        n["hip_roll"],
        "revolute",
        f"{n['hip_yaw']}_link",
        f"{n['hip_roll']}_link",
        (0, 0, 0),
        (1, 0, 0),
        lim["hip_roll"],
    )
    text += _joint(
        n["hip_pitch"],
        "revolute",
        f"{n['hip_roll']}_link",
        f"{side}_thigh",
        (0, 0, 0),
        (0, 1, 0),
        lim["hip_pitch"],
    )
    text += _joint(
        n["knee"],
        "revolute",
        f"{side}_thigh",
        f"{side}_shin",
        (0.0, 0.0, -d.thigh_length),
        (0, 1, 0),
        lim["knee"],
    )
    text += _joint(
        n["ankle_pitch"],
        "revolute",
        f"{side}_shin",
        f"{n['ankle_pitch']}_link",
        (0.0, 0.0, -d.shin_length),
        (0, 1, 0),
        lim["ankle_pitch"],
    )
    text += _joint(
        n["ankle_roll"],
        "revolute",
        f"{n['ankle_pitch']}_link",
        f"{side}_foot_link",
        (0, 0, 0),
        (1, 0, 0),
        lim["ankle_roll"],
    )
    text += _joint(f"{side}_sole", "fixed", f"{side}_foot_link", f"{side}_foot", (0.0, 0.0, -d.ankle_height))
    return text


def urdf_text(d: MightyDimensions = DIMENSIONS) -> str:
    """The URDF of the model with dimensions ``d``."""
    tx, ty, tz = d.trunk_size
    trunk_centre = (0.0, 0.0, d.trunk_bottom + 0.5 * tz)
    text = (
        '<?xml version="1.0"?>\n'
        "<!-- Generated by robots/mighty_model.py (python -m robots.mighty_model); do not edit.\n"
        "     A 12-DoF miniature humanoid after the paper's mighty, not the robot itself. -->\n"
        '<robot name="mighty">\n'
        '  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>\n'
        '  <material name="blue"><color rgba="0.25 0.4 0.75 1"/></material>\n'
        '  <material name="dark"><color rgba="0.2 0.2 0.2 1"/></material>\n'
        '  <material name="white"><color rgba="0.9 0.9 0.9 1"/></material>\n'
        '  <link name="trunk">\n'
    )
    text += _inertial(d.trunk_mass, trunk_centre, box_inertia(d.trunk_mass, d.trunk_size))
    text += _shape(_box((tx, ty, tz)), trunk_centre, "white", True)
    text += "  </link>\n"
    for side in SIDES:
        text += _leg(d, side)
    return text + "</robot>\n"


def write_urdf(path: Path = URDF_PATH, d: MightyDimensions = DIMENSIONS) -> Path:
    """Write the URDF of ``d`` to ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(urdf_text(d))
    return path


if __name__ == "__main__":
    print(write_urdf())
