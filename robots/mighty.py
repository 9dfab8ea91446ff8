"""*mighty*-like miniature humanoid: a model after the paper's robot, not the robot itself.

Figures (from the public ``mi-lib/roki`` model ``mighty.ztk``, see the paper digest):
about 5.5 kg, 0.56 m tall, thigh 0.141 m, shin 0.113 m, ankle height 0.058 m, sole
0.099 m x 0.072 m (x from -0.043 to +0.056 m about the ankle, y +-0.036 m), COM height
0.26 m as used in control, foot lift 0.02 m. The paper's controller uses ``w = 0.06 m``.

Derived here:
- leg reach: hip-to-sole length 0.141 + 0.113 + 0.058 = 0.312 m at a hip height close to
  the COM height 0.26 m spans sqrt(0.312^2 - 0.26^2) = 0.172 m horizontally; 0.17 m.
- allowable stepping region (left foot in the right foot's frame): x from -0.05 to 0.09 m
  (about one sole length forward), y from 0.10 to 0.18 m. The lower y bound keeps the soles
  apart for any yaw in the range: a sole yawed by 25 deg reaches 0.036 cos 25 + 0.056 sin 25
  = 0.056 m towards the support foot, whose edge is at 0.036 m, so 0.10 m leaves 8 mm.
  Yaw from -15 deg (toe-in) to +25 deg (toe-out).
"""

from __future__ import annotations

import math

from robots.description import RobotDescription, Sole

MIGHTY = RobotDescription(
    name="mighty",
    mass=5.5,
    com_height=0.26,
    sole=Sole(x_min=-0.043, x_max=0.056, y_min=-0.036, y_max=0.036),
    rail_half_width=0.06,
    leg_reach=0.17,
    swing_height=0.02,
    step_region=((-0.05, 0.10), (0.09, 0.10), (0.09, 0.16), (0.06, 0.18), (-0.05, 0.18)),
    step_yaw_range=(math.radians(-15.0), math.radians(25.0)),
    description="miniature humanoid after the paper's mighty (5.5 kg, 0.56 m)",
)
