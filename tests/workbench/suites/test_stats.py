"""Tests of the statistics of a comparison: Wilson intervals, Holm's adjustment, McNemar's paired test."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from workbench.suites.stats import SIGNIFICANCE, holm, paired_outcomes, success_interval


def test_wilson_interval_matches_the_closed_form():
    """5 of 10 and 0 of 10 give the Wilson score interval's closed-form bounds."""
    z = 1.959963984540054  # the 97.5 % normal quantile

    def wilson(k, n):
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        return centre - half, centre + half

    for k, n in ((5, 10), (0, 10), (98, 100)):
        lo, hi = success_interval(k, n)
        assert (lo, hi) == pytest.approx(wilson(k, n), abs=1e-9)
        assert 0.0 <= lo <= k / n <= hi <= 1.0


@pytest.mark.parametrize(("k", "n"), [(3, 0), (-1, 5), (6, 5)])
def test_wilson_interval_refuses_impossible_counts(k, n):
    """A count outside [0, runs], or no runs, is an error that names both numbers."""
    with pytest.raises(ValueError, match=f"{k} successes of {n} runs"):
        success_interval(k, n)


def test_holm_adjusts_step_down_and_keeps_the_order():
    """Holm: the smallest p times m, the next times m - 1, never below the previous adjusted one."""
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])
    assert holm([]) == []


@given(st.lists(st.floats(0.0, 1.0), max_size=12))
def test_holm_never_lowers_a_p_value_and_stays_a_probability(ps):
    """Each adjusted p-value lies between the raw one and 1, and the ranking is kept."""
    adjusted = holm(ps)
    assert all(p <= a <= 1.0 for p, a in zip(ps, adjusted, strict=True))
    for i in range(len(ps)):
        for j in range(len(ps)):
            if ps[i] < ps[j]:
                assert adjusted[i] <= adjusted[j]


def _rows(stack, outcomes, plant="pybullet", offset=0):
    return [
        {"stack": stack, "plant": plant, "robot": "mighty", "scenario": "s", "params": {"g": i + offset},
         "seed": 0, "success": ok}
        for i, ok in enumerate(outcomes)
    ]  # fmt: skip


def test_mcnemar_counts_only_the_points_where_the_stacks_differ():
    """Ten points won by the stack alone: p = 2 / 2^10; a point one stack did not run is left out."""
    rows = _rows("a", [True] * 10 + [True] * 5) + _rows("b", [False] * 10 + [True] * 5)
    rows += _rows("a", [True], offset=100)  # run by "a" only
    rows += _rows("b", [False] * 15, plant="mujoco")  # another plant
    c = paired_outcomes(rows, "a", "b", "pybullet")
    assert (c.points, c.successes, c.baseline_successes, c.only_stack, c.only_baseline) == (15, 15, 5, 10, 0)
    assert c.p_value == pytest.approx(2 * 0.5**10)
    assert c.verdict() == "better"
    reverse = paired_outcomes(rows, "b", "a", "pybullet")
    assert reverse.p_value == c.p_value and reverse.verdict() == "worse"
    assert c.verdict(SIGNIFICANCE) == "not significant"  # judged by an adjusted p-value


def test_mcnemar_on_equal_outcomes_or_no_common_point():
    """The same outcome everywhere is p = 1; no point run by both is no comparison."""
    rows = _rows("a", [True, False, True]) + _rows("b", [True, False, True])
    c = paired_outcomes(rows, "a", "b", "pybullet")
    assert c.p_value == 1.0 and c.verdict() == "not significant"
    assert paired_outcomes(rows, "a", "b", "mujoco") is None


@given(st.lists(st.tuples(st.booleans(), st.booleans()), min_size=1, max_size=60))
def test_mcnemar_is_symmetric_in_the_two_stacks(pairs):
    """Swapping the two stacks swaps their counts and keeps the p-value, in (0, 1]."""
    rows = _rows("a", [x for x, _ in pairs]) + _rows("b", [y for _, y in pairs])
    ab, ba = paired_outcomes(rows, "a", "b", "pybullet"), paired_outcomes(rows, "b", "a", "pybullet")
    assert (ab.only_stack, ab.only_baseline) == (ba.only_baseline, ba.only_stack)
    assert ab.p_value == pytest.approx(ba.p_value) and 0.0 < ab.p_value <= 1.0
