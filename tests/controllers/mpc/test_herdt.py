"""The herdt-mpc stage: constraints of its QP, the paper's scenarios, bad settings, failures."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controllers.footstep.virtual_rail import StepRegion
from controllers.geometry import contains, in_sole, support_polygon
from controllers.mpc.herdt import HerdtMpc, HerdtMpcParams
from controllers.mpc.prediction import prediction
from controllers.mpc.qp import make_backend
from controllers.params import ParameterError, build_params
from controllers.types import Foot, Phase, Pose2
from robots import get_robot
from tests.conftest import run_lipm
from workbench.config import load_config
from workbench.errors import ConfigError
from workbench.loop import TRACE_COLUMNS
from workbench.paths import resolve_config
from workbench.plants.lipm import LipmParams, LipmPlant

DT = 0.001
TOL = 1e-6  # [m] solver tolerance on the constraints (quadprog, an exact active-set method)
# a 0.2 s double support with interpolated soles (walks G1 on pybullet with a ZMP weight of 0.1)
TRANSFER = {"double_support": "transfer", "double_support_time": 0.2, "weight_zmp": 0.1}


def walk_until(goal: Pose2, t_stop: float, push: tuple[float, float] = (0.0, 0.0), **settings_):
    """Drive herdt-mpc on the lipm plant until ``t_stop``; returns (stage, last observation)."""
    robot = get_robot("mighty")
    params = build_params(HerdtMpcParams, {"solver": "quadprog", **settings_}, "locomotion")
    stage = HerdtMpc(params, robot, DT)
    plant = LipmPlant(LipmParams(), robot, DT)
    obs = plant.reset(Pose2(0.0, robot.rail_half_width, 0.0), Pose2(0.0, -robot.rail_half_width, 0.0))
    stage.reset(obs)
    for k in range(int(round(t_stop / DT))):
        if k == 150:  # during the first double support, where the hull of both soles can absorb it
            plant.push(push, 0.0)
        obs = plant.step(stage.step(obs, goal), None)
        assert not plant.fall.fell, plant.fall.reason
    return stage, obs


def walking_problem(goal: Pose2, t_stop: float, **settings_):
    """The QP the stage would solve at ``t_stop`` of a walk towards ``goal``."""
    stage, obs = walk_until(goal, t_stop, **settings_)
    return stage.problem(obs, goal)


def _rotation(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def check_solution(stage: HerdtMpc, qp, x: np.ndarray) -> None:
    """Assert the ZMP and footstep constraints at every sample, recomputed from the solution."""
    sole, margin = stage.sole, stage.params.zmp_margin
    _, _, poses = qp.unpack(x)
    zmp = qp.zmp(x)
    for j, support in enumerate(qp.supports):
        zx, zy = zmp[j]
        if support.hull is not None:
            assert contains(support.hull, zx, zy, margin - TOL), (j, zx, zy)
        elif support.previous is not None:
            # a transfer: inside the interpolated sole, hence inside the hull of both soles
            previous, pose = (
                f.pose if f.pose is not None else poses[f.index] for f in (support.previous, support.foot)
            )
            s = support.share
            rotation = (1.0 - s) * _rotation(previous.yaw) + s * _rotation(pose.yaw)
            centre = (1.0 - s) * np.array([previous.x, previous.y]) + s * np.array([pose.x, pose.y])
            u = np.linalg.solve(rotation, np.array([zx, zy]) - centre)
            assert sole.x_min + margin - TOL <= u[0] <= sole.x_max - margin + TOL, (j, u)
            assert sole.y_min + margin - TOL <= u[1] <= sole.y_max - margin + TOL, (j, u)
            hull = support_polygon(previous, pose, sole)
            assert contains(hull, zx, zy, margin - TOL), (j, zx, zy)
        else:
            foot = support.foot
            pose = foot.pose if foot.pose is not None else poses[foot.index]
            assert in_sole(pose, sole, zx, zy, margin - TOL), (j, zx, zy, pose)
    region = StepRegion(stage.region, stage.yaw_range)
    previous = qp.support_pose
    for step in qp.steps:
        if step.index not in poses:
            break
        pose = poses[step.index]
        assert region.admits(previous, pose, step.foot, tol=TOL), (step, previous, pose)
        previous = pose


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    gx=st.floats(-0.2, 0.4),
    gy=st.floats(-0.3, 0.3),
    gyaw=st.floats(-1.5, 1.5),
    t_stop=st.floats(0.35, 2.5),
    push_x=st.floats(-0.2, 0.2),
    push_y=st.floats(-0.2, 0.2),
    transfer=st.booleans(),
)
def test_solution_satisfies_zmp_and_footstep_constraints(gx, gy, gyaw, t_stop, push_x, push_y, transfer):
    """On random walk states (goal, time, push, double-support mode) the QP solution meets its constraints."""
    # re-planning every 10 ms: with the original 0.1 s such a push before lift-off can topple it
    goal = Pose2(gx, gy, gyaw)
    extra = TRANSFER if transfer else {}
    stage, obs = walk_until(goal, t_stop, push=(push_x, push_y), replan_period=0.01, **extra)
    qp = stage.problem(obs, goal)
    outcome = make_backend("quadprog").solve(qp.P, qp.q, qp.G, qp.h)
    assert outcome.found, outcome.status
    assert np.all(qp.G @ outcome.x <= qp.h + TOL)
    check_solution(stage, qp, outcome.x)


def test_walking_problem_has_two_previewed_footsteps():
    """In single support mid-walk the horizon holds the swing's landing and the next footstep."""
    qp = walking_problem(Pose2(0.4, 0.0, 0.0), t_stop=1.55)
    assert len(qp.variables) == 2
    assert qp.n_jerk == 16
    outcome = make_backend("quadprog").solve(qp.P, qp.q, qp.G, qp.h)
    assert outcome.found
    _, _, poses = qp.unpack(outcome.x)
    first, second = (poses[i] for i in qp.variables)
    assert first.x > qp.support_pose.x - 0.01  # the robot steps forward, towards the goal
    assert second.x > first.x - 0.01


