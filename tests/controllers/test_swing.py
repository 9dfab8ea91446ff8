"""Tests of the swing-foot law (16): the reach interval under an acceleration bound."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.swing import SwingFoot, reach_interval
from controllers.types import Pose2


def _peak_acceleration(x: float, v: float, target: float, T: float) -> float:
    """Largest |acceleration| of the cubic from (x, v) to target at rest in T (at an end)."""
    e = target - x
    return max(abs(6.0 * e / T**2 - 4.0 * v / T), abs(-6.0 * e / T**2 + 2.0 * v / T))


@pytest.mark.parametrize("seed", range(5))
def test_reach_interval_is_exactly_the_targets_within_the_bound(seed):
    """Its ends need exactly the bound, a point inside less, a point 1 mm outside more."""
    rng = np.random.default_rng(seed)
    for _ in range(200):
        T = rng.uniform(0.02, 0.8)
        A = rng.uniform(1.0, 20.0)
        v = rng.uniform(-0.9, 0.9) * A * T  # |v| < A T: the foot can stop in time
        x = rng.uniform(-1.0, 1.0)
        lo, hi = reach_interval(x, v, T, A)
        assert lo < hi
        for end in (lo, hi):
            assert _peak_acceleration(x, v, end, T) == pytest.approx(A, rel=1e-9)
        assert _peak_acceleration(x, v, 0.5 * (lo + hi), T) < A
        assert _peak_acceleration(x, v, lo - 1e-3, T) > A
        assert _peak_acceleration(x, v, hi + 1e-3, T) > A


def test_reach_interval_collapses_when_the_foot_cannot_stop():
    """|v| > A T: the least-acceleration landing point x + v T / 2."""
    lo, hi = reach_interval(0.1, 2.0, 0.1, 5.0)
    assert lo == hi == pytest.approx(0.1 + 2.0 * 0.1 / 2.0)


def test_reach_interval_shrinks_to_the_current_landing_point():
    """A foot following its cubic keeps that cubic's target inside a shrinking interval."""
    foot = SwingFoot(0.02, 0.001)
    foot.start(Pose2(0.0, 0.0, 0.0))
    target = Pose2(0.12, -0.03, 0.3)
    T = 0.6
    widths = []
    for k in range(599):
        foot.advance(target, T - k * 0.001, k / 600)
        pose, (vx, vy, vyaw) = foot.state()
        left = T - (k + 1) * 0.001
        lo, hi = reach_interval(pose.x, vx, left, 3.0)
        assert lo - 1e-9 <= target.x <= hi + 1e-9
        widths.append(hi - lo)
    assert widths[-1] < 1e-5 < widths[0]
