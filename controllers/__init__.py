"""Walking controllers and IK stages, usable without the workbench harness.

Importing this package registers every implementation whose dependencies are installed.
"""

from controllers import registry as _registry
from controllers.base import ComposedLocomotion, ComStage, FootstepStage, IkStage, LocomotionStage
from controllers.com import zmp_stepping as _zmp_stepping  # noqa: F401 - registers
from controllers.footstep import virtual_rail as _virtual_rail  # noqa: F401 - registers
from controllers.ik import none as _ik_none  # noqa: F401 - registers
from controllers.params import ControllerError, ParameterError
from controllers.registry import COM_STAGES, FOOTSTEP_STAGES, IK_STAGES, LOCOMOTION_STAGES
from controllers.stacks import STACKS, build_locomotion, locomotion_names
from controllers.types import Command, Foot, FootstepPlan, Observation, Phase, Pose2

__all__ = [
    "COM_STAGES",
    "FOOTSTEP_STAGES",
    "IK_STAGES",
    "LOCOMOTION_STAGES",
    "STACKS",
    "Command",
    "ComStage",
    "ComposedLocomotion",
    "ControllerError",
    "Foot",
    "FootstepPlan",
    "FootstepStage",
    "IkStage",
    "LocomotionStage",
    "Observation",
    "ParameterError",
    "Phase",
    "Pose2",
    "build_locomotion",
    "locomotion_names",
]
del _registry