@pytest.mark.parametrize("scenario", ["paper_a", "paper_b", "paper_c"])
def test_completes_paper_scenarios_on_lipm(scenario):
    """herdt-mpc walks the paper's scenarios on lipm without a fall and stops at the goal."""
    _, result, summary = run_lipm("locomotion.kind=herdt-mpc", path=resolve_config(scenario))
    assert not summary["fell"], summary["fall_reason"]
    assert summary["goal_error_m"] <= 0.03
    assert summary["goal_error_deg"] <= 5.0
    stats = summary["stats"]
    assert stats["qp_solver"] == "daqp"  # the default
    assert stats["stops"] >= 1  # stands at the end: no stepping in place forever
    assert result.trace[-1, TRACE_COLUMNS.index("phase")] == Phase.DOUBLE
    assert summary["steps"] == stats["touchdowns"] >= 4


def test_qp_time_recorded_on_solve_cycles_only():
    """sub_timings_ns['qp'] and ['qp_build'] are the solve and build times on solve cycles, 0 elsewhere."""
    robot = get_robot("mighty")
    stage = HerdtMpc(HerdtMpcParams(solver="quadprog", replan_period=0.01), robot, DT)
    plant = LipmPlant(LipmParams(), robot, DT)
    obs = plant.reset(Pose2(0.0, 0.06, 0.0), Pose2(0.0, -0.06, 0.0))
    stage.reset(obs)
    qp_ns, build_ns = [], []
    for _ in range(100):
        obs = plant.step(stage.step(obs, Pose2(0.2, 0.0, 0.0)), None)
        qp_ns.append(stage.sub_timings_ns["qp"])
        build_ns.append(stage.sub_timings_ns["qp_build"])
    solved = [i for i, ns in enumerate(qp_ns) if ns > 0]
    assert solved == list(range(0, 100, 10))
    assert [i for i, ns in enumerate(build_ns) if ns > 0] == solved
    assert stage.stats()["qp_solves"] == 10


