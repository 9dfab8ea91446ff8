"""The cached, vectorised QP build of herdt-mpc against the frozen pre-optimisation one (reference_qp)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.mpc.herdt import HerdtMpc, HerdtMpcParams, SupportPlan, mean_velocity_map, window_reference
from controllers.mpc.herdt.reference import preview_reference
from controllers.mpc.herdt.stage import STAND
from controllers.mpc.qp import make_backend
from controllers.params import build_params
from controllers.registry import LOCOMOTION_STAGES
from controllers.types import ComState, Pose2
from robots import get_robot
from tests.controllers.mpc import reference_qp
from tests.controllers.mpc.test_herdt import TRANSFER
from workbench.config import load_config
from workbench.loop import simulate
from workbench.paths import resolve_config
from workbench.plants.lipm import LipmParams, LipmPlant

DT = 0.001
RTOL = 1e-9  # relative to the largest entry of each matrix


def assert_close(new: np.ndarray, ref: np.ndarray, name: str) -> None:
    """``new`` equals ``ref`` within RTOL of ``ref``'s largest entry."""
    assert new.shape == ref.shape, (name, new.shape, ref.shape)
    scale = float(np.max(np.abs(ref))) if ref.size else 0.0
    assert np.allclose(new, ref, rtol=RTOL, atol=RTOL * scale), (name, float(np.max(np.abs(new - ref))))


class Coverage:
    """What the compared solves held: standing, hulls, transfers, terminal rows, footstep variables."""

    def __init__(self) -> None:
        self.solves = 0
        self.standing = 0
        self.hull = 0
        self.transfer = 0
        self.variables = 0
        self.known_steps = 0

    def add(self, stage: HerdtMpc, qp) -> None:
        """Count what ``qp`` (built by ``stage``) holds."""
        self.solves += 1
        self.standing += stage._mode == STAND
        self.hull += any(s.hull is not None for s in qp.supports)
        self.transfer += any(s.previous is not None for s in qp.supports)
        self.variables += len(qp.variables) > 0
        self.known_steps += any(step.known is not None for step in qp.steps)


def compare(stage: HerdtMpc, obs, goal: Pose2, k: int, coverage: Coverage) -> None:
    """Build the solve's QP both ways from the same stage state; assert they are the same problem."""
    ref, ref_grid = reference_qp.reference_build(stage, obs, goal, k)
    new, grid = stage._build(obs, goal, k)
    assert grid == ref_grid
    assert new.intervals == ref.intervals
    assert new.variables == ref.variables
    assert new.steps == ref.steps
    assert new.supports == ref.supports
    for name in ("P", "q", "G", "h", "v_ref", "v_preview"):
        assert_close(getattr(new, name), getattr(ref, name), name)
    assert (new.x0 is None) == (ref.x0 is None)
    if ref.x0 is not None:
        assert_close(new.x0, ref.x0, "x0")
    coverage.add(stage, new)


@pytest.fixture
def checked(monkeypatch):
    """Every ``every``-th solve of any herdt-mpc stage is compared with the reference build first.

    The registered stage is replaced by a subclass for the test (a compiled stage's methods
    cannot be patched).
    """
    coverage = Coverage()
    count = [0]

    class CheckedHerdtMpc(HerdtMpc):
        every = 3

        def _solve(self, obs, goal, k):
            count[0] += 1
            if count[0] % self.every == 0:
                compare(self, obs, goal, k, coverage)
            return super()._solve(obs, goal, k)

    monkeypatch.setitem(LOCOMOTION_STAGES._entries, "herdt-mpc", CheckedHerdtMpc)
    return CheckedHerdtMpc, coverage


@pytest.mark.parametrize(
    ("scenario", "duration", "overrides"),
    [
        ("paper_a", 6.0, []),
        ("paper_b", 5.0, ["locomotion.velocity_tracking=instant"]),
        (
            "paper_a",
            5.0,
            [f"locomotion.{key}={value}" for key, value in TRANSFER.items()]
            + ["locomotion.terminal_constraint=capture"],
        ),
        ("paper_c", 5.0, ["locomotion.liftoff_margin=0.012", "locomotion.terminal_constraint=capture"]),
    ],
    ids=["paper_a", "paper_b-instant", "paper_a-transfer-capture", "paper_c-liftoff-capture"],
)
def test_build_equals_reference_along_paper_runs(checked, scenario, duration, overrides):
    """Along lipm runs of the paper scenarios (re-planning every 10 ms) P, q, G, h equal the reference's."""
    _, coverage = checked
    config = load_config(
        resolve_config(scenario),
        [
            "plant.kind=lipm",
            "locomotion.kind=herdt-mpc",
            "locomotion.replan_period=0.01",
            f"scenario.duration={duration}",
            *overrides,
        ],
    )
    simulate(config)
    assert coverage.solves >= 100
    assert coverage.hull >= 1 and coverage.variables >= 1 and coverage.known_steps >= 1
    if "transfer" in scenario or any("transfer" in o for o in overrides):
        assert coverage.transfer >= 1


