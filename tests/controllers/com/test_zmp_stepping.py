"""Tests of the ZMP-stepping COM stage: laws (11) and (16) and the step sequence."""

from __future__ import annotations

import math

import pytest

from controllers.com.zmp_stepping import ZmpStepping, ZmpSteppingParams, min_acceleration_step, zmp_law
from controllers.params import ParameterError
from controllers.types import Foot, FootstepPlan, Pose2
from workbench.plants.lipm import LipmParams, LipmPlant


def test_zmp_law_matches_paper_form():
    """The overflow-safe form equals eq. (11) as printed, where the latter does not overflow."""
    zeta, T = 6.14, 0.5
    xi, p, s = 0.03, -0.06, 0.07
    x_cp, x_sp = xi - p, s - p
    e = math.exp(zeta * T)
    printed = p - 2.0 * e / (1.0 - e * e) * (e * x_cp - x_sp)
    assert zmp_law(xi, p, s, zeta, T) == pytest.approx(printed, rel=1e-12)


def test_zmp_law_does_not_overflow():
    """For a very long remaining time the law tends to the capture-point regulator."""
    assert zmp_law(0.1, 0.0, 0.2, 6.0, 1e4) == pytest.approx(0.2)


def test_zmp_law_reaches_target_with_exact_solution():
    """Applied continuously (fine steps) the law drives the capture point onto the target."""
    zeta, T, dt = 6.0, 0.6, 1e-5
    xi, p, s = 0.0, 0.05, 0.12
    t = 0.0
    while t < T - 1e-12:
        z = zmp_law(xi, p, s, zeta, T - t)
        xi += zeta * (xi - z) * dt
        t += dt
    assert xi == pytest.approx(s, abs=1e-4)


def test_min_acceleration_step_lands_at_rest():
    """Eq. (16) sampled at 1 ms reaches the target with zero velocity, whatever the start."""
    for x0, v0, target in ((0.0, 0.0, 0.1), (0.02, 0.3, -0.05), (-0.1, -0.2, 0.0)):
        x, v, remaining, dt = x0, v0, 0.5, 0.001
        while remaining > 1e-12:
            x, v = min_acceleration_step(x, v, target, remaining, dt)
            remaining -= dt
        assert x == pytest.approx(target, abs=1e-9)
        assert v == pytest.approx(0.0, abs=1e-9)


def test_min_acceleration_initial_acceleration_is_eq16():
    """The cubic's initial acceleration is 6/T ((x_d - x)/T - 2 v / 3)."""
    x, v, target, T, h = 0.01, 0.2, 0.08, 0.4, 1e-6
    _, v1 = min_acceleration_step(x, v, target, T, h)
    assert (v1 - v) / h == pytest.approx(6.0 / T * ((target - x) / T - 2.0 * v / 3.0), rel=1e-4)


def _one_step(mighty, target: Pose2, swing: Foot):
    """Run a single step of ZmpStepping on the lipm plant; returns states at touchdown."""
    dt = 0.001
    w = mighty.rail_half_width
    plant = LipmPlant(LipmParams(), mighty, dt)
    obs = plant.reset(Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0))
    stage = ZmpStepping(ZmpSteppingParams(), mighty, dt)
    stage.reset(obs)
    plan = FootstepPlan(swing, target, 1.0)
    for _ in range(2000):
        command = stage.step(obs, plan)
        obs = plant.step(command, None)
        if command.touchdown:
            return stage, plant, obs, command
    raise AssertionError("no touchdown")


def test_capture_point_lands_on_target_without_saturation(mighty):
    """Eq. (11) in closed loop on lipm puts the capture point on the target within 1 mm."""
    w = mighty.rail_half_width
    target = Pose2(0.05, w, 0.0)
    stage, plant, obs, command = _one_step(mighty, target, Foot.LEFT)
    assert stage.stats()["zmp_saturated_cycles"] == 0
    cx, cy = stage.sole_centre(target)
    zeta = mighty.zeta
    xi = (obs.p_world_com[0] + obs.v_world_com[0] / zeta, obs.p_world_com[1] + obs.v_world_com[1] / zeta)
    assert math.hypot(xi[0] - cx, xi[1] - cy) < 1e-3
    assert obs.T_world_left == pytest.approx(target, abs=1e-9)


def test_step_takes_the_step_time(mighty):
    """Touchdown happens T = step_time after the step starts when lift-off is early enough."""
    _, plant, obs, _ = _one_step(mighty, Pose2(0.05, mighty.rail_half_width, 0.0), Foot.LEFT)
    assert obs.t == pytest.approx(0.8, abs=1.5e-3)