def test_failed_solves_keep_the_plan_and_are_counted():
    """A solver that always fails (OSQP with one iteration) is counted, logged, and nothing crashes."""
    _, _, summary = run_lipm(
        "locomotion.kind=herdt-mpc",
        "locomotion.solver=osqp",
        "locomotion.qp_max_iter=1",
        "scenario.duration=1.0",
        path=resolve_config("paper_b"),
    )
    stats = summary["stats"]
    assert stats["qp_solves"] == 10
    assert stats["qp_failures"] == 10
    assert sum(stats["qp_failure_statuses"].values()) == 10
    record = stats["qp_failure_log"][0]
    assert set(record) == {"t_s", "status", "iterations", "time_us"}
    assert not summary["fell"]


@pytest.mark.parametrize(
    ("override", "words"),
    [
        ("locomotion.solver=gurobo", ["'gurobo'", "installed", "osqp"]),
        ("locomotion.horizon=0", ["horizon", ">= 1"]),
        ("locomotion.weight_jerk=-1e-5", ["weight_jerk", "> 0"]),
        ("locomotion.weight_velocity=-1", ["weight_velocity", ">= 0"]),
        ("locomotion.velocity_tracking=average", ["velocity_tracking", "mean", "instant"]),
    ],
)
def test_bad_settings_are_config_errors(override, words):
    """Bad settings give a ConfigError naming the value and the valid choices."""
    with pytest.raises(ConfigError) as info:
        load_config(resolve_config("paper_a"), ["plant.kind=lipm", "locomotion.kind=herdt-mpc", override])
    message = str(info.value)
    for word in words:
        assert word in message, message


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("sampling_period", 0.1005),
        ("single_support_time", 0.7005),
        ("double_support_time", 0.1005),
        ("start_double_support_time", 0.3005),
        ("replan_period", 0.0015),
    ],
)
def test_a_timing_that_is_not_a_whole_number_of_cycles_is_refused(name, value):
    """The timeline runs in control cycles: half a cycle more is an error naming the key and the cycle."""
    with pytest.raises(ParameterError) as info:
        HerdtMpc(HerdtMpcParams(**{name: value}), get_robot("mighty"), DT)
    message = str(info.value)
    assert name in message and f"{value}" in message and "whole multiple" in message, message
    assert f"{DT}" in message, message


def test_footstep_yaws_respect_hip_yaw_limits():
    """Previewed footstep yaws stay within the relative-yaw (hip-yaw) range of their support."""
    qp = walking_problem(Pose2(0.0, 0.0, -math.pi / 2), t_stop=1.2)
    lo, hi = get_robot("mighty").step_yaw_range
    previous = qp.support_pose.yaw
    assert qp.steps
    for step in qp.steps:
        rel = step.foot.side * (step.yaw - previous)
        assert lo - 1e-12 <= rel <= hi + 1e-12
        previous = step.yaw


def test_replanning_every_cycle_walks_paper_a():
    """Re-planning every 1 ms cycle walks paper_a's first goal: no fall, no failed solve, steps."""
    # DAQP (exact active set) keeps the run short; OSQP on the same problems is checked below
    _, _, summary = run_lipm(
        "locomotion.kind=herdt-mpc",
        "locomotion.solver=daqp",
        "locomotion.replan_period=0.001",
        "scenario.duration=2.5",
        path=resolve_config("paper_a"),
    )
    assert not summary["fell"], summary["fall_reason"]
    stats = summary["stats"]
    assert stats["qp_solves"] == 2500
    assert stats["qp_failures"] == 0
    assert stats["touchdowns"] >= 2