def drive(goal: Pose2, t_stop: float, push=(0.0, 0.0), zmp_offset=(0.0, 0.0), **settings):
    """Drive herdt-mpc on the lipm plant until ``t_stop`` with a push at 0.15 s and a CoP offset."""
    robot = get_robot("mighty")
    params = build_params(HerdtMpcParams, {"replan_period": 0.01, **settings}, "locomotion")
    stage = LOCOMOTION_STAGES.get("herdt-mpc")(params, robot, DT)  # the checked subclass, in tests that ask
    plant = LipmPlant(LipmParams(), robot, DT)
    obs = plant.reset(Pose2(0.0, robot.rail_half_width, 0.0), Pose2(0.0, -robot.rail_half_width, 0.0))
    stage.reset(obs)
    for k in range(int(round(t_stop / DT))):
        if k == 150:
            plant.push(push, 0.0)
        (x, y, _), (vx, vy, _) = obs.p_world_com, obs.v_world_com
        com = ComState(x, y, vx, vy, measured=True, zmp_offset=zmp_offset)  # as a stabilizer gives it
        obs = plant.step(stage.step(obs, goal, com), None)
        assert not plant.fall.fell, plant.fall.reason
    return stage, obs


def test_build_equals_reference_walking_with_push(checked):
    """The tests' turned walk, pushed, with the transfer support: the same QP both ways.

    No CoP offset: the stage keeps it out of the QP (test_herdt_offset), which the frozen
    build would read from the stage.
    """
    checking, coverage = checked
    checking.every = 2
    goal = Pose2(0.3, -0.1, -0.4)
    mass = get_robot("mighty").mass
    stage, _ = drive(goal, 2.2, push=(0.0, 0.02 * mass), **TRANSFER)
    assert stage.stats()["disturbance_solves"] >= 1  # the push was answered at once
    assert coverage.solves >= 100
    assert coverage.transfer >= 1 and coverage.hull >= 1


def test_build_equals_reference_standing(checked):
    """Standing at the start stance and after stopping near the goal: the same QP both ways."""
    _, coverage = checked
    drive(Pose2(0.0, 0.0, 0.0), 0.5)
    drive(Pose2(0.04, 0.0, 0.0), 3.0, velocity_tracking="instant")
    assert coverage.standing >= 10


def test_solutions_of_both_builds_agree():
    """Solved with one exact solver, both builds give the same first jerk and footsteps (1e-6)."""
    goal = Pose2(0.3, -0.1, math.radians(-20.0))
    backend = make_backend("quadprog")
    for t_stop in (0.35, 0.95, 1.55):
        stage, obs = drive(goal, t_stop, **TRANSFER)
        k = stage._cycle(obs)
        new, _ = stage._build(obs, goal, k)
        ref, _ = reference_qp.reference_build(stage, obs, goal, k)
        a, b = (backend.solve(qp.P, qp.q, qp.G, qp.h) for qp in (new, ref))
        assert a.found and b.found
        (ua_x, ua_y, poses_a), (ub_x, ub_y, poses_b) = new.unpack(a.x), ref.unpack(b.x)
        assert ua_x[0] == pytest.approx(ub_x[0], rel=1e-6, abs=1e-6)
        assert ua_y[0] == pytest.approx(ub_y[0], rel=1e-6, abs=1e-6)
        assert poses_a.keys() == poses_b.keys() and poses_a
        for number, pose in poses_a.items():
            assert pose == pytest.approx(poses_b[number], abs=1e-6)


def test_support_plan_round_trips_its_samples():
    """A plan rebuilt from its per-sample supports has the same samples and the same pattern."""
    stage, obs = drive(Pose2(0.3, -0.1, -0.4), 1.05, **TRANSFER)
    qp = stage.problem(obs, Pose2(0.3, -0.1, -0.4))
    again = SupportPlan.from_samples(qp.supports)
    assert again.samples() == qp.supports
    assert again.pattern == qp.plan.pattern
    assert again.variables == qp.variables


def _grid(first: float) -> tuple[float, ...]:
    return (first, *(0.1,) * 15)


@pytest.mark.parametrize("first", [0.001, 0.037, 0.1])
def test_mean_velocity_and_window_reference_match_reference(first):
    """The cached mean-velocity map and window reference equal the reference ones, past included."""
    rng = np.random.default_rng(7)
    intervals = _grid(first)
    zeta, window = 6.14, 1.6
    c_x, c_y = tuple(rng.normal(size=3)), tuple(rng.normal(size=3))
    v_ref = rng.normal(size=(16, 2))

    def past(t):
        return np.column_stack((np.sin(3 * t), np.cos(2 * t) + t))

    for new, ref in zip(
        mean_velocity_map(intervals, zeta, c_x, c_y, window, past),
        reference_qp.mean_velocity_map(intervals, zeta, c_x, c_y, window, past),
        strict=True,
    ):
        assert_close(new, ref, "mean velocity map")
    assert_close(
        window_reference(intervals, v_ref, window, past),
        reference_qp.window_reference(intervals, v_ref, window, past),
        "window reference",
    )


def test_preview_reference_matches_reference():
    """The previewed velocity and yaw references equal the reference recursion's, saturated or not."""
    params = HerdtMpcParams()
    rng = np.random.default_rng(3)
    for first in (0.001, 0.05, 0.1):
        for _ in range(10):
            body = Pose2(*rng.normal(scale=(0.2, 0.2, 1.0)))
            goal = Pose2(*rng.normal(scale=(0.5, 0.5, 2.0)))
            new = preview_reference(body, goal, _grid(first), params)
            ref = reference_qp.preview_reference(body, goal, _grid(first), params)
            for name in ("v", "yaw", "times"):
                assert np.array_equal(getattr(new, name), getattr(ref, name)), name
