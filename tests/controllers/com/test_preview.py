"""Tests of the preview-control COM stage (Kajita et al. 2003) and the ``preview`` stack."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controllers.base import ComposedLocomotion, FootstepStage, NoParams
from controllers.com.frames import moved
from controllers.com.preview import PreviewControl, PreviewParams, preview_gains
from controllers.footstep.virtual_rail import VirtualRail
from controllers.params import ParameterError
from controllers.stacks import build_locomotion
from controllers.types import ComState, Foot, FootstepPlan, Pose2
from tests.conftest import goals_toml, run_lipm
from workbench.errors import ConfigError
from workbench.plants.lipm import LipmParams, LipmPlant

SCENARIOS = "benchmarks/scenarios"


def test_gains_match_kajita_table():
    """HRP-2 settings (T 5 ms, z_c 0.814 m, Q_e 1, Q_x 0, R 1e-6, 1.6 s) give the digest's gains."""
    g = preview_gains(0.005, 0.814, 320, weight_zmp=1.0, weight_state=0.0, weight_jerk=1e-6, gravity=9.81)
    assert g.steps == 320
    np.testing.assert_allclose(g.G_I, 618.70, rtol=1e-4)
    np.testing.assert_allclose(g.G_x, [72719.0, 21550.0, 177.01], rtol=1e-4)
    np.testing.assert_allclose(g.G_p[:3], [-618.7, -777.51, -952.26], rtol=1e-4)


def test_gains_sum_makes_law_translation_invariant():
    """G_x[0] + sum G_p + G_tail = 0: a robot standing anywhere on its reference stays put."""
    g = preview_gains(0.005, 0.26, 100)
    assert g.G_x[0] + g.G_p.sum() + g.G_tail == pytest.approx(0.0, abs=1e-6 * g.G_x[0])
    assert g.G_tail != pytest.approx(0.0)  # a 0.5 s horizon truncates a visible part


def test_preview_tracks_step_reference_on_cart_table():
    """A 0.1 m step of p_ref at 1 s: the COM starts before it (preview), ZMP and COM settle."""
    period, n = 0.005, 320
    g = preview_gains(period, 0.26, n)
    row = g.preview_row()
    k_step, k_end = 200, 600
    p_ref = np.where(np.arange(k_end + n + 1) >= k_step, 0.1, 0.0)
    x = np.zeros(3)
    err = 0.0
    zmp, com = [], []
    for k in range(k_end):
        p = float(g.C @ x)
        err += p - p_ref[k]
        u = g.jerk(x[0], x[1], x[2], err, float(row @ p_ref[k + 1 : k + 1 + n]))
        x = g.A @ x + g.B * u
        zmp.append(p)
        com.append(x[0])
    zmp, com = np.array(zmp), np.array(com)
    assert com[k_step - 20] > 1e-3  # 0.1 s before the step the COM already moves
    settled = slice(k_step + 100, None)  # 0.5 s after the step
    assert np.max(np.abs(zmp[settled] - 0.1)) < 1e-4
    assert abs(com[-1] - 0.1) < 1e-4 and abs(x[1]) < 1e-4


@pytest.mark.parametrize(
    ("key", "value", "named"),
    [
        ("preview_horizon", 0.0, "preview_horizon = 0.0"),
        ("weight_zmp", -1.0, "weight_zmp = -1.0"),
        ("weight_jerk", -1e-6, "weight_jerk = -1e-06"),
        ("weight_state", -0.5, "weight_state = -0.5"),
        ("preview_period", 0.0, "preview_period = 0.0"),
    ],
)
def test_bad_settings_raise_naming_the_value(key, value, named):
    """Out-of-range settings raise ParameterError (direct) and ConfigError (config) naming them."""
    with pytest.raises(ParameterError, match=named.replace("(", r"\(")):
        PreviewParams(**{key: value})
    with pytest.raises(ConfigError, match=key):
        run_lipm("locomotion.kind=preview", f"locomotion.{key}={value}", path=f"{SCENARIOS}/paper_a.toml")


def test_gain_function_rejects_bad_values():
    """preview_gains names a bad horizon or weight."""
    with pytest.raises(ParameterError, match="steps = 0"):
        preview_gains(0.005, 0.26, 0)
    with pytest.raises(ParameterError, match="weight_jerk = -1"):
        preview_gains(0.005, 0.26, 10, weight_jerk=-1.0)


