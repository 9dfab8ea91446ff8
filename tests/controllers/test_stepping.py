"""Tests of the stepping lifecycle shared by every stepping stage: lift-off, latching, touchdown."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from controllers.params import param
from controllers.stepping import DOUBLE, STAND, SWING, SteppingComStage, SteppingParams
from controllers.types import Foot, FootstepPlan, Phase, Pose2
from workbench.plants.lipm import LipmParams, LipmPlant


@dataclass(frozen=True)
class _Params(SteppingParams):
    step_time: float = param(0.6, "s", "time from the start of a step to touchdown", gt=0.0)
    shift_time: float = param(0.2, "s", "time the ZMP takes to move onto the support sole", gt=0.0)


class _Shift(SteppingComStage):
    """A minimal law: the ZMP slides from the stance centre onto the support sole, then stays there."""

    Params = _Params

    def schedule(self, obs, plan, t):
        s = self.stepping
        if s.mode != SWING:
            if plan.swing is None:
                s.stand()
                return
            if s.mode == STAND:
                s.begin(plan.swing, t, t + self.params.step_time, t + self.params.shift_time)
            else:
                s.foot = plan.swing
        s.aim(obs, plan.T_world_target or s.target)

    def law(self, obs, com, t):
        s = self.stepping
        cx, cy = s.stance_centre()
        if s.mode == STAND:
            return cx, cy
        px, py = s.sole_centre(s.placed[s.foot.other])
        u = min(1.0, (t - s.t_start) / self.params.shift_time)
        return cx + u * (px - cx), cy + u * (py - cy)


def _run(mighty, plan_of, cycles, **params):
    dt, w = 0.001, mighty.rail_half_width
    plant = LipmPlant(LipmParams(), mighty, dt)
    obs = plant.reset(Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0))
    stage = _Shift(_Params(**params), mighty, dt)
    stage.reset(obs)
    log = []
    for k in range(cycles):
        view = stage.view(None)
        command = stage.step(obs, plan_of(k, view))
        log.append((obs.t, view, command, stage.stepping.mode))
        obs = plant.step(command, None)
    return stage, log


def test_liftoff_waits_for_the_zmp_inside_the_support_sole(mighty):
    """The foot lifts off in the first cycle whose ZMP is liftoff_margin inside the support sole."""
    target = Pose2(0.05, mighty.rail_half_width, 0.0)
    stage, log = _run(mighty, lambda k, v: FootstepPlan(Foot.LEFT, target, 1.0), 400, liftoff_margin=0.01)
    first = next(i for i, entry in enumerate(log) if entry[3] == SWING)
    support = Pose2(0.0, -mighty.rail_half_width, 0.0)
    for _, _, command, mode in log[:first]:
        assert mode == DOUBLE and command.phase is Phase.DOUBLE
    zx, zy = log[first][2].p_world_zmp
    from controllers.geometry import in_sole

    assert in_sole(support, mighty.sole, zx, zy, 0.01)
    assert not in_sole(support, mighty.sole, *log[first - 1][2].p_world_zmp, 0.01)
    assert log[first][2].phase is Phase.LEFT_SUPPORT.single(Foot.RIGHT)


def test_the_foot_is_latched_from_liftoff_and_the_plan_may_switch_before(mighty):
    """Before lift-off the plan may switch feet; after it, the footstep stage sees the foot latched."""
    w = mighty.rail_half_width

    def plan_of(k, view):
        foot = Foot.RIGHT if k < 50 else Foot.LEFT  # switches at 50 ms, before the ZMP arrives
        target = Pose2(0.05, w if foot is Foot.LEFT else -w, 0.0)
        return FootstepPlan(foot, target, 1.0)

    stage, log = _run(mighty, plan_of, 700)
    first = next(i for i, entry in enumerate(log) if entry[3] == SWING)
    assert all(entry[1].swing_latched is None for entry in log[: first + 1])
    assert log[first + 1][1].swing_latched is Foot.LEFT
    assert log[first][2].swing is Foot.LEFT


def test_touchdown_at_the_step_time_puts_the_foot_where_it_landed(mighty):
    """The swing lands at t_start + step_time on the target; the landed pose becomes its placed pose."""
    target = Pose2(0.05, mighty.rail_half_width, 0.1)
    stage, log = _run(mighty, lambda k, v: FootstepPlan(Foot.LEFT, target, 1.0), 700)
    i = next(i for i, entry in enumerate(log) if entry[2].touchdown)
    t, _, command, _ = log[i]
    assert t + 0.001 == pytest.approx(0.6, abs=1e-9)
    assert command.T_world_left == pytest.approx(target, abs=1e-9)
    assert stage.stepping.placed.left == command.T_world_left
    assert stage.stats()["touchdowns"] == 1
    # after touchdown: standing, nothing latched, no time left
    assert log[i + 1][1].swing_latched is None and log[i + 1][1].time_to_touchdown is None
    # the grounded foot was commanded where it stood through the swing
    assert all(entry[2].T_world_right == Pose2(0.0, -mighty.rail_half_width, 0.0) for entry in log[: i + 1])


def test_liftoff_is_forced_after_the_longest_wait(mighty):
    """A ZMP that never enters the support sole (a margin wider than it) lifts off after max_liftoff_wait."""
    target = Pose2(0.05, mighty.rail_half_width, 0.0)
    stage, log = _run(
        mighty,
        lambda k, v: FootstepPlan(Foot.LEFT, target, 1.0),
        900,
        liftoff_margin=0.05,
        max_liftoff_wait=0.3,
    )
    first = next(i for i, entry in enumerate(log) if entry[3] == SWING)
    assert log[first][0] == pytest.approx(0.2 + 0.3, abs=1e-9)  # nominal lift-off + the wait
    assert stage.stats()["liftoffs_forced"] == 1


def test_a_withdrawn_step_stands(mighty):
    """A plan without a step in double support withdraws the step: standing, the ZMP back to the centre."""
    target = Pose2(0.05, mighty.rail_half_width, 0.0)
    stage, log = _run(
        mighty, lambda k, v: FootstepPlan(Foot.LEFT, target, 1.0) if k < 30 else FootstepPlan(None, None), 60
    )
    assert log[29][3] == DOUBLE and log[30][3] == STAND
    assert log[30][2].swing is None and log[30][2].T_world_target is None


def test_the_zmp_is_saturated_into_the_soles_shrunk_by_zmp_margin(mighty):
    """zmp_margin: in a swing the ZMP is clipped into the support sole less the margin, in double
    support into the hull of both shrunk soles; lift-off still tests the whole sole."""
    from controllers.params import ParameterError
    from controllers.stepping import Stepping

    w = mighty.rail_half_width
    s = Stepping(mighty, 0.001, 0.02, True, zmp_margin=0.01)
    s.placed.put(Foot.LEFT, Pose2(0.0, w, 0.0))
    s.placed.put(Foot.RIGHT, Pose2(0.0, -w, 0.0))
    sole = mighty.sole
    s.mode = DOUBLE
    assert s.saturate(1.0, 0.0)[0] == pytest.approx(sole.x_max - 0.01)
    s.mode, s.foot = SWING, Foot.RIGHT  # the left foot supports
    x, y = s.saturate(0.0, 1.0)
    assert y == pytest.approx(w + sole.y_max - 0.01) and x == pytest.approx(0.0)
    assert s.in_support_sole(0.0, w + sole.y_max - 0.005)  # inside the whole sole
    with pytest.raises(ParameterError, match="zmp_margin"):
        Stepping(mighty, 0.001, 0.02, True, zmp_margin=0.05)
