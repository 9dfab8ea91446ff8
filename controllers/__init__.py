"""Walking controllers and IK stages, usable without the workbench harness.

Importing this package registers every implementation. Implementations that need an
optional dependency (PlaCo, CasADi, ...) are registered as *unavailable*, with the install
hint, when that dependency is missing.
"""

import importlib

from controllers import compiled as _compiled  # noqa: F401 - first: a stale compiled build must not load
from controllers import stabilizer as _stabilizer  # noqa: F401 - registers
from controllers.base import ComposedLocomotion, ComStage, FootstepStage, IkStage, LocomotionStage
from controllers.com import zmp_stepping as _zmp_stepping  # noqa: F401 - registers
from controllers.footstep import virtual_rail as _virtual_rail  # noqa: F401 - registers
from controllers.ik import none as _ik_none  # noqa: F401 - registers
from controllers.params import ControllerError, ParameterError
from controllers.registry import COM_STAGES, FOOTSTEP_STAGES, IK_STAGES, LOCOMOTION_STAGES, STABILIZERS
from controllers.stacks import STACKS, build_locomotion, locomotion_names
from controllers.types import Command, ComState, Foot, FootstepPlan, Observation, Phase, Pose2, SteppingView

# (module, registry, name, dependency hint): modules whose dependencies are optional
OPTIONAL_MODULES = (
    ("controllers.ik.placo_ik", IK_STAGES, "placo", "pip install placo"),
    ("controllers.ik.lm_ik", IK_STAGES, "lm", "pip install pin (pinocchio, also brought by placo)"),
    ("controllers.mpc.herdt", LOCOMOTION_STAGES, "herdt-mpc", "pip install qpsolvers osqp daqp"),
    ("controllers.com.preview", COM_STAGES, "preview", "pip install scipy"),
    ("controllers.walk.placo_walk", LOCOMOTION_STAGES, "placo-walk", "pip install placo"),
)


def _import_optional() -> None:
    for module, registry, name, hint in OPTIONAL_MODULES:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name == module:  # not written yet in this checkout
                continue
            registry.add_unavailable(name, f"missing dependency {exc.name!r} ({hint})")


_import_optional()

__all__ = [
    "COM_STAGES",
    "FOOTSTEP_STAGES",
    "IK_STAGES",
    "LOCOMOTION_STAGES",
    "STABILIZERS",
    "STACKS",
    "Command",
    "ComStage",
    "ComState",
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
    "SteppingView",
    "build_locomotion",
    "locomotion_names",
]
