"""Tests of the virtual-rail footstep stage (the paper's discrete controller)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.footstep.virtual_rail import VirtualRail, VirtualRailParams
from controllers.geometry import polygons_overlap, sole_polygon
from controllers.params import ParameterError, build_params
from controllers.types import Foot, Pose2, SteppingView, wrap_angle
from tests.conftest import goals_toml, run_lipm
from workbench.paths import resolve_config
from workbench.suites.derived import random_goals


@pytest.fixture()
def rail(mighty):
    """A virtual-rail stage with the robot's defaults."""
    return VirtualRail(VirtualRailParams(), mighty, 0.001)


def stance(mighty, x=0.0, y=0.0, yaw=0.0):
    """Canonical stance of the body at (x, y, yaw)."""
    body = Pose2(x, y, yaw)
    w = mighty.rail_half_width
    return body.compose(0.0, w), body.compose(0.0, -w)


def test_stands_at_goal(rail, mighty):
    """Both feet at their rail ends: no step is planned."""
    left, right = stance(mighty, 0.3, -0.1, 0.5)
    plan = rail.decide(Pose2(0.3, -0.1, 0.5), left, right)
    assert plan.standing and plan.swing is None


def test_short_goal_reached_in_one_step(rail, mighty):
    """A goal within the region puts the first target at the rail end (s = 1)."""
    left, right = stance(mighty)
    plan = rail.decide(Pose2(0.04, 0.0, 0.0), left, right)
    assert plan.s == pytest.approx(1.0)
    end = rail.rail_end(Pose2(0.04, 0.0, 0.0), plan.swing)
    assert plan.T_world_target == pytest.approx(end)


def test_far_goal_target_is_largest_feasible_s(rail, mighty):
    """For a far goal the target is the largest s in the region: a little further is not."""
    left, right = stance(mighty)
    goal = Pose2(1.0, 0.3, 0.4)
    plan = rail.decide(goal, left, right)
    assert 0.0 < plan.s < 1.0
    body0 = Pose2(0.0, 0.0, 0.0)
    support = right if plan.swing is Foot.LEFT else left
    beyond = rail.rail_point(body0, goal, plan.swing, plan.s + 2e-3)
    assert rail.region.admits(support, plan.T_world_target, plan.swing)
    assert not rail.region.admits(support, beyond, plan.swing)


def test_yaw_difference_is_wrapped(rail, mighty):
    """Facing 179 deg with a goal at -179 deg is a 2 deg turn, not a 358 deg one."""
    left, right = stance(mighty, yaw=math.radians(179.0))
    goal = Pose2(0.0, 0.0, math.radians(-179.0))
    plan = rail.decide(goal, left, right)
    assert plan.s == pytest.approx(1.0)
    assert abs(wrap_angle(plan.T_world_target.yaw - goal.yaw)) < 1e-9


def test_goal_change_is_seen_in_the_same_cycle(rail, mighty):
    """plan() recomputes as soon as the goal changes (the cache never delays a decision)."""
    from controllers.types import Observation

    left, right = stance(mighty)
    obs = Observation(0.0, (0.0, 0.0, 0.26), (0.0, 0.0, 0.0), left, right, 0.0, 0.0, True, True)
    rail.reset(obs)
    first = rail.plan(obs, Pose2(0.5, 0.0, 0.0), SteppingView(None, None))
    again = rail.plan(obs, Pose2(0.5, 0.0, 0.0), SteppingView(None, None))
    changed = rail.plan(obs, Pose2(-0.5, 0.0, 0.0), SteppingView(None, None))
    assert again is first
    assert changed.T_world_target.x < 0.0 < first.T_world_target.x


def test_latched_swing_foot_keeps_swinging(rail, mighty):
    """With the right foot latched, the plan is for the right foot even if the left is better."""
    left, right = stance(mighty)
    plan = rail.decide(Pose2(0.0, 0.4, 0.0), left, right, swing_latched=Foot.RIGHT)
    assert plan.swing is Foot.RIGHT
    assert rail.region.admits(left, plan.T_world_target, Foot.RIGHT)


