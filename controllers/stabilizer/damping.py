"""Foot damping: the commanded ZMP realised at the ankles of a position-servoed robot.

Kajita et al. 2010 ("Biped walking stabilization based on linear inverted pendulum
tracking", the foot damping control) and BaselineWalkingController's foot damping: each sole
in contact is tilted about its own axes so that its measured centre of pressure moves towards
the one desired of it. Per foot ``i`` and cycle, in the sole's frame (measured yaw)::

    e_i = R_i^T (c_i - p_i)                       desired minus measured CoP [m]
    pitch_i' = K w_i e_i,x - pitch_i / T          toe down moves the CoP forward
    roll_i'  = -K w_i e_i,y - roll_i / T          the inner (or outer) edge down moves it there

with ``w_i = f_i / (m g)`` the foot's share of the robot's weight (a foot barely touching
does not wind its tilt up) and ``T`` the time constant that brings an unloaded foot back
flat. Pressed into the ground by its servos, a tilted target becomes an ankle torque: the
same mechanism as an ankle damping controller, without torque sensing.

The desired CoP of a foot is the commanded ZMP's closest point in that sole (shrunk by
``margin``): in single support the ZMP itself; in double support each foot presses towards
the ZMP, the nearer foot taking it whole once it lies inside that foot (the distribution of
Kajita et al. 2010, Sect. III-B, without the force-difference control).
"""

from __future__ import annotations

import math

from controllers.geometry import clip_to_sole, shrunk_sole
from controllers.types import Command, Foot, Observation
from robots import GRAVITY, RobotDescription


class FootDamping:
    """Per-foot tilts (roll, pitch) [rad] driven by the desired-minus-measured CoP.

    Args:
        robot: description (mass, sole).
        dt: control cycle [s].
        gain: ``K`` [rad/(s m)] at full weight.
        time_constant: ``T`` [s] of the return to flat.
        limit: bound on each tilt angle [rad].
        margin: the desired CoP is kept this far inside the sole [m].
        filter_time: time constant [s] of the low-pass filter on each foot's weighted CoP error.
    """

    def __init__(
        self,
        robot: RobotDescription,
        dt: float,
        gain: float,
        time_constant: float,
        limit: float,
        margin: float,
        filter_time: float,
    ) -> None:
        self.sole = shrunk_sole(robot.sole, margin, "stabilizer.foot_damping_margin")
        self.dt = dt
        self.gain = gain
        self.decay = 1.0 - min(1.0, dt / time_constant)
        self.limit = limit
        self.weight = robot.mass * GRAVITY
        self.share = 1.0 if filter_time == 0.0 else min(1.0, dt / filter_time)
        self.tilts = [(0.0, 0.0), (0.0, 0.0)]
        self.errors = [(0.0, 0.0), (0.0, 0.0)]  # filtered w e in the sole frame [m]

    def reset(self) -> None:
        """Both soles flat, no error."""
        self.tilts = [(0.0, 0.0), (0.0, 0.0)]
        self.errors = [(0.0, 0.0), (0.0, 0.0)]

    def update(self, command: Command, obs: Observation) -> None:
        """Advance both tilts one cycle towards the command's ZMP (measured world) and set them on it."""
        zx, zy = command.p_world_zmp
        k, limit, decay, a = self.gain * self.dt, self.limit, self.decay, self.share
        for foot in (Foot.LEFT, Foot.RIGHT):
            force, cop = obs.foot_cop(foot)
            ex = ey = 0.0
            if cop is not None and force > 0.0:
                pose = obs.foot(foot)
                cx, cy = clip_to_sole(pose, self.sole, zx, zy)
                dx, dy = cx - cop[0], cy - cop[1]
                c, s = math.cos(pose.yaw), math.sin(pose.yaw)
                w = min(1.5, force / self.weight)
                ex, ey = w * (c * dx + s * dy), w * (-s * dx + c * dy)
            fx, fy = self.errors[foot]
            fx, fy = fx + a * (ex - fx), fy + a * (ey - fy)
            self.errors[foot] = (fx, fy)
            roll, pitch = self.tilts[foot]
            pitch = pitch * decay + k * fx
            roll = roll * decay - k * fy
            roll = limit if roll > limit else -limit if roll < -limit else roll
            pitch = limit if pitch > limit else -limit if pitch < -limit else pitch
            self.tilts[foot] = (roll, pitch)
        command.tilt_left, command.tilt_right = self.tilts
