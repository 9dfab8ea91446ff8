"""What the whole-body IK stages share: their task weights and their model error."""

from __future__ import annotations

from dataclasses import dataclass

from controllers.params import ParameterError, param


class IkModelError(ParameterError):
    """The robot description has no full model usable by the IK."""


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
