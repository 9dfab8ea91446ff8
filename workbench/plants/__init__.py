"""Plants (simulators) behind one interface, registered by name."""

import importlib

from workbench.plants import lipm as _lipm  # noqa: F401 - registers
from workbench.plants.base import PLANTS, FallStatus, Plant

# (module, plant, install hint): plants whose simulator is an optional dependency
OPTIONAL_PLANTS = (
    ("workbench.plants.pybullet_plant", "pybullet", "pip install pybullet placo"),
    ("workbench.plants.mujoco_plant", "mujoco", 'pip install -e ".[mujoco]"'),
)
for _module, _name, _hint in OPTIONAL_PLANTS:
    try:
        importlib.import_module(_module)
    except ModuleNotFoundError as _exc:
        if _exc.name != _module:
            PLANTS.add_unavailable(_name, f"missing dependency {_exc.name!r} ({_hint})")

__all__ = ["PLANTS", "FallStatus", "Plant"]
