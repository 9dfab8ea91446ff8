"""Plants (simulators) behind one interface, registered by name."""

from workbench.plants.base import PLANTS, Plant
from workbench.plants import lipm as _lipm  # noqa: F401 - registers

__all__ = ["PLANTS", "Plant"]
