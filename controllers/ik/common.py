"""What the whole-body IK stages share: their task weights and their model error."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from mypy_extensions import mypyc_attr

from controllers.params import ParameterError, param
from controllers.types import Pose2


class IkModelError(ParameterError):
    """The robot description has no full model usable by the IK."""


@mypyc_attr(allow_interpreted_subclasses=True)  # its subclasses may be interpreted (workbench compile)
@dataclass(frozen=True)
class IkTaskParams:
    """Task weights and reset settings common to the IK stages (``placo``, ``lm``)."""

    support_weight: float = param(1000.0, "-", "weight of the support foot frame task(s)", gt=0.0)
    swing_weight: float = param(100.0, "-", "weight of the swing foot frame task", gt=0.0)
    com_weight: float = param(100.0, "-", "weight of the COM task", gt=0.0)
    trunk_weight: float = param(1.0, "-", "weight of the trunk orientation task", gt=0.0)
    velocity_limits: bool = param(
        True, "-", "keep the joint change per cycle within the URDF velocity limits"
    )
    reset_iterations: int = param(400, "-", "iterations at reset to reach the standing posture", gt=0)
    reset_tolerance: float = param(
        1e-6, "m", "reset stops when the COM and feet errors are below this", gt=0.0
    )


def tilted(pose: Pose2, z: float, tilt: tuple[float, float], out: np.ndarray) -> np.ndarray:
    """Write into ``out`` the 4x4 pose of a sole at ``pose``, height ``z``, tilted by (roll, pitch) [rad].

    The rotation is ``Rz(yaw) Ry(pitch) Rx(roll)``, the tilt about the sole's own axes (the
    stabilizer's foot damping); untilted, the entries are those of a yaw rotation exactly.
    """
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    roll, pitch = tilt
    if roll == 0.0 and pitch == 0.0:
        out[0, 0], out[0, 1], out[0, 2] = c, -s, 0.0
        out[1, 0], out[1, 1], out[1, 2] = s, c, 0.0
        out[2, 0], out[2, 1], out[2, 2] = 0.0, 0.0, 1.0
    else:
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        out[0, 0], out[0, 1], out[0, 2] = c * cp, c * sp * sr - s * cr, c * sp * cr + s * sr
        out[1, 0], out[1, 1], out[1, 2] = s * cp, s * sp * sr + c * cr, s * sp * cr - c * sr
        out[2, 0], out[2, 1], out[2, 2] = -sp, cp * sr, cp * cr
    out[0, 3], out[1, 3], out[2, 3] = pose.x, pose.y, z
    return out
