"""The COM reference a COM stage integrates, and how the measured state enters it.

A COM stage computes its ZMP from a COM state (position, velocity) per horizontal axis.
Which state that is, is a *feedback scheme*:

- ``measured``: the observed COM state every cycle (the paper's closed loop; exact on the
  reduced-model plant, where the observation is the model's own state);
- ``reference``: the stage integrates its own COM-ZMP state with the ZMP it commands and
  never reads the measured one (what a position-servoed robot can follow);
- ``blend``: the reference, pulled towards the measured state by ``blend_gain`` per cycle.

The reference is integrated exactly (:class:`~controllers.lipm.LipmStepper`) with the
commanded ZMP; it is the COM target given to the IK.
"""

from __future__ import annotations

from controllers.lipm import LipmStepper
from controllers.types import Observation

FEEDBACK_SCHEMES = ("measured", "reference", "blend")


class ComReference:
    """Reference COM state (x, y, vx, vy) with a feedback scheme.

    Args:
        scheme: one of :data:`FEEDBACK_SCHEMES`.
        zeta: LIPM natural frequency [1/s].
        dt: control cycle [s].
        blend_gain: share of the measured-minus-reference error removed per cycle.
    """

    __slots__ = ("scheme", "blend_gain", "_lipm", "x", "y", "vx", "vy")

    def __init__(self, scheme: str, zeta: float, dt: float, blend_gain: float = 0.02) -> None:
        self.scheme = scheme
        self.blend_gain = blend_gain
        self._lipm = LipmStepper(zeta, dt)
        self.x = self.y = self.vx = self.vy = 0.0

    def reset(self, obs: Observation) -> None:
        """Start from the measured state."""
        self.x, self.y = obs.p_world_com[0], obs.p_world_com[1]
        self.vx, self.vy = obs.v_world_com[0], obs.v_world_com[1]

    def update(self, obs: Observation) -> None:
        """Fold the measured state in, per the scheme (call once per cycle, first)."""
        if self.scheme == "measured":
            self.reset(obs)
        elif self.scheme == "blend":
            k = self.blend_gain
            self.x += k * (obs.p_world_com[0] - self.x)
            self.y += k * (obs.p_world_com[1] - self.y)
            self.vx += k * (obs.v_world_com[0] - self.vx)
            self.vy += k * (obs.v_world_com[1] - self.vy)

    def capture_point(self) -> tuple[float, float]:
        """Capture point of the reference state [m]."""
        zeta = self._lipm.zeta
        return self.x + self.vx / zeta, self.y + self.vy / zeta

    def integrate(self, zmp: tuple[float, float]) -> None:
        """Advance the reference one cycle with the commanded ZMP held constant."""
        self.x, self.vx = self._lipm.step(self.x, self.vx, zmp[0])
        self.y, self.vy = self._lipm.step(self.y, self.vy, zmp[1])

    def com_target(self) -> tuple[float, float]:
        """Horizontal COM target for the IK [m]."""
        return self.x, self.y
