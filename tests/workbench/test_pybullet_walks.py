"""Walks on the pybullet plant that once fell: a turn on the spot, a backward diagonal with a turn."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("pybullet")
pytest.importorskip("placo")

from controllers.stacks import locomotion_names  # noqa: E402
from workbench.config import load_config  # noqa: E402
from workbench.loop import simulate  # noqa: E402
from workbench.metrics import COL, summarize  # noqa: E402


def test_half_turn_on_the_spot_does_not_fall():
    """A 180 deg turn on the spot from standing (it fell on its first step) walks without a fall."""
    config = load_config(
        None, ["plant.kind=pybullet", "scenario.duration=8.0", "scenario.goals=[{t=0,x=0,y=0,yaw=180}]"]
    )
    result = simulate(config)
    summary = summarize(result, config)
    assert not summary["fell"], summary["fall_reason"]
    assert summary["steps"] >= 8
    # it turned on the spot: most of the half turn done, the body stayed near the origin
    assert summary["goal_error_deg"] < 30.0
    trace = result.trace
    mid_x = 0.5 * (trace[:, COL["left_x"]] + trace[:, COL["right_x"]])
    mid_y = 0.5 * (trace[:, COL["left_y"]] + trace[:, COL["right_y"]])
    assert max(abs(mid_x).max(), abs(mid_y).max()) < 0.06
    assert summary["stats"]["max_trunk_tilt_deg"] < 10.0
    assert math.isfinite(summary["zmp_tracking_rms_m"])


def test_backward_diagonal_with_quarter_turn_reaches_its_goal():
    """(-0.3, -0.3, -90 deg) from standing (it fell at 7.98 s) is reached without a fall."""
    config = load_config(
        None,
        ["plant.kind=pybullet", "scenario.duration=10.0", "scenario.goals=[{t=0,x=-0.3,y=-0.3,yaw=-90}]"],
    )
    summary = summarize(simulate(config), config)
    assert not summary["fell"], summary["fall_reason"]
    assert summary["goal_error_m"] < 0.01
    assert summary["goal_error_deg"] < 2.0
    assert summary["stats"]["max_trunk_tilt_deg"] < 10.0


def test_momentum_compensation_brings_the_cop_onto_the_desired_zmp():
    """Compensating the legs' -dL/dt/(m g) (the plant's default) cuts the ZMP RMS of a walk."""
    base = ["plant.kind=pybullet", "scenario.duration=6.0", "scenario.goals=[{t=0,x=0.4,y=0,yaw=0}]"]
    rms = {}
    for gain in (0.0, 1.0):
        config = load_config(None, [*base, f"stabilizer.momentum_gain={gain}"])
        summary = summarize(simulate(config), config)
        assert not summary["fell"], (gain, summary["fall_reason"])
        assert summary["goal_error_m"] < 0.01
        rms[gain] = summary["zmp_tracking_rms_m"]
    assert rms[1.0] < 0.75 * rms[0.0], rms
    assert rms[1.0] < 0.012, rms


@pytest.mark.parametrize("kind", ["rail-zmp", "rail-zmp-adaptive"])
def test_papers_experiment_c_is_walked(kind):
    """The late goal change of paper_c (it fell at 3.3 s with both rail stacks) is walked.

    rail-zmp needs the target moved with a slipped support foot (``target_relative``);
    rail-zmp-adaptive also the swing foot's reach in its time-aware region.
    """
    from workbench.paths import resolve_config

    config = load_config(
        resolve_config("paper_c"), ["plant.kind=pybullet", f"locomotion.kind={kind}", "scenario.duration=7.0"]
    )
    summary = summarize(simulate(config), config)
    assert not summary["fell"], summary["fall_reason"]
    assert summary["goal_reached"], (summary["goal_error_m"], summary["goal_error_deg"])


# the ZMP tracking each stack keeps on paper_a under the default pybullet profile: herdt-mpc at
# Herdt's weights plans its ZMP on the soles' margins, which the measured CoP overshoots
# (34 mm RMS measured, docs/design/stabilizer.md); the others track within 25 mm
ZMP_RMS_BOUND_M = {"herdt-mpc": 0.045}


@pytest.mark.parametrize("stack", locomotion_names())
def test_every_stack_on_paper_a_with_the_default_profile(stack):
    """Every stack reaches paper_a's goals with the shared stabilizer and its published weights."""
    from workbench.paths import resolve_config

    config = load_config(resolve_config("paper_a"), ["plant.kind=pybullet", f"locomotion.kind={stack}"])
    assert config.profile == "pybullet-mighty"
    summary = summarize(simulate(config), config)
    assert summary["outcome"] == "reached", (summary["outcome"], summary["outcome_reason"])
    assert summary["zmp_tracking_rms_m"] < ZMP_RMS_BOUND_M.get(stack, 0.025)


