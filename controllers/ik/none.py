"""The ``none`` IK stage: for plants that take the locomotion command itself."""

from __future__ import annotations

import numpy as np

from controllers.base import IkStage
from controllers.registry import IK_STAGES
from controllers.types import Command, Observation


@IK_STAGES.register("none")
class NoIk(IkStage):
    """No inverse kinematics: the plant (e.g. ``lipm``) consumes the command directly."""

    summary = "no IK; the plant takes the COM/ZMP and feet command itself"
    produces_joint_targets = False

    def solve(self, command: Command, obs: Observation) -> np.ndarray | None:
        return None
