"""*mighty*-like miniature humanoid: a model after the paper's robot, not the robot itself.

Figures (from the public ``mi-lib/roki`` model ``mighty.ztk``, see the paper digest):
about 5.5 kg, 0.56 m tall, thigh 0.141 m, shin 0.113 m, ankle height 0.058 m, sole
0.099 m x 0.072 m (x from -0.043 to +0.056 m about the ankle, y +-0.036 m), COM height
0.26 m as used in control, foot lift 0.02 m. The paper's controller uses ``w = 0.06 m``.

The lengths, masses, sole, COM height and rail half-width come from
:data:`robots.mighty_model.DIMENSIONS`, which also generates the full model's URDF
(``robots/data/mighty.urdf``), so the reduced and the full model cannot disagree.

Derived here:
- leg reach: hip-to-sole length 0.141 + 0.113 + 0.058 = 0.312 m at a hip height close to
  the COM height 0.26 m spans sqrt(0.312^2 - 0.26^2) = 0.172 m horizontally.
- allowable stepping region (left foot in the right foot's frame): x from -0.05 to 0.09 m
  (about one sole length forward), y from 0.10 to 0.18 m. The lower y bound keeps the soles
  apart for any yaw in the range: a sole yawed by 25 deg reaches 0.036 cos 25 + 0.056 sin 25
  = 0.056 m towards the support foot, whose edge is at 0.036 m, so 0.10 m leaves 8 mm.
  Yaw from -15 deg (toe-in) to +25 deg (toe-out).
"""

from __future__ import annotations

import math

from robots.description import RobotDescription, Sole
from robots.mighty_model import DIMENSIONS, JOINT_NAMES, URDF_PATH

_D = DIMENSIONS

MIGHTY = RobotDescription(
    name="mighty",
    mass=_D.mass,
    com_height=_D.com_height,
    sole=Sole(x_min=_D.sole_x_min, x_max=_D.sole_x_max, y_min=-_D.sole_half_width, y_max=_D.sole_half_width),
    rail_half_width=_D.rail_half_width,
    leg_reach=_D.leg_reach,
    swing_height=_D.swing_height,
    step_region=((-0.05, 0.10), (0.09, 0.10), (0.09, 0.16), (0.06, 0.18), (-0.05, 0.18)),
    step_yaw_range=(math.radians(-15.0), math.radians(25.0)),
    urdf=URDF_PATH,
    description="miniature humanoid after the paper's mighty (5.5 kg, 0.56 m), 12-DoF URDF",
    joint_names=JOINT_NAMES,
    q_initial=_D.initial_posture(),
)