def test_same_foot_steps_twice_when_better():
    """Walking forward, a goal change to the right side makes the right foot step twice."""
    _, _, summary = run_lipm("scenario.duration=12", goals_toml((0, 0.3, 0, 0), (0.9, 0.0, -0.2, 0)))
    feet = "".join(step["foot"][0] for step in summary["footsteps"])
    assert "rr" in feet
    assert summary["goal_reached"] and not summary["fell"]


def test_region_must_contain_canonical_stance(mighty):
    """A region that excludes the stance (0, 2w) is refused with a clear error."""
    params = build_params(
        VirtualRailParams,
        {"region": [[-0.05, 0.13], [0.09, 0.13], [0.09, 0.18], [-0.05, 0.18]]},
        "locomotion",
    )
    with pytest.raises(ParameterError, match="canonical stance"):
        VirtualRail(params, mighty, 0.001)


def test_region_must_be_convex_ccw(mighty):
    """A clockwise polygon is refused with a clear error."""
    params = build_params(
        VirtualRailParams,
        {"region": [[-0.05, 0.18], [0.09, 0.18], [0.09, 0.10], [-0.05, 0.10]]},
        "locomotion",
    )
    with pytest.raises(ParameterError, match="counter-clockwise"):
        VirtualRail(params, mighty, 0.001)


coordinate = st.floats(-1.0, 1.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)


@st.composite
def stances(draw):
    """A right foot anywhere and a left foot somewhere in its allowable region."""
    from robots import get_robot

    robot = get_robot("mighty")
    right = Pose2(draw(coordinate), draw(coordinate), draw(angle))
    xs = [v[0] for v in robot.step_region]
    ys = [v[1] for v in robot.step_region]
    while True:
        lx = draw(st.floats(min(xs), max(xs)))
        ly = draw(st.floats(min(ys), max(ys)))
        from controllers.geometry import contains

        if contains(robot.step_region, lx, ly):
            break
    lyaw = draw(st.floats(*robot.step_yaw_range))
    left = right.compose(lx, ly, lyaw)
    return left, right


@settings(max_examples=300, deadline=None)
@given(stances(), coordinate, coordinate, angle, st.sampled_from([None, Foot.LEFT, Foot.RIGHT]))
def test_footstep_always_allowable_and_feet_apart(feet, gx, gy, gyaw, latched):
    """Property: the target is in the support foot's region and the soles never overlap."""
    from robots import get_robot

    robot = get_robot("mighty")
    rail = VirtualRail(VirtualRailParams(), robot, 0.001)
    left, right = feet
    goal = Pose2(left.x + gx, left.y + gy, gyaw)
    plan = rail.decide(goal, left, right, latched)
    if plan.swing is None:
        assert latched is None
        return
    if latched is not None:
        assert plan.swing is latched
    support = right if plan.swing is Foot.LEFT else left
    assert rail.region.admits(support, plan.T_world_target, plan.swing)
    assert not polygons_overlap(
        sole_polygon(support, robot.sole), sole_polygon(plan.T_world_target, robot.sole)
    )


# ------------------------------------------------------------------ time-aware region


def _late_retarget(mighty, new_target_of_box):
    """Step the left foot; 0.15 s before touchdown retarget it; capture point error after."""
    from controllers.com.zmp_stepping import ZmpStepping, ZmpSteppingParams
    from controllers.types import FootstepPlan
    from workbench.plants.lipm import LipmParams, LipmPlant

    dt, w = 0.001, mighty.rail_half_width
    plant = LipmPlant(LipmParams(), mighty, dt)
    obs = plant.reset(Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0))
    com = ZmpStepping(ZmpSteppingParams(), mighty, dt)
    com.reset(obs)
    rail = VirtualRail(VirtualRailParams(time_aware=True, reach_margin=0.0), mighty, dt)
    plan = FootstepPlan(Foot.LEFT, Pose2(0.08, w, 0.0), 1.0)
    target = None
    while True:
        ttd = com.view(None).time_to_touchdown
        if target is None and ttd is not None and ttd <= 0.15:
            zeta = mighty.zeta
            xi = (
                obs.p_world_com[0] + obs.v_world_com[0] / zeta,
                obs.p_world_com[1] + obs.v_world_com[1] / zeta,
            )
            box = rail.reachable_box(obs.T_world_right, Foot.LEFT, xi, ttd)
            target = new_target_of_box(box, obs.T_world_right)
            plan = FootstepPlan(Foot.LEFT, target, 1.0)
        command = com.step(obs, plan)
        obs = plant.step(command, None)
        if command.touchdown:
            break
    cx, cy = com.sole_centre(target)
    zeta = mighty.zeta
    xi = (obs.p_world_com[0] + obs.v_world_com[0] / zeta, obs.p_world_com[1] + obs.v_world_com[1] / zeta)
    return math.hypot(xi[0] - cx, xi[1] - cy)


