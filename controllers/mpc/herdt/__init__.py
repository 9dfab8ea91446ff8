"""Herdt et al. 2010: walking MPC with automatic footstep placement (the ``herdt-mpc`` stage).

Per horizontal axis the LIPM with jerk input (:mod:`controllers.mpc.prediction`), sampled on
the step's grid (``sampling_period``, ``horizon`` samples). Decision variables: the jerks and
the positions of the previewed footsteps that support a sample of the horizon; the solver
sees them through an exact, better-conditioned change of variables (the COM-ZMP offsets at
the samples). Cost::

    alpha/2 sum w_j |v_j - v_ref_j|^2 + beta/2 sum w_j |z_j - r_j|^2 + gamma/2 sum w_j |u_j|^2

(``v`` the tracked COM velocity, ``z`` the ZMP, ``r`` the centre of the supporting sole,
``w_j`` a sample's interval over the period). Constraints, linear because every yaw is fixed
before the QP: the ZMP of each sample inside its supporting sole (the hull of both soles in
the current double support), shrunk by ``zmp_margin``; each footstep inside the allowable
stepping region relative to the previous one. The velocity reference comes from the goal by
a saturated proportional law previewed over the horizon. A solve re-plans at least every
``replan_period``; between solves the reference is the LIPM under the planned jerk, and the
command is its ZMP at mid-cycle. The plan starts from the stabilizer's COM state: the
measured one (restarted at each solve, the original) or a reference followed every cycle.
The stage plans in the world of the feet it put down (the IK's); while walking, the goal is
moved there with the support foot, from its measured to its placed pose.

Modules: :mod:`~controllers.mpc.herdt.params` (the parameters, Herdt's defaults),
:mod:`~controllers.mpc.herdt.problem` (the QP of one solve: the formulation and its build),
:mod:`~controllers.mpc.herdt.support` (what holds the ZMP at each sample, the previewed
footsteps), :mod:`~controllers.mpc.herdt.terms` (what the build computes once and caches),
:mod:`~controllers.mpc.herdt.reference` (velocity and yaw references),
:mod:`~controllers.mpc.herdt.buffers` (what is kept between cycles) and
:mod:`~controllers.mpc.herdt.stage` (the stage). The choices made and how they were measured
are in ``docs/design/herdt-mpc.md``.
"""

from controllers.mpc.herdt.params import HerdtMpcParams
from controllers.mpc.herdt.problem import HerdtQp, build_qp, mean_velocity_map, window_reference
from controllers.mpc.herdt.reference import Reference, preview_reference, saturate_body
from controllers.mpc.herdt.stage import STAND, WALK, HerdtMpc
from controllers.mpc.herdt.support import FootRef, SampleSupport, StepPreview, SupportPlan
from controllers.mpc.herdt.terms import OBJECTIVE_SCALE, offset_map

__all__ = [
    "OBJECTIVE_SCALE",
    "STAND",
    "WALK",
    "FootRef",
    "HerdtMpc",
    "HerdtMpcParams",
    "HerdtQp",
    "Reference",
    "SampleSupport",
    "StepPreview",
    "SupportPlan",
    "build_qp",
    "mean_velocity_map",
    "offset_map",
    "preview_reference",
    "saturate_body",
    "window_reference",
]
