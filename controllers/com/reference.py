"""The COM reference a COM stage integrates, and how the measured state enters it.

A COM stage computes its ZMP from a COM state (position, velocity) per horizontal axis.
Which state that is, is a *feedback scheme*:

- ``measured``: the observed COM state every cycle (the paper's closed loop; exact on the
  reduced-model plant, where the observation is the model's own state);
- ``reference``: the stage integrates its own COM-ZMP state with the ZMP it commands and
  never reads the measured one (what a position-servoed robot can follow);
- ``blend``: the reference, pulled towards the measured state by ``blend_gain`` per cycle;
- ``admittance``: the reference as in ``reference``, and the COM target given to the IK
  offset by ``o``, driven by the error between the desired ZMP of the previous cycle and
  the measured one (the CoP) and leaking back to zero::

      d o / dt = -k (p_zmp_desired - p_zmp_measured) - c o

  (``k = admittance_gain`` [1/s], ``c = admittance_leak`` [1/s]). With position-servoed
  joints, moving the COM target back accelerates the COM back, which moves the CoP
  forward: the offset pushes the CoP towards the desired ZMP. The law itself still sees
  the reference state, so the correction cannot be amplified by the law's gain near
  touchdown (about ``1 / (zeta T)`` on the capture point).

Why not ``measured`` on a robot: with position-servoed joints, a COM target equal to the
measured state integrated one cycle ahead leaves the servos no error to act on, and the
commanded and measured COM drift apart; near touchdown the law amplifies any mismatch.

The reference is integrated exactly (:class:`~controllers.lipm.LipmStepper`) with the
commanded ZMP; it (plus the admittance offset) is the COM target given to the IK.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from controllers.lipm import LipmStepper
from controllers.params import param
from controllers.types import Observation

FEEDBACK_SCHEMES = ("measured", "reference", "blend", "admittance")


@dataclass(frozen=True)
class FeedbackParams:
    """The feedback settings of a :class:`ComReference`, for a stage's parameters to inherit."""

    feedback: str = param("measured", "-", "COM state entering the law", choices=FEEDBACK_SCHEMES)
    blend_gain: float = param(
        0.02, "-", "share of the measured-minus-reference error removed per cycle (blend)", ge=0.0, le=1.0
    )
    admittance_gain: float = param(
        0.5, "1/s", "gain k of the COM-target offset driven by desired-ZMP minus CoP (admittance)", ge=0.0
    )
    admittance_leak: float = param(
        2.0, "1/s", "rate at which the admittance offset decays back to zero", ge=0.0, le=100.0
    )
    admittance_limit: float = param(0.02, "m", "bound on each component of the admittance offset", gt=0.0)


class ComReference:
    """Reference COM state (x, y, vx, vy) with a feedback scheme.

    Args:
        scheme: one of :data:`FEEDBACK_SCHEMES`.
        zeta: LIPM natural frequency [1/s].
        dt: control cycle [s].
        blend_gain: share of the measured-minus-reference error removed per cycle.
        admittance_gain: gain k of the ZMP-error-driven COM offset [1/s].
        admittance_leak: rate c at which the offset decays [1/s].
        admittance_limit: bound on each component of the offset [m].

    Raises:
        ValueError: unknown scheme (the message lists the valid ones).
    """

    __slots__ = (
        "scheme", "blend_gain", "admittance_gain", "admittance_leak", "admittance_limit",
        "_lipm", "_dt", "x", "y", "vx", "vy", "offset_x", "offset_y", "_zmp",
    )  # fmt: skip

    def __init__(
        self,
        scheme: str,
        zeta: float,
        dt: float,
        blend_gain: float = 0.02,
        admittance_gain: float = 0.5,
        admittance_leak: float = 2.0,
        admittance_limit: float = 0.02,
    ) -> None:
        if scheme not in FEEDBACK_SCHEMES:
            raise ValueError(f"unknown feedback scheme {scheme!r}; valid: {', '.join(FEEDBACK_SCHEMES)}")
        self.scheme = scheme
        self.blend_gain = blend_gain
        self.admittance_gain = admittance_gain
        self.admittance_leak = admittance_leak
        self.admittance_limit = admittance_limit
        self._lipm = LipmStepper(zeta, dt)
        self._dt = dt
        self.x = self.y = self.vx = self.vy = 0.0
        self.offset_x = self.offset_y = 0.0
        self._zmp: tuple[float, float] | None = None

    @classmethod
    def from_params(cls, params: Any, zeta: float, dt: float) -> ComReference:
        """A reference with the feedback settings of ``params`` (e.g. a :class:`FeedbackParams`)."""
        return cls(
            params.feedback,
            zeta,
            dt,
            params.blend_gain,
            params.admittance_gain,
            params.admittance_leak,
            params.admittance_limit,
        )

    def reset(self, obs: Observation) -> None:
        """Start from the measured state, with no offset."""
        self.x, self.y = obs.p_world_com[0], obs.p_world_com[1]
        self.vx, self.vy = obs.v_world_com[0], obs.v_world_com[1]
        self.offset_x = self.offset_y = 0.0
        self._zmp = None

    def update(self, obs: Observation) -> None:
        """Fold the measured state in, per the scheme (call once per cycle, first)."""
        if self.scheme == "measured":
            self.x, self.y = obs.p_world_com[0], obs.p_world_com[1]
            self.vx, self.vy = obs.v_world_com[0], obs.v_world_com[1]
        elif self.scheme == "admittance":
            measured = obs.p_world_zmp
            desired = self._zmp
            dt = self._dt
            leak = 1.0 - self.admittance_leak * dt
            ox, oy = self.offset_x * leak, self.offset_y * leak
            if measured is not None and desired is not None:
                k = self.admittance_gain * dt
                ox -= k * (desired[0] - measured[0])
                oy -= k * (desired[1] - measured[1])
            limit = self.admittance_limit
            self.offset_x = limit if ox > limit else -limit if ox < -limit else ox
            self.offset_y = limit if oy > limit else -limit if oy < -limit else oy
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
        self._zmp = zmp

    def com_target(self) -> tuple[float, float]:
        """Horizontal COM target for the IK [m]: the reference plus the admittance offset."""
        return self.x + self.offset_x, self.y + self.offset_y