def _box_target(mighty, inset):
    """A target whose sole centre sits at the box's far x edge, moved ``inset`` inwards."""
    cx = 0.5 * (mighty.sole.x_min + mighty.sole.x_max)

    def make(box, support):
        x_centre = box[1] - inset
        y_centre = 0.5 * (box[2] + box[3])
        return support.compose(x_centre - cx, y_centre, 0.0)

    return make


def test_target_inside_reachable_set_is_reached(mighty):
    """A late target inside the time-aware set is reached by the ZMP law within 1 mm."""
    assert _late_retarget(mighty, _box_target(mighty, 0.003)) < 1e-3


def test_target_outside_reachable_set_is_missed(mighty):
    """A late target 1 cm beyond the time-aware set is missed by about that much."""
    assert _late_retarget(mighty, _box_target(mighty, -0.01)) > 8e-3


def test_adaptive_stack_survives_late_goal_change():
    """rail-zmp-adaptive survives the goal change 40 ms before touchdown that fells rail-zmp."""
    _, _, summary = run_lipm(
        "scenario.duration=12",
        "locomotion.kind=rail-zmp-adaptive",
        goals_toml((0, 0.25, 0, 0), (2.36, 0.25, -0.25, -90)),
    )
    assert not summary["fell"] and summary["goal_reached"]
    assert summary["stats"]["footstep_time_aware_corrections"] > 0


@pytest.mark.parametrize("seed", [4, 8, 10])
def test_adaptive_stack_reaches_random_goal_sequences_that_fell_the_papers(seed):
    """Three random goals at random times (suite goal-random's seeds): rail-zmp falls, -adaptive reaches."""
    goals = goals_toml(*((g["t"], g["x"], g["y"], g["yaw"]) for g in random_goals(seed)))
    common = ("scenario.duration=20", "scenario.stop_when_settled=0.5", goals)
    _, _, papers = run_lipm(*common, "locomotion.kind=rail-zmp")
    _, _, adaptive = run_lipm(*common, "locomotion.kind=rail-zmp-adaptive")
    assert papers["fell"] and papers["fall_reason"] == "capture_point_unrecoverable"
    assert not adaptive["fell"] and adaptive["goal_reached"]
    assert adaptive["touchdown_cp_outside_max_m"] < 1e-3


def test_time_aware_is_off_in_the_papers_stack(mighty):
    """rail-zmp keeps the paper's region: the time-aware setting is off by default."""
    assert VirtualRailParams().time_aware is False


def test_latched_swing_foot_grazing_the_floor_does_not_move_the_rails(rail, mighty):
    """A latched swing foot reported in contact before touchdown leaves the target unchanged."""
    from controllers.types import Observation

    left, right = stance(mighty)
    goal = Pose2(0.3, 0.0, 0.0)
    obs = Observation(0.0, (0.0, 0.0, 0.26), (0.0, 0.0, 0.0), left, right, 0.0, 0.0, True, True)
    rail.reset(obs)
    plan = rail.plan(obs, goal, SteppingView(None, None))
    swing = plan.swing
    # the swing foot, half-way to its target, grazes the floor (contact) while latched
    half = Pose2(0.5 * (obs.foot(swing).x + plan.T_world_target.x), obs.foot(swing).y, 0.0)
    feet = (half, right) if swing is Foot.LEFT else (left, half)
    grazing = Observation(0.4, (0.0, 0.0, 0.26), (0.0, 0.0, 0.0), *feet, 0.0, 0.0, True, True)
    latched = rail.plan(grazing, goal, SteppingView(swing, 0.4))
    assert latched.swing is swing
    assert latched.T_world_target == plan.T_world_target
    # once it has landed (not latched any more) the same contact re-anchors the rails
    landed = rail.plan(grazing, goal, SteppingView(None, None))
    assert landed.T_world_target != plan.T_world_target


