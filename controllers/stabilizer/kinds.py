"""The stabilizer kinds: the COM state the locomotion stage plans from, and the IK's command corrected.

- ``measured``: the paper's closed loop; the plan starts from the measured state every
  cycle and the command passes through (exact on ``lipm``, where the measured state is the
  model's own).
- ``reference``: the plan starts from the last command's COM state (a position-servoed robot
  follows it); the measured state is never read.
- ``blend``: the reference pulled towards the measured state by ``blend_gain`` per cycle.
- ``admittance``: the reference, and the IK's COM target offset by ``o``, driven by the
  desired ZMP of the last cycle minus the measured CoP and leaking back to zero:
  ``do/dt = -k (z_desired - z_measured) - c o``. Moving the COM target back accelerates the
  COM back, which moves the CoP forward.
- ``dcm``: DCM tracking (Englsberger et al. 2015; Kajita et al. 2010). The plan starts from the
  reference pulled towards the measured state as in ``blend``; the commanded ZMP is the
  locomotion stage's plus a gain times the measured DCM minus the reference's,
  ``z_c = z + K (xi_m - xi_r)``, saturated into the support polygon (the command's ZMP: what
  the trace compares with the CoP and the foot damping presses towards). A position-servoed
  robot realises the correction through its COM target, the reference moved by
  ``-G (xi_m - xi_r)`` (``target_gain``, bounded): a target moved back when the measured DCM
  runs ahead is an ankle torque of the servos that moves the CoP forward. The offset is not
  cut where ``z_c`` saturates: cut there, the correction only ever acted inwards in a single
  support whose ZMP sits on the sole's edge, and every run fell (``docs/design/stabilizer.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

from controllers.geometry import clip_to_sole, project, shrunk_sole, support_polygon
from controllers.params import param
from controllers.registry import STABILIZERS
from controllers.stabilizer.base import Stabilizer, StabilizerParams
from controllers.types import Command, ComState, Observation
from robots import RobotDescription


class MeasuredStabilizer(Stabilizer):
    """The paper's closed loop: the plan starts from the measured state, the command passes through."""

    summary = "the plan starts from the measured COM state every cycle (the paper's loop; exact on lipm)"

    def plan_from(self, obs: Observation) -> ComState:
        return self.measured(obs)[0]


class ReferenceStabilizer(Stabilizer):
    """The plan starts from the last command's COM state; the measured state is never read."""

    summary = "the plan starts from the last command's COM state (open loop on a servoed robot)"
    reads_measured = False

    def plan_from(self, obs: Observation) -> ComState:
        return self.reference


@dataclass(frozen=True)
class BlendParams(StabilizerParams):
    """Parameters of the ``blend`` stabilizer."""

    blend_gain: float = param(
        0.02, "-", "share of the measured-minus-reference error removed per cycle", ge=0.0, le=1.0
    )


class BlendStabilizer(Stabilizer):
    """The reference pulled towards the measured state by a share per cycle."""

    Params = BlendParams
    summary = "the reference pulled towards the measured COM state by blend_gain per cycle"

    def plan_from(self, obs: Observation) -> ComState:
        m, _ = self.measured(obs)
        self.reference = _pulled(self.reference, m, self.params.blend_gain)
        return self.reference


@dataclass(frozen=True)
class AdmittanceParams(StabilizerParams):
    """Parameters of the ``admittance`` stabilizer."""

    admittance_gain: float = param(
        0.5, "1/s", "gain k of the COM-target offset driven by desired-ZMP minus CoP", ge=0.0
    )
    admittance_leak: float = param(
        2.0, "1/s", "rate c at which the offset decays back to zero", ge=0.0, le=100.0
    )
    admittance_limit: float = param(0.02, "m", "bound on each component of the offset", gt=0.0)


class AdmittanceStabilizer(Stabilizer):
    """The reference, and the COM target offset by the integrated desired-ZMP minus CoP error."""

    Params = AdmittanceParams
    summary = "COM-target offset driven by desired ZMP minus measured CoP, on the reference"

    def reset(self, obs: Observation) -> None:
        super().reset(obs)
        self.admittance = (0.0, 0.0)
        self._desired: tuple[float, float] | None = None

    def plan_from(self, obs: Observation) -> ComState:
        _, cop = self.measured(obs)
        p, dt = self.params, self.dt
        leak = 1.0 - p.admittance_leak * dt
        ox, oy = self.admittance[0] * leak, self.admittance[1] * leak
        desired = self._desired
        if cop is not None and desired is not None:
            k = p.admittance_gain * dt
            ox -= k * (desired[0] - cop[0])
            oy -= k * (desired[1] - cop[1])
        limit = p.admittance_limit
        self.admittance = (max(-limit, min(limit, ox)), max(-limit, min(limit, oy)))
        return self.reference

    def correct(self, command: Command, obs: Observation) -> tuple[tuple[float, float], tuple[float, float]]:
        self._desired = command.p_world_zmp
        r, (ox, oy) = self.reference, self.admittance
        return (r.x + ox, r.y + oy), command.p_world_zmp