@pytest.mark.parametrize("t_stop", [0.195, 0.6, 1.45])
def test_osqp_converges_on_walking_problems(t_stop):
    """OSQP with the stage's settings solves the 1 ms-grid problems in a few hundred iterations."""
    goal = Pose2(0.2, -0.2, math.radians(-22.5))
    qp = walking_problem(goal, t_stop, replan_period=0.001)
    params = HerdtMpcParams()
    osqp = make_backend("osqp", params.qp_eps, params.qp_max_iter).solve(qp.P, qp.q, qp.G, qp.h, qp.x0)
    exact = make_backend("quadprog").solve(qp.P, qp.q, qp.G, qp.h)
    assert osqp.found, osqp.status  # the jerk formulation: spurious 'primal infeasible' here
    assert osqp.iterations <= 300  # the jerk formulation: 800 iterations median on such problems
    assert np.max(np.abs(qp.zmp(osqp.x) - qp.zmp(exact.x))) <= 2e-3  # [m]


@pytest.mark.parametrize("dv_y", [-0.02, 0.02])
def test_small_push_in_first_double_support_is_absorbed(dv_y):
    """A 0.02 m/s lateral push during the first double support, re-planning every 0.1 s: no fall."""
    goal = Pose2(0.2, -0.2, math.radians(-22.5))
    mass = get_robot("mighty").mass
    stage, _ = walk_until(goal, 2.0, push=(0.0, dv_y * mass))  # asserts no fall every cycle
    stats = stage.stats()
    assert stats["touchdowns"] >= 1
    assert stats["disturbance_solves"] >= 1  # the push was answered before the next period


def test_terminal_capture_constraint_holds():
    """With terminal_constraint='capture' the last sample's capture point is inside its support."""
    goal = Pose2(0.4, 0.0, 0.0)
    stage, obs = walk_until(goal, 1.55, terminal_constraint="capture")
    qp = stage.problem(obs, goal)
    outcome = make_backend("quadprog").solve(qp.P, qp.q, qp.G, qp.h)
    assert outcome.found, outcome.status
    pr = prediction(qp.intervals, qp.zeta)
    ux, uy, poses = qp.unpack(outcome.x)
    cp = [
        pr.Pps[-1] @ c + pr.Ppu[-1] @ u + (pr.Pvs[-1] @ c + pr.Pvu[-1] @ u) / qp.zeta
        for c, u in ((qp.c_x, ux), (qp.c_y, uy))
    ]
    support = qp.supports[-1]
    pose = support.foot.pose if support.foot.pose is not None else poses[support.foot.index]
    assert in_sole(pose, stage.sole, cp[0], cp[1], stage.params.zmp_margin - TOL), (cp, pose)


def test_first_goal_of_paper_a_on_pybullet_with_the_placo_ik():
    """2.5 s of paper_a on pybullet under its re-tuning profile: no fall, blended reference, feet held."""
    pytest.importorskip("pybullet")
    pytest.importorskip("placo")
    from workbench.loop import simulate
    from workbench.metrics import COL, summarize

    config = load_config(
        str(resolve_config("paper_a")),
        [
            "plant.kind=pybullet",
            "locomotion.kind=herdt-mpc",
            "scenario.duration=2.5",
            "profile.name=pybullet-mighty-herdt",
        ],
    )
    assert config.stabilizer.kind == "blend" and config.stabilizer.params.blend_gain == 0.005
    assert config.locomotion["herdt-mpc"]["liftoff_margin"] == pytest.approx(0.015)
    assert config.locomotion["herdt-mpc"]["weight_zmp"] == pytest.approx(10.0)
    result = simulate(config)
    summary = summarize(result, config)
    assert not summary["fell"], summary["fall_reason"]
    stats = summary["stats"]
    assert stats["touchdowns"] >= 2
    assert stats["max_trunk_tilt_deg"] < 5.0
    assert stats["disturbance_solves"] == 0  # the reference restart re-plans on the period only
    assert stats["qp_failures"] == 0
    trace = result.trace
    # the IK's COM target is the stage's reference, which the measured COM follows within 1 cm
    dx = trace[:, COL["com_x"]] - trace[:, COL["com_ref_x"]]
    dy = trace[:, COL["com_y"]] - trace[:, COL["com_ref_y"]]
    error = np.hypot(dx, dy)
    assert np.max(error) < 0.01
    # the grounded feet stay where they were put: no creep in the first double support
    before_liftoff = trace[:, COL["t"]] < 0.3
    for foot in ("left", "right"):
        for axis in ("x", "y"):
            assert np.ptp(trace[before_liftoff, COL[f"{foot}_{axis}"]]) < 0.002, (foot, axis)