def test_freeze_time_holds_the_target_before_touchdown(mighty):
    """With freeze_time, a goal change in the last part of a swing no longer moves the target."""
    from controllers.types import Observation

    rail = VirtualRail(VirtualRailParams(freeze_time=0.1), mighty, 0.001)
    left, right = stance(mighty)
    obs = Observation(0.0, (0.0, 0.0, 0.26), (0.0, 0.0, 0.0), left, right, 0.02, 0.0, False, True)
    rail.reset(obs)
    early = rail.plan(obs, Pose2(0.5, 0.0, 0.0), SteppingView(Foot.LEFT, 0.3))
    held = rail.plan(obs, Pose2(0.5, 0.0, 0.0), SteppingView(Foot.LEFT, 0.09))
    late = rail.plan(obs, Pose2(0.0, 0.3, 0.0), SteppingView(Foot.LEFT, 0.05))
    assert held.T_world_target == early.T_world_target == late.T_world_target
    moved = VirtualRail(VirtualRailParams(), mighty, 0.001)
    moved.reset(obs)
    assert (
        moved.plan(obs, Pose2(0.0, 0.3, 0.0), SteppingView(Foot.LEFT, 0.05)).T_world_target
        != early.T_world_target
    )


def _peak_swing_acceleration(kind: str, t_change: float) -> float:
    """Largest commanded swing-foot acceleration [m/s^2] on lipm, goal turned at ``t_change``."""
    from controllers.stacks import build_locomotion
    from robots import get_robot
    from workbench.plants.lipm import LipmParams, LipmPlant

    robot, dt = get_robot("mighty"), 0.001
    w = robot.rail_half_width
    plant = LipmPlant(LipmParams(), robot, dt)
    obs = plant.reset(Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0))
    loco = build_locomotion(kind, {}, robot, dt)
    loco.reset(obs)
    first, second = Pose2(0.25, 0.0, 0.0), Pose2(0.25, -0.25, -math.pi / 2)
    history: list[tuple[float, float]] = []
    peak = 0.0
    for k in range(4000):
        command = loco.step(obs, first if k * dt < t_change else second)
        lifted = command.swing is not None and max(command.z_left, command.z_right) > 0.0
        if lifted:
            history.append(command.foot(command.swing)[:2])
            if len(history) >= 3:
                (x0, y0), (x1, y1), (x2, y2) = history[-3:]
                peak = max(peak, abs(x2 - 2 * x1 + x0) / dt**2, abs(y2 - 2 * y1 + y0) / dt**2)
        else:
            history.clear()
        obs = plant.step(command, None)
    return peak


def test_time_aware_region_keeps_the_swing_foot_within_its_acceleration_bound():
    """A goal change 0.12 s before touchdown: the adaptive stack's swing foot stays within
    ``swing_max_acceleration``; the paper's stack moves the target at any cost."""
    bound = VirtualRailParams().swing_max_acceleration
    assert _peak_swing_acceleration("rail-zmp-adaptive", 2.28) <= bound * 1.001
    assert _peak_swing_acceleration("rail-zmp", 2.28) > 2.0 * bound


# -- capture step


def _standing(mighty, cp_x: float, cp_y: float, t: float = 1.0):
    """Standing in the canonical stance at the origin, the COM over the origin moving so that its
    capture point ``p + v / zeta`` is at (cp_x, cp_y)."""
    from controllers.types import Observation

    left, right = stance(mighty)
    zeta = mighty.zeta
    v = (cp_x * zeta, cp_y * zeta, 0.0)
    return Observation(t, (0.0, 0.0, mighty.com_height), v, left, right, 0.0, 0.0, True, True)