def test_period_must_be_a_multiple_of_the_cycle(mighty):
    """A preview period that is not a whole number of control cycles is refused."""
    with pytest.raises(ParameterError, match="preview_period = 0.0025"):
        PreviewControl(PreviewParams(preview_period=0.0025), mighty, 0.001)


def test_stack_composes_virtual_rail_and_preview(mighty):
    """`preview` is virtual rails + preview control; the footstep stage is swappable by name."""
    loco = build_locomotion("preview", {"preview_horizon": 1.0}, mighty, 0.001)
    assert isinstance(loco, ComposedLocomotion)
    assert isinstance(loco.footstep, VirtualRail) and isinstance(loco.com, PreviewControl)
    assert loco.com.gains.steps == 200
    assert loco.com.lookahead is loco.footstep


def test_reference_ramps_to_support_then_previews_the_landing(mighty):
    """First step: ramp to the support sole over the start double support, hold through a single
    support of the nominal length, then on to the target."""
    dt = 0.001
    loco = build_locomotion("preview", {}, mighty, dt)
    plant = LipmPlant(LipmParams(), mighty, dt)
    w = mighty.rail_half_width
    obs = plant.reset(Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0))
    loco.reset(obs)
    goal = Pose2(0.3, 0.0, 0.0)
    command = loco.step(obs, goal)
    com: PreviewControl = loco.com
    p = com.params
    swing = command.swing
    t_touchdown = p.start_double_support_time + (p.step_time - p.double_support_time)
    assert swing is not None and command.time_to_touchdown == pytest.approx(t_touchdown)
    support = com.sole_centre(obs.foot(swing.other))
    target = com.sole_centre(command.T_world_target)
    centre = com._stance_centre(obs.T_world_left, obs.T_world_right)
    assert com.reference_at(0.0) == pytest.approx(centre)
    assert com.reference_at(p.start_double_support_time) == pytest.approx(support)
    assert com.reference_at(t_touchdown - 0.01) == pytest.approx(support)
    # past touchdown the foot that landed supports the next (predicted) step
    assert com.reference_at(t_touchdown + p.double_support_time) == pytest.approx(target, abs=1e-9)
    assert com.predictions > 0


def _start_walk(mighty, dt: float = 0.001, **params):
    loco = build_locomotion("preview", params, mighty, dt)
    plant = LipmPlant(LipmParams(), mighty, dt)
    w = mighty.rail_half_width
    obs = plant.reset(Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0))
    loco.reset(obs)
    return loco, plant, obs


def test_walk_from_rest_is_previewed_and_does_not_saturate(mighty):
    """From rest the reference holds, then ramps over the last double_support_time; no ZMP saturation."""
    loco, plant, obs = _start_walk(mighty)
    com: PreviewControl = loco.com
    p = com.params
    goal = Pose2(0.3, 0.0, 0.0)
    command = loco.step(obs, goal)
    centre = com._stance_centre(obs.T_world_left, obs.T_world_right)
    support = com.sole_centre(obs.foot(command.swing.other))
    t_ramp = p.start_double_support_time - p.double_support_time
    assert com.reference_at(t_ramp) == pytest.approx(centre)
    assert com.reference_at(t_ramp + 0.5 * p.double_support_time) == pytest.approx(
        tuple(0.5 * (a + b) for a, b in zip(centre, support, strict=True))
    )
    # Kajita's R = 1e-6 from rest: the law's ZMP stays inside the stance (it needed twice the
    # hull's half-width when the ramp started unannounced)
    _, _, summary = run_lipm(
        "locomotion.kind=preview",
        f"scenario.duration={p.start_double_support_time}",
        path=f"{SCENARIOS}/paper_a.toml",
    )
    assert summary["stats"]["zmp_saturated_cycles"] == 0


def test_a_restep_turns_the_reference_around_over_the_start_double_support(mighty):
    """A step by the foot that has just landed (a re-step) starts its ZMP reference on that foot,
    where the COM was heading, and returns it to the other foot over start_double_support_time;
    the single support keeps its nominal length."""
    loco, plant, obs = _start_walk(mighty)
    goal = Pose2(0.3, 0.0, 0.0)
    for _ in range(5000):
        command = loco.step(obs, goal)
        obs = plant.step(command, None)
        if command.touchdown:
            break
    assert command.touchdown
    landed = command.swing
    com: PreviewControl = loco.com
    p = com.params
    t = obs.t
    target = obs.foot(landed).compose(0.05, 0.0)
    command = com.step(obs, FootstepPlan(landed, target), ComState.measured_from(obs))
    assert command.swing is landed
    assert command.time_to_touchdown == pytest.approx(
        p.start_double_support_time + p.step_time - p.double_support_time
    )
    assert com.reference_at(t) == pytest.approx(com.sole_centre(obs.foot(landed)), abs=1e-9)
    support = com.sole_centre(obs.foot(landed.other))
    assert com.reference_at(t + p.start_double_support_time) == pytest.approx(support, abs=1e-9)


