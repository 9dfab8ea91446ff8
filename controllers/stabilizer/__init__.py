"""The stabilizer stage, shared by every locomotion stage (see :mod:`controllers.stabilizer.base`)."""

from controllers.stabilizer import kinds as _kinds  # noqa: F401 - registers
from controllers.stabilizer.base import Stabilizer, StabilizerParams
from controllers.stabilizer.momentum import LegMomentum

__all__ = ["LegMomentum", "Stabilizer", "StabilizerParams"]