def _capture_rail(mighty, **kwargs) -> VirtualRail:
    return VirtualRail(VirtualRailParams(capture_step=True, **kwargs), mighty, 0.001)


def test_a_capture_step_is_due_once_the_capture_point_leaves_the_soles(mighty):
    """At the goal, no step while the capture point is inside both soles' hull shrunk by
    capture_margin; once it is out (the front edge: x_max - margin), a step of capture_step_time
    towards it, within the region."""
    goal = Pose2(0.0, 0.0, 0.0)
    rail = _capture_rail(mighty)
    edge = mighty.sole.x_max - VirtualRailParams().capture_margin
    inside = _standing(mighty, edge - 0.002, 0.0)
    rail.reset(inside)
    assert rail.plan(inside, goal, SteppingView()).swing is None
    out = _standing(mighty, edge + 0.002, 0.0)
    plan = rail.plan(out, goal, SteppingView())
    assert plan.swing is not None
    assert plan.step_time == VirtualRailParams().capture_step_time
    support = out.foot(plan.swing.other)
    assert rail.region.admits(support, plan.T_world_target, plan.swing)
    assert plan.T_world_target.x > 0.05  # ahead, where the capture point goes
    assert rail.stats()["capture_steps"] == 1
    # off (the default): the rails alone, which stand at the goal
    off = VirtualRail(VirtualRailParams(), mighty, 0.001)
    off.reset(out)
    assert off.plan(out, goal, SteppingView()).swing is None


@pytest.mark.parametrize("direction", [0.0, 45.0, 135.0, 180.0, -45.0, -135.0])
def test_a_capture_step_lands_towards_the_capture_point_without_crossing(mighty, direction):
    """Whichever the direction of the push, the capture step is allowable (the legs never cross)
    and lands on the capture point's side of the stance, along the push."""
    rail = _capture_rail(mighty)
    c, s = math.cos(math.radians(direction)), math.sin(math.radians(direction))
    obs = _standing(mighty, 0.12 * c, 0.12 * s)
    rail.reset(obs)
    plan = rail.plan(obs, Pose2(0.0, 0.0, 0.0), SteppingView())
    assert plan.swing is not None
    support = obs.foot(plan.swing.other)
    assert rail.region.admits(support, plan.T_world_target, plan.swing)
    moved = (plan.T_world_target.x - obs.foot(plan.swing).x, plan.T_world_target.y - obs.foot(plan.swing).y)
    assert moved[0] * c + moved[1] * s > 0.01


def test_the_capture_target_is_where_the_capture_point_goes(mighty):
    """Within the region, the target's sole centre is P + a (xi - P), a = exp(zeta T), P the
    support sole's centre: where the capture point is at touchdown with the ZMP held at P."""
    rail = _capture_rail(mighty)
    left, right = stance(mighty)
    T = 0.05
    a = math.exp(mighty.zeta * T)
    centre = (0.5 * (mighty.sole.x_min + mighty.sole.x_max), 0.5 * (mighty.sole.y_min + mighty.sole.y_max))
    p = right.compose(*centre)
    landing = Pose2(0.03, left.y, 0.0).compose(*centre)  # a step 3 cm ahead of the canonical stance
    xi = (p.x + (landing.x - p.x) / a, p.y + (landing.y - p.y) / a)
    target, moved = rail.capture_target(right, Foot.LEFT, xi, T)
    assert moved == pytest.approx(0.0, abs=1e-12)
    assert target.x == pytest.approx(0.03) and target.y == pytest.approx(left.y) and target.yaw == 0.0