@pytest.mark.parametrize("t_stop", [0.15, 0.85, 1.05, 1.55])
def test_transfer_supports_meet_their_constraints(t_stop):
    """With 'transfer' the previewed double supports hold interpolated soles, which the solution meets."""
    goal = Pose2(0.3, -0.1, math.radians(-20.0))
    stage, obs = walk_until(goal, t_stop, **TRANSFER)
    qp = stage.problem(obs, goal)
    transfers = [s for s in qp.supports if s.previous is not None]
    assert transfers, [s.foot for s in qp.supports]
    assert all(0.0 < s.share < 1.0 for s in transfers)
    outcome = make_backend("quadprog").solve(qp.P, qp.q, qp.G, qp.h)
    assert outcome.found, outcome.status
    assert np.all(qp.G @ outcome.x <= qp.h + TOL)
    check_solution(stage, qp, outcome.x)


def test_transfer_moves_the_zmp_reference_between_the_soles():
    """The 'transfer' ZMP reference runs from the sole lifting off to the support sole; plans follow it."""
    goal = Pose2(0.3, 0.0, 0.0)
    # the first step (0.3 s double support after standing) leaves the middle of both soles
    stage, _ = walk_until(goal, 0.05, **TRANSFER)
    left, right = (stage.sole_centre_world(p) for p in (stage.placed.left, stage.placed.right))
    assert stage._transfer_centre(0.0) == pytest.approx(((left[0] + right[0]) / 2, (left[1] + right[1]) / 2))
    # the second step (from 1.0 s) leaves the sole of the foot about to lift off
    stage, _ = walk_until(goal, 1.05, **TRANSFER)
    start = stage.sole_centre_world(stage.placed[stage._swing])
    end = stage.sole_centre_world(stage._support_pose)
    for share in (0.0, 0.25, 0.5, 1.0):
        expected = ((1 - share) * start[0] + share * end[0], (1 - share) * start[1] + share * end[1])
        assert stage._transfer_centre(share) == pytest.approx(expected, abs=1e-12)
    # on the lipm plant the planned ZMP at a previewed transfer sample lies between both soles
    stage, obs = walk_until(goal, 0.85, **TRANSFER)
    qp = stage.problem(obs, goal)
    outcome = make_backend("quadprog").solve(qp.P, qp.q, qp.G, qp.h)
    _, _, poses = qp.unpack(outcome.x)
    zmp = qp.zmp(outcome.x)
    for j, support in enumerate(qp.supports):
        if support.previous is None:
            continue
        previous, pose = (
            f.pose if f.pose is not None else poses[f.index] for f in (support.previous, support.foot)
        )
        a = np.array(stage.sole_centre_world(previous))
        b = np.array(stage.sole_centre_world(pose))
        along = float(np.dot(zmp[j] - a, b - a) / np.dot(b - a, b - a))
        assert 0.2 < along < 0.8, (j, along, support.share)