def test_swing_foot_lifts_and_lands(mighty):
    """The swing foot rises to the swing height and lands at height 0 on its target."""
    dt = 0.001
    w = mighty.rail_half_width
    plant = LipmPlant(LipmParams(), mighty, dt)
    obs = plant.reset(Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0))
    stage = ZmpStepping(ZmpSteppingParams(), mighty, dt)
    stage.reset(obs)
    target = Pose2(0.06, -w - 0.02, math.radians(-10.0))
    plan = FootstepPlan(Foot.RIGHT, target, 1.0)
    heights = []
    while True:
        command = stage.step(obs, plan)
        obs = plant.step(command, None)
        heights.append(obs.z_right)
        if command.touchdown:
            break
    assert max(heights) == pytest.approx(mighty.swing_height, rel=0.01)
    assert obs.z_right == 0.0 and obs.contact_right
    assert obs.T_world_right == pytest.approx(target, abs=1e-9)


@pytest.mark.parametrize(
    "kwargs",
    [{"step_time": -0.8}, {"step_time": 0.0}, {"min_swing_time": 0.9}, {"standing_gain": 0.5}],
)
def test_bad_parameters_are_rejected(kwargs):
    """Non-positive or inconsistent times and gains raise a ParameterError naming them."""
    from controllers.params import build_params

    with pytest.raises(ParameterError) as info:
        build_params(ZmpSteppingParams, kwargs, "locomotion")
    assert next(iter(kwargs)) in str(info.value)


def test_feet_on_the_ground_are_commanded_where_they_were_put_down(mighty):
    """A loaded foot's command stays where it landed, whatever its measured pose says."""
    from dataclasses import replace

    dt = 0.001
    w = mighty.rail_half_width
    plant = LipmPlant(LipmParams(), mighty, dt)
    obs = plant.reset(Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0))
    # the target as given (not moved with the measured support foot, see the slip tests)
    stage = ZmpStepping(ZmpSteppingParams(target_relative=False), mighty, dt)
    stage.reset(obs)
    target = Pose2(0.05, -w, 0.0)
    plan = FootstepPlan(Foot.RIGHT, target, 1.0)
    while True:
        # the measured left (support) foot wobbles by 3 mm: the command must not follow it
        wobbly = replace(obs, T_world_left=Pose2(0.003 * math.sin(200.0 * obs.t), w, 0.0))
        command = stage.step(wobbly, plan)
        assert command.T_world_left == Pose2(0.0, w, 0.0)
        obs = plant.step(command, None)
        if command.touchdown:
            break
    # the right foot is held where it landed while the left one swings next
    moved = replace(obs, T_world_right=Pose2(0.052, -w, 0.01))
    command = stage.step(moved, FootstepPlan(Foot.LEFT, Pose2(0.1, w, 0.0), 1.0))
    assert command.T_world_right == pytest.approx(target, abs=1e-12)


def _landing_with_slipped_support(mighty, target_relative: bool):
    """Swing the left foot to a target while the measured right (support) foot has slipped
    1 cm forward, 5 mm left and 3 deg from where it was put down; returns
    (commanded landing pose, support pose measured, support pose placed, target, swing state)."""
    from dataclasses import replace

    dt, w = 0.001, mighty.rail_half_width
    plant = LipmPlant(LipmParams(), mighty, dt)
    obs = plant.reset(Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0))
    com = ZmpStepping(ZmpSteppingParams(target_relative=target_relative), mighty, dt)
    com.reset(obs)
    placed = obs.T_world_right
    slipped = placed.compose(0.01, 0.005, math.radians(3.0))
    target = Pose2(0.08, w, 0.1)
    plan = FootstepPlan(Foot.LEFT, target, 1.0)
    state = None
    for _ in range(3000):
        command = com.step(replace(obs, T_world_right=slipped), plan)
        if command.touchdown:
            return command.T_world_left, slipped, placed, target, state
        view = com.view(None)
        state = (view.swing_pose, view.swing_rates)
        obs = plant.step(command, None)
    raise AssertionError("no touchdown")


def test_target_moves_with_the_slipped_support_foot(mighty):
    """The target is commanded where it lies relative to the support foot as measured."""
    landing, measured, placed, target, state = _landing_with_slipped_support(mighty, True)
    lx, ly = measured.inverse_apply(target.x, target.y)
    expected = placed.compose(lx, ly, target.yaw - measured.yaw)
    assert landing.x == pytest.approx(expected.x, abs=1e-9)
    assert landing.y == pytest.approx(expected.y, abs=1e-9)
    assert landing.yaw == pytest.approx(expected.yaw, abs=1e-9)
    # seen from the footstep stage (measured world), the swing foot heads for the target
    pose, _ = state
    assert math.hypot(pose.x - target.x, pose.y - target.y) < 1e-4


