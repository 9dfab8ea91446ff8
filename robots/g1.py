"""Unitree G1 (29-DoF, from ``example-robot-data``): the full-size humanoid of the workbench.

Optional: registered only when the ``example-robot-data`` package is installed
(``pip install -e ".[robots]"``). Its URDF is not edited: :func:`robots.derived_urdf.derive_urdf`
writes a derived copy into the cache folder (absolute mesh paths, so that PlaCo/pinocchio and
PyBullet find the meshes without ``ROS_PACKAGE_PATH``) with

- the 12 leg joints movable (the joints the IK drives, :data:`JOINT_NAMES`); the waist and
  arm joints (17) frozen at :data:`HELD_POSTURE` (all zero: upright waist, upper arms down,
  forearms forward);
- the frames PlaCo needs: ``trunk`` on the pelvis (the floating base) origin, and
  ``left_foot`` / ``right_foot`` on the sole plane 0.035 m below each ankle-roll joint (the
  bottom of the four contact spheres of radius 5 mm at z = -0.03 m);
- a tiny inertial on the frame links and on the four sensor links that have none (PyBullet
  would give each 1 kg); the total mass stays the URDF's 33.34 kg.

Why G1 rather than Talos: lighter and cheaper per PyBullet step (about 295 us against 388 us,
see FEASIBILITY), and its sole is four contact spheres, which makes the contact cheap and the
measured centre of pressure clean.

**Parameters, scaled from mighty.** Figures of the model (measured on the derived URDF with
pinocchio, straight legs): hip-pitch axis to sole 0.689 m (mighty 0.312 m), so the scale is
``k = 0.689 / 0.312 = 2.21``; straight-leg COM 0.703 m above the soles (mighty 0.293 m);
feet 0.1185 m either side of the pelvis.

- ``com_height`` = 0.63 m: mighty lowers its COM from 0.293 to 0.26 m by bending the knees,
  by 0.033 m = 10.6 % of its leg; the same relative lowering of G1's 0.703 m gives 0.63 m
  (knee bend 0.55 rad). Not ``k * 0.26 = 0.57``: G1's COM sits above its hips (heavy torso),
  mighty's below, so a pure length scaling would crouch G1 much deeper.
- ``sole``: G1's own, the rectangle inside the contact spheres: x from -0.05 to +0.12 m,
  y +-0.025 m (the heel spheres; the toe spheres are at +-0.03 m).
- ``rail_half_width`` = k * 0.06 = 0.132 m (the straight-leg feet are at +-0.1185 m).
- ``leg_reach`` = k * 0.172 = 0.38 m.
- ``swing_height`` = k * 0.02 = 0.044 m.
- ``step_region``: mighty's polygon scaled by k in x (from -0.11 to 0.199 m) and at its inner
  edge (y >= 0.221 m), its outer edge brought in from k * 0.18 = 0.397 m to 0.34 m (the
  chamfer from 0.353 to 0.30 m): G1's sole is narrower than a scaled mighty's, and the far
  corner must stay within the leg reach of the support sole with mighty's margin
  (0.144 m of 0.172 m there; here 0.32 m of 0.38 m). The lower y bound keeps the soles
  apart at any yaw in the range: a sole yawed by 25 deg reaches 0.03 cos 25 + 0.12 sin 25 =
  0.078 m towards the support foot, whose edge is at 0.03 m, so 0.221 m leaves 0.11 m.
- ``step_yaw_range``: mighty's, -15 to +25 deg (angles do not scale).

The controller settings it needs (step times scaled by Froude similarity, the stabilizer)
are data: ``workbench/profiles/pybullet-g1.toml`` and ``lipm-g1.toml``; how they were found is
in ``docs/design/g1.md``.
"""

from __future__ import annotations

import importlib.metadata
import math
from pathlib import Path

from robots.derived_urdf import FrameLink, derive_urdf
from robots.description import RobotDescription, RobotError, Sole