def test_herdt_at_its_published_step_timing_falls():
    """Herdt's 0.7 s single support falls on this robot (the profile's 0.3 s walks: the test above).

    Its pendulum multiplies a capture-point error by 74 over such a single support (the
    profile's comment); the named re-tuning pybullet-mighty-herdt is tested in test_herdt.py.
    """
    from workbench.paths import resolve_config

    overrides = ["plant.kind=pybullet", "locomotion.kind=herdt-mpc"]
    overrides.append("locomotion.herdt-mpc.single_support_time=0.7")
    config = load_config(resolve_config("paper_a"), overrides)
    assert config.locomotion["herdt-mpc"]["single_support_time"] == 0.7
    summary = summarize(simulate(config), config)
    assert summary["outcome"] == "fell"
    assert summary["fall_time_s"] < 4.0


def test_herdt_walks_forward_to_the_push_suites_goal():
    """herdt-mpc walks to (0.8 m, 0, 0) under the default profile (re-planned every 20 ms: fell at 2.3 s)."""
    config = load_config(
        None,
        [
            "plant.kind=pybullet",
            "locomotion.kind=herdt-mpc",
            "scenario.duration=10.0",
            "scenario.goals=[{t=0,x=0.8,y=0,yaw=0}]",
        ],
    )
    summary = summarize(simulate(config), config)
    assert summary["outcome"] == "reached", (summary["outcome"], summary["outcome_reason"])
    assert summary["stats"]["qp_failures"] == 0


def test_goal_change_40_ms_before_touchdown_does_not_stall():
    """A change 40 ms before a touchdown (the support foot spins) left rail-zmp waiting forever; it steps on.

    Whether the contorted robot then recovers or falls depends on round-off (PyBullet's contacts
    are chaotic): the property is that the controller does not wait forever.
    """
    config = load_config(
        None,
        [
            "scenario.duration=6.0",
            "scenario.goals=[{t=0,x=0.25,y=0,yaw=0},{t=2.36,x=0.35,y=-0.15,yaw=-45}]",
        ],
    )
    summary = summarize(simulate(config), config)
    assert summary["outcome"] != "stalled", summary["outcome_reason"]
    assert summary["stats"]["liftoffs_forced"] >= 1
    assert summary["steps"] >= 4


@pytest.mark.parametrize(("stack", "zmp_rms_bound_m"), [("rail-zmp", 0.012), ("preview", 0.018)])
def test_the_dcm_stabilizer_walks_paper_a(stack, zmp_rms_bound_m):
    """stabilizer.kind = dcm reaches paper_a, its CoP closer to the command than under blend.

    Under the profile's blend the ZMP RMS is 9.6 mm (rail-zmp) and 21.1 mm (preview); with the
    DCM correction 8.9 and 14.5 mm. Realised through the integrated LIPM of the COM target
    (0.6-5.3 s), or with the target offset cut where the commanded ZMP saturates (1.5-3.2 s),
    every run fell.
    """
    from workbench.paths import resolve_config

    config = load_config(
        resolve_config("paper_a"), ["plant.kind=pybullet", f"locomotion.kind={stack}", "stabilizer.kind=dcm"]
    )
    summary = summarize(simulate(config), config)
    assert summary["outcome"] == "reached", (summary["outcome"], summary["outcome_reason"])
    assert summary["zmp_tracking_rms_m"] < zmp_rms_bound_m