def test_a_capture_step_is_re_aimed_until_it_lands(mighty):
    """While the step is under way the target follows the capture point; after touchdown the
    rails decide again."""
    goal = Pose2(0.0, 0.0, 0.0)
    rail = _capture_rail(mighty)
    out = _standing(mighty, 0.07, 0.0)
    rail.reset(out)
    first = rail.plan(out, goal, SteppingView())
    further = _standing(mighty, 0.072, 0.0, t=1.001)
    # the COM stage took the step (a touchdown time); the capture point moved on: re-aimed
    due = rail.plan(further, goal, SteppingView(None, 0.349))
    assert due.swing is first.swing and due.step_time is None
    in_air = rail.plan(further, goal, SteppingView(first.swing, 0.02))
    assert in_air.swing is first.swing
    assert in_air.T_world_target != due.T_world_target  # a shorter time to go: a nearer target
    # landed: no step due any more, the capture point back inside, the rails stand at the goal
    back = _standing(mighty, 0.0, 0.0, t=1.4)
    assert rail.plan(back, goal, SteppingView()).swing is None
    assert rail.stats()["capture_steps"] == 1


def test_no_capture_step_while_walking(mighty):
    """Walking (the rails give a step), a capture point out of the soles' hull is the ordinary
    double support's: the rails' step, in it too."""
    rail = _capture_rail(mighty)
    obs = _standing(mighty, 0.12, 0.0)
    rail.reset(obs)
    goal = Pose2(0.5, 0.0, 0.0)
    for view in (SteppingView(), SteppingView(None, 0.7)):
        plan = rail.plan(obs, goal, view)
        assert plan.swing is not None and plan.step_time is None
    assert rail.stats()["capture_steps"] == 0


def test_a_step_begun_from_standing_gives_way_to_a_capture_step(mighty):
    """Standing at the goal, a push that moves a foot makes the rails step; in that step's double
    support, with the capture point out of the soles' hull, a capture step replaces it."""
    from controllers.types import Observation

    goal = Pose2(0.0, 0.0, 0.0)
    rail = _capture_rail(mighty)
    obs = _standing(mighty, 0.0, 0.0)
    rail.reset(obs)
    assert rail.plan(obs, goal, SteppingView()).swing is None
    left, right = stance(mighty)
    zeta = mighty.zeta
    slipped = Pose2(left.x - 0.01, left.y, 0.0)  # the push slid the left foot back 1 cm

    def pushed(cp_x: float, t: float) -> Observation:
        v = (cp_x * zeta, 0.0, 0.0)
        return Observation(t, (0.0, 0.0, mighty.com_height), v, slipped, right, 0.0, 0.0, True, True)

    regular = rail.plan(pushed(0.03, 1.0), goal, SteppingView())
    assert regular.swing is not None and regular.step_time is None
    capture = rail.plan(pushed(0.07, 1.001), goal, SteppingView(None, 0.799))
    assert capture.step_time == VirtualRailParams().capture_step_time
    assert capture.T_world_target.x > 0.05


@pytest.mark.parametrize(("direction", "impulse"), [(0.0, 1.8), (45.0, 2.4), (135.0, 2.4)])
def test_a_capture_step_saves_a_pushed_standing_robot(direction, impulse):
    """Standing at its goal on lipm, pushed out of its soles' hull: with capture steps it steps and
    walks back to the goal; the rails alone leave it standing still until it falls."""
    jx, jy = impulse * math.cos(math.radians(direction)), impulse * math.sin(math.radians(direction))
    common = (
        "scenario.duration=6",
        goals_toml((0.0, 0.0, 0.0, 0.0)),
        f"scenario.pushes=[{{t=1.0,impulse=[{jx:.6f},{jy:.6f}],duration=0.1}}]",
    )
    _, _, without = run_lipm(*common)
    assert without["fell"] and without["steps"] == 0
    _, _, captured = run_lipm(*common, "locomotion.virtual-rail.capture_step=true")
    assert not captured["fell"]
    assert captured["goal_reached"]
    assert captured["stats"]["capture_steps"] >= 1


@pytest.mark.parametrize("name", ["paper_b", "paper_c"])
def test_capture_steps_leave_the_papers_experiments_as_they_are(name):
    """No push, no capture step: the paper's experiments run bit for bit as without them."""
    _, plain, _ = run_lipm(path=resolve_config(name))
    _, captured, summary = run_lipm("locomotion.virtual-rail.capture_step=true", path=resolve_config(name))
    assert summary["stats"]["capture_steps"] == 0
    np.testing.assert_array_equal(plain.trace, captured.trace)