@dataclass(frozen=True)
class DcmParams(StabilizerParams):
    """Parameters of the ``dcm`` stabilizer."""

    dcm_gain: float = param(
        2.0,
        "-",
        "K in the commanded ZMP z_c = z + K (xi_measured - xi_reference) (a CoP at z_c: decay zeta (K - 1))",
        gt=1.0,
    )
    dcm_filter_time: float = param(
        0.01, "s", "time constant of the low-pass filter on the measured-minus-reference DCM", ge=0.0
    )
    zmp_margin: float = param(
        0.005, "m", "the commanded ZMP is saturated this far inside the soles of the support polygon", ge=0.0
    )
    target_gain: float = param(
        0.1,
        "m/m",
        "G: the COM target is the reference moved by -G (xi_measured - xi_reference)",
        ge=0.0,
    )
    correction_limit: float = param(
        0.03, "m", "bound on each component of the COM target's offset from the reference", gt=0.0
    )
    blend_gain: float = param(
        0.02,
        "-",
        "share of the measured-minus-reference error removed from the planning state per cycle",
        ge=0.0,
        le=1.0,
    )


class DcmStabilizer(Stabilizer):
    """DCM tracking: the commanded ZMP corrects the measured DCM error, realised through the COM target."""

    Params = DcmParams
    summary = "DCM tracking z_c = z + K (xi_m - xi_r); the COM target moved by -G (xi_m - xi_r)"

    def __init__(self, params: DcmParams, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        self._sole = shrunk_sole(robot.sole, params.zmp_margin, "stabilizer.zmp_margin")
        self._share = 1.0 if params.dcm_filter_time == 0.0 else min(1.0, dt / params.dcm_filter_time)

    def reset(self, obs: Observation) -> None:
        super().reset(obs)
        self.error = (0.0, 0.0)  # filtered measured-minus-reference DCM [m]

    def plan_from(self, obs: Observation) -> ComState:
        m, _ = self.measured(obs)
        zeta = self.zeta
        mx, my = m.capture_point(zeta)
        r = self.reference
        rx, ry = r.capture_point(zeta)
        a = self._share
        ex, ey = self.error
        self.error = (ex + a * (mx - rx - ex), ey + a * (my - ry - ey))
        k = self.params.blend_gain
        if k > 0.0:
            self.reference = _pulled(r, m, k)
        return self.reference

    def correct(self, command: Command, obs: Observation) -> tuple[tuple[float, float], tuple[float, float]]:
        p = self.params
        K = p.dcm_gain
        zx, zy = command.p_world_zmp
        zx, zy = zx + K * self.error[0], zy + K * self.error[1]
        support = command.phase.support
        if support is None:
            zmp = project(support_polygon(command.T_world_left, command.T_world_right, self._sole), zx, zy)
        else:
            zmp = clip_to_sole(command.foot(support), self._sole, zx, zy)
        g, limit, r = p.target_gain, p.correction_limit, self.reference
        ox = max(-limit, min(limit, -g * self.error[0]))
        oy = max(-limit, min(limit, -g * self.error[1]))
        return (r.x + ox, r.y + oy), zmp


def _pulled(reference: ComState, measured: ComState, share: float) -> ComState:
    """``reference`` moved ``share`` of the way towards ``measured`` (position and velocity)."""
    r, m, k = reference, measured, share
    return ComState(
        r.x + k * (m.x - r.x), r.y + k * (m.y - r.y), r.vx + k * (m.vx - r.vx), r.vy + k * (m.vy - r.vy)
    )


# registered after their definitions, not by a class decorator: a decorated class is not a native
# class when this module is compiled (workbench compile)
for _name, _kind in (
    ("measured", MeasuredStabilizer),
    ("reference", ReferenceStabilizer),
    ("blend", BlendStabilizer),
    ("admittance", AdmittanceStabilizer),
    ("dcm", DcmStabilizer),
):
    STABILIZERS.register(_name)(_kind)