def test_walks_on_pybullet_with_its_re_tuning_profile():
    """herdt-mpc walks paper_a on pybullet under pybullet-mighty-herdt (a centring weight)."""
    pytest.importorskip("pybullet")
    pytest.importorskip("placo")
    from workbench.loop import simulate
    from workbench.metrics import summarize

    config = load_config(
        str(resolve_config("paper_a")),
        [
            "plant.kind=pybullet",
            "locomotion.kind=herdt-mpc",
            "scenario.duration=7.0",
            "profile.name=pybullet-mighty-herdt",
        ],
    )
    summary = summarize(simulate(config), config)
    assert not summary["fell"], (summary["fall_time_s"], summary["fall_reason"])
    assert summary["stats"]["touchdowns"] >= 6
    assert summary["stats"]["qp_failures"] == 0


def test_the_goal_is_planned_relative_to_the_support_foot_where_it_was_put_down():
    """A support foot measured slipped: the plan's goal keeps its pose relative to that foot.

    The stage plans in the placed feet's world; had the goal stayed in the measured one, the
    planned stance would converge on it while the measured one stayed a slip away (pybullet:
    18.7 mm and 3.6 deg from the goal, stepping in place for 10 s).
    """
    import dataclasses

    goal = Pose2(0.3, 0.0, 0.0)
    stage, obs = walk_until(goal, 1.2)
    support = stage._swing.other
    assert stage._goal_for_the_plan(obs, goal) == goal  # lipm: the feet are where they were put
    placed = stage.placed[support]
    slipped = Pose2(placed.x + 0.02, placed.y - 0.01, placed.yaw + math.radians(3.6))
    field = "T_world_left" if support is Foot.LEFT else "T_world_right"
    moved_obs = dataclasses.replace(obs, **{field: slipped})
    planned = stage._goal_for_the_plan(moved_obs, goal)
    assert planned != goal
    # the goal relative to the measured foot is the planned goal relative to the placed foot
    lx, ly = slipped.inverse_apply(goal.x, goal.y)
    px, py = placed.inverse_apply(planned.x, planned.y)
    assert (px, py) == pytest.approx((lx, ly), abs=1e-12)
    assert planned.yaw - placed.yaw == pytest.approx(goal.yaw - slipped.yaw, abs=1e-12)
    standing = HerdtMpc(HerdtMpcParams(solver="quadprog"), get_robot("mighty"), DT)
    standing.reset(obs)
    assert standing._goal_for_the_plan(moved_obs, goal) is goal  # standing: nothing is planned


def _standing_after_push(impulse: tuple[float, float], centring: bool) -> tuple[float, float]:
    """COM minus the middle of the soles [m] after 4 s standing, pushed at 0.5 s, on lipm."""
    _, result, summary = run_lipm(
        "locomotion.kind=herdt-mpc",
        f"locomotion.standing_centring={str(centring).lower()}",
        "scenario.duration=4",
        "scenario.stop_when_settled=0",
        "scenario.goals=[{t=0,x=0,y=0,yaw=0}]",
        f"scenario.pushes=[{{t=0.5,impulse=[{impulse[0]},{impulse[1]}],duration=0.1}}]",
    )
    assert not result.fell and not result.footsteps  # absorbed standing
    sole = get_robot("mighty").sole
    last = dict(zip(TRACE_COLUMNS, result.trace[-1], strict=True))
    middle_x = 0.5 * (last["left_x"] + last["right_x"]) + 0.5 * (sole.x_min + sole.x_max)
    middle_y = 0.5 * (last["left_y"] + last["right_y"])
    return last["com_x"] - middle_x, last["com_y"] - middle_y


@pytest.mark.parametrize("impulse", [(0.15, 0.0), (0.0, 0.1)])
def test_standing_draws_the_com_back_to_the_middle_of_the_soles(impulse):
    """Standing, the velocity reference draws a pushed COM back between the soles (within 0.2 mm);
    with a zero reference it stays where the push left it (over 1 mm away)."""
    assert math.hypot(*_standing_after_push(impulse, centring=True)) < 2e-4
    assert math.hypot(*_standing_after_push(impulse, centring=False)) > 1e-3