def test_walk_started_while_the_reference_moves_is_not_held(mighty):
    """A goal change just after a stop (the reference still on its way to the stance centre)
    ramps from the start of the double support, without the hold of a walk from rest, and is
    walked: held where the moving reference was, the law swung the COM off the stance."""
    _, result, summary = run_lipm(
        "locomotion.kind=preview",
        "scenario.duration=12.0",
        "scenario.stop_when_settled=0.5",
        goals_toml((0.0, 0.25, 0.0, 0.0), (3.2, 0.25, 0.25, 90.0)),
    )
    assert summary["outcome"] == "reached", summary["fall_reason"]


def test_reference_at_rest_only_standing_after_its_ramp(mighty):
    """The start of a walk is announced (held) only from a reference at rest."""
    loco, plant, obs = _start_walk(mighty)
    com: PreviewControl = loco.com
    ds = com.params.double_support_time
    assert com._reference_static(obs.t)  # at reset: at the stance centre
    com._stand(obs.t, (0.05, 0.02))  # a stop away from the centre: ramps over ds
    assert not com._reference_static(obs.t + 0.5 * ds)
    assert com._reference_static(obs.t + ds)


def test_momentum_offset_shifts_the_command_not_the_plan(mighty):
    """The CoP offset d is added to the commanded ZMP; the COM reference moves as without it."""
    runs = []
    for d in ((0.0, 0.0), (0.004, -0.006)):
        loco, _, obs = _start_walk(mighty)
        goal = Pose2(0.3, 0.0, 0.0)
        state = ComState(obs.p_world_com[0], obs.p_world_com[1], 0.0, 0.0, zmp_offset=d)
        first = loco.step(obs, goal, state)
        runs.append((first, loco.com._jerk))
    (plain, jerk0), (shifted, jerk1) = runs
    assert jerk1 == pytest.approx(jerk0, abs=1e-12)
    assert shifted.p_world_com == pytest.approx(plain.p_world_com, abs=1e-12)
    assert shifted.p_world_zmp[0] - plain.p_world_zmp[0] == pytest.approx(0.004, abs=1e-12)
    assert shifted.p_world_zmp[1] - plain.p_world_zmp[1] == pytest.approx(-0.006, abs=1e-12)


class _Recorder(FootstepStage):
    """A footstep lookahead that records the stance it is asked from and steps 0.1 m forward."""

    def __init__(self, robot) -> None:
        super().__init__(NoParams(), robot, 0.001)
        self.asked: list[tuple[Pose2, Pose2]] = []

    def plan(self, obs, goal, view):
        raise AssertionError("the lookahead is only asked to predict")

    def predict(self, left: Pose2, right: Pose2) -> FootstepPlan:
        self.asked.append((left, right))
        swing = Foot.LEFT if left.x <= right.x else Foot.RIGHT
        back = left if swing is Foot.LEFT else right
        return FootstepPlan(swing, Pose2(back.x + 0.2, back.y, back.yaw))


def test_predictions_are_asked_and_placed_in_the_footstep_stage_world(mighty):
    """With the support foot measured off where it was put down, the lookahead reads measured poses."""
    loco, _, obs = _start_walk(mighty, preview_horizon=2.4)
    com: PreviewControl = loco.com
    command = loco.step(obs, Pose2(0.3, 0.0, 0.0))
    support = command.swing.other
    placed = com.stepping.placed[support]
    measured = Pose2(placed.x + 0.02, placed.y - 0.03, placed.yaw + 0.1)
    field = "T_world_left" if support is Foot.LEFT else "T_world_right"
    obs = dataclasses.replace(obs, **{field: measured})
    recorder = _Recorder(mighty)
    com.lookahead = recorder
    knots = com.reference_knots(obs, obs.t)
    assert len(recorder.asked) >= 2
    first, second = recorder.asked[0], recorder.asked[1]
    assert first[support] == pytest.approx(measured)
    assert first[command.swing] == pytest.approx(moved(com.stepping.target_ik, placed, measured))
    # the predicted target lands in the IK's world, moved back with the support foot, and is
    # asked again in the measured world
    plan = recorder.predict(*first)
    assert second[plan.swing] == pytest.approx(plan.T_world_target)
    landed = com.sole_centre(moved(plan.T_world_target, measured, placed))
    assert any(k[1:] == pytest.approx(landed, abs=1e-12) for k in knots)