INSTALL_HINT = 'pip install -e ".[robots]" (the example-robot-data package)'
SOURCE = "example-robot-data/robots/g1_description/urdf/g1_29dof_rev_1_0.urdf"  # under share/

LEG_JOINTS = ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")
JOINT_NAMES = tuple(f"{side}_{joint}_joint" for side in ("left", "right") for joint in LEG_JOINTS)
HELD_POSTURE: dict[str, float] = {}  # [rad] frozen waist and arm joints not listed here are at 0

SOLE_DEPTH = 0.035  # [m] sole plane below the ankle-roll joint
MASS = 33.3412  # [kg] the URDF's links (33.34114 kg) plus the tiny inertials added
LEG_LENGTH = 0.689  # [m] hip-pitch axis to sole, straight leg (measured on the model)
MIGHTY_LEG_LENGTH = 0.312  # [m]
SCALE = LEG_LENGTH / MIGHTY_LEG_LENGTH  # 2.21
KNEE_BEND = 0.55  # [rad] hip -a, knee 2a, ankle -a: COM close to com_height

FRAMES = (
    FrameLink("trunk", "pelvis", (0.0, 0.0, 0.0)),
    FrameLink("left_foot", "left_ankle_roll_link", (0.0, 0.0, -SOLE_DEPTH)),
    FrameLink("right_foot", "right_ankle_roll_link", (0.0, 0.0, -SOLE_DEPTH)),
)


def package_share() -> Path:
    """The ``share`` folder of the installed example-robot-data (holding ``example-robot-data/``).

    Raises:
        RobotError: the package is not installed; the message names the install command.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        raise RobotError(f"robot 'g1' needs example-robot-data: {INSTALL_HINT}") from None
    share = Path(dist.locate_file("cmeel.prefix/share"))
    if not (share / SOURCE).is_file():
        raise RobotError(f"example-robot-data {dist.version}: no {SOURCE} under {share}")
    return share


# left foot in the right foot's frame [m]: mighty's polygon
# ((-0.05, 0.10), (0.09, 0.10), (0.09, 0.16), (0.06, 0.18), (-0.05, 0.18)) scaled by SCALE,
# its outer edge brought in to 0.34 m and its chamfer to 0.30 m (see the module docstring)
STEP_REGION = ((-0.11, 0.221), (0.199, 0.221), (0.199, 0.30), (0.132, 0.34), (-0.11, 0.34))

FROUDE = math.sqrt(SCALE)  # time scale of dynamically similar motions, 1.49


def initial_posture(knee_bend: float = KNEE_BEND) -> tuple[float, ...]:
    """Knee-bent joint positions [rad] in :data:`JOINT_NAMES` order."""
    a = knee_bend
    leg = (-a, 0.0, 0.0, 2.0 * a, -a, 0.0)
    return leg + leg


def load_g1() -> RobotDescription:
    """Derive the URDF (once, cached) and return the G1 description.

    Raises:
        RobotError: example-robot-data is missing (with the install hint) or unreadable.
    """
    share = package_share()
    urdf = derive_urdf("g1", share / SOURCE, share, JOINT_NAMES, HELD_POSTURE, FRAMES)
    return RobotDescription(
        name="g1",
        mass=MASS,
        com_height=0.63,
        sole=Sole(x_min=-0.05, x_max=0.12, y_min=-0.025, y_max=0.025),
        rail_half_width=round(SCALE * 0.06, 3),
        leg_reach=round(SCALE * 0.172, 3),
        swing_height=round(SCALE * 0.02, 3),
        step_region=STEP_REGION,
        step_yaw_range=(math.radians(-15.0), math.radians(25.0)),
        urdf=urdf,
        description="Unitree G1 (example-robot-data), 33 kg, 1.3 m; legs driven, waist and arms held",
        joint_names=JOINT_NAMES,
        q_initial=initial_posture(),
    )