def test_target_as_given_without_target_relative(mighty):
    """target_relative = false commands the target's world coordinates as they are."""
    landing, _, _, target, _ = _landing_with_slipped_support(mighty, False)
    assert landing.x == pytest.approx(target.x, abs=1e-9)
    assert landing.y == pytest.approx(target.y, abs=1e-9)


def test_liftoff_is_forced_when_the_capture_point_cannot_be_moved(mighty):
    """A capture point pinned at the edge of the support polygon gets its step after max_liftoff_wait."""
    from controllers.types import Observation

    dt, w = 0.001, mighty.rail_half_width
    left, right = Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0)
    params = ZmpSteppingParams(max_liftoff_wait=0.5)
    stage = ZmpStepping(params, mighty, dt)
    # the measured COM at rest on the outer edge of the right sole: the law's ZMP never enters the
    # support (left) sole, and the measured state does not move
    obs = Observation(0.0, (0.0, -w - 0.036, 0.26), (0.0, 0.0, 0.0), left, right, 0.0, 0.0, True, True)
    stage.reset(obs)
    plan = FootstepPlan(Foot.RIGHT, Pose2(0.05, -w, 0.0), 0.5)
    t_liftoff = None
    for k in range(3000):
        obs.t = k * dt
        command = stage.step(obs, plan)
        if stage.stepping.swing_latched is not None:
            t_liftoff = obs.t
            break
    expected = params.step_time - params.min_swing_time + params.max_liftoff_wait
    assert t_liftoff == pytest.approx(expected, abs=2 * dt)
    assert stage.stats()["liftoffs_forced"] == 1 and stage.stats()["touchdowns_postponed"] > 100
    assert command.phase.support is Foot.LEFT


def _capture_run(mighty, plan_of, cycles=1500):
    """ZmpStepping on lipm from the canonical stance, the plan of each cycle from ``plan_of(k)``;
    per cycle (t, the capture point's lateral offset from the right sole's axis, the mode after the
    cycle, the command), up to the first touchdown."""
    dt, w = 0.001, mighty.rail_half_width
    plant = LipmPlant(LipmParams(), mighty, dt)
    obs = plant.reset(Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0))
    stage = ZmpStepping(ZmpSteppingParams(), mighty, dt)
    stage.reset(obs)
    log = []
    zeta = mighty.zeta
    for k in range(cycles):
        command = stage.step(obs, plan_of(k))
        log.append((obs.t, obs.p_world_com[1] + obs.v_world_com[1] / zeta + w, stage.stepping.mode, command))
        obs = plant.step(command, None)
        if command.touchdown:
            break
    return stage, log


def test_a_capture_step_lifts_off_once_the_capture_point_is_over_the_support_sole(mighty):
    """A capture step (the plan's step_time) lifts off in the first cycle whose capture point lies
    across the support sole, long before a regular step's ZMP would have got there, and lands
    step_time after it began (its swing at least min_swing_time)."""
    from controllers.stepping import SWING

    target = Pose2(0.06, mighty.rail_half_width, 0.0)
    p = ZmpSteppingParams()

    def plan_of(k):
        return FootstepPlan(Foot.LEFT, target, 0.0, step_time=0.35 if k == 0 else None)

    stage, log = _capture_run(mighty, plan_of)
    first = next(i for i, entry in enumerate(log) if entry[2] == SWING)
    y_min, y_max = mighty.sole.y_min + p.liftoff_margin, mighty.sole.y_max - p.liftoff_margin
    assert all(not (y_min <= lateral <= y_max) for _, lateral, _, _ in log[:first])
    assert y_min <= log[first][1] <= y_max  # the capture point the lift-off test read
    assert log[first][0] < 0.1
    touchdown = log[-1]
    assert touchdown[3].touchdown
    assert touchdown[0] + 0.001 == pytest.approx(max(0.35, log[first][0] + p.min_swing_time), abs=2e-3)


def test_a_capture_step_replaces_a_step_due(mighty):
    """A capture step asked for while a regular step is due (not lifted off) begins at once: it
    lands step_time after it was asked for, not at the regular step's touchdown."""
    target = Pose2(0.06, mighty.rail_half_width, 0.0)

    def plan_of(k):
        return FootstepPlan(Foot.LEFT, target, 0.0, step_time=0.35 if k == 20 else None)

    stage, log = _capture_run(mighty, plan_of)
    assert log[-1][3].touchdown
    assert log[-1][0] < 0.02 + 0.35 + 0.31  # a regular step lands at 0.8 s
    assert log[-1][0] + 0.001 >= 0.02 + 0.35 - 1e-9