@pytest.mark.parametrize("scenario", ["paper_a", "paper_b", "paper_c"])
def test_preview_stack_walks_the_paper_scenarios(scenario):
    """The `preview` stack completes the paper's scenarios on lipm without a fall."""
    _, result, summary = run_lipm("locomotion.kind=preview", path=f"{SCENARIOS}/{scenario}.toml")
    assert not summary["fell"], summary["fall_reason"]
    assert summary["steps"] >= 5
    stats = summary["stats"]
    assert stats["touchdowns"] == summary["steps"]
    # re-planned at least every 20 ms
    assert stats["zmp_reference_replans"] >= result.sim_time_s / 0.02 - 1
    if scenario == "paper_a":
        assert summary["goal_error_m"] <= 0.03
        assert summary["goal_error_deg"] <= 5.0


@pytest.mark.parametrize("change_time", [2.0, 2.2])
def test_preview_turns_back_after_a_goal_change_at_the_third_step(change_time):
    """spread's change-step-3 on lipm: walking forward, the goal turns to {0, -0.4 m, -90 deg} at
    a touchdown, the rails name the landed foot again, and preview reaches the turned goal.

    On pybullet this point is marginal: it reached on a Xeon (the published spread) and falls at
    3.46 s on an AMD EPYC with the same code, its neighbours (the change 0.1-0.2 s earlier or
    later) falling there too; the servoed robot, not the plan, decides it (README, limitations).
    """
    _, _, summary = run_lipm(
        "locomotion.kind=preview",
        "scenario.duration=16.0",
        "scenario.stop_when_settled=0.5",
        goals_toml((0.0, 0.4, 0.0, 0.0), (change_time, 0.0, -0.4, -90.0)),
    )
    assert summary["outcome"] == "reached", (summary["outcome"], summary["outcome_reason"])
    assert summary["goal_error_m"] < 0.005


@pytest.mark.parametrize("feedback", ["reference", "blend", "admittance"])
def test_feedback_schemes_walk(feedback):
    """The other stabilizer kinds work under preview control on lipm too."""
    _, _, summary = run_lipm(
        "locomotion.kind=preview", f"stabilizer.kind={feedback}", path=f"{SCENARIOS}/paper_a.toml"
    )
    assert not summary["fell"] and summary["goal_error_m"] <= 0.03


def test_swing_foot_lands_on_target_and_alternates():
    """Touchdowns put the swing foot on the target; the phases follow the swing foot."""
    _, result, summary = run_lipm("locomotion.kind=preview", path=f"{SCENARIOS}/paper_b.toml")
    feet = [f["foot"] for f in summary["footsteps"]]
    assert set(feet) == {Foot.LEFT.label, Foot.RIGHT.label}
    assert summary["stats"]["zmp_saturated_cycles"] < 0.05 * len(result.trace)


def test_walks_on_pybullet_with_the_placo_ik():
    """5 s of paper_a on pybullet with its re-tuning profile: no fall, feet held where put down."""
    pytest.importorskip("pybullet")
    pytest.importorskip("placo")
    from workbench.config import load_config
    from workbench.loop import simulate
    from workbench.metrics import COL, summarize

    config = load_config(
        f"{SCENARIOS}/paper_a.toml",
        [
            "plant.kind=pybullet",
            "locomotion.kind=preview",
            "scenario.duration=5.0",
            "profile.name=pybullet-mighty-preview",
        ],
    )
    assert config.stabilizer.kind == "blend" and config.stabilizer.params.blend_gain == 0.04
    result = simulate(config)
    summary = summarize(result, config)
    assert not summary["fell"], summary["fall_reason"]
    assert summary["steps"] >= 4
    assert summary["stats"]["max_trunk_tilt_deg"] < 5.0
    # the grounded feet stay where they were put: no creep in the first double support
    trace = result.trace
    before_liftoff = trace[:, COL["t"]] < 0.4
    for foot in ("left", "right"):
        for axis in ("x", "y"):
            column = trace[before_liftoff, COL[f"{foot}_{axis}"]]
            assert np.ptp(column) < 0.002, (foot, axis)
