"""Plants (simulators) behind one interface, registered by name."""

import importlib

from workbench.plants import lipm as _lipm  # noqa: F401 - registers
from workbench.plants.base import PLANTS, FallStatus, Plant

try:
    importlib.import_module("workbench.plants.pybullet_plant")
except ModuleNotFoundError as _exc:
    if _exc.name != "workbench.plants.pybullet_plant":
        PLANTS.add_unavailable("pybullet", f"missing dependency {_exc.name!r} (pip install pybullet placo)")

__all__ = ["PLANTS", "FallStatus", "Plant"]
