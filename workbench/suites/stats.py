"""How sure a comparison of success counts is: an interval per count, a paired test per pair of stacks.

Every stack of a suite runs the same grid points (scenario, grid levels, seed) on a plant,
so two stacks are compared point by point: only the points where one succeeded and the
other did not tell them apart. Their counts give McNemar's exact test, the two-sided
binomial test of the discordant points at one half. A report makes several such comparisons
at once; Holm's step-down adjustment keeps the chance of any false "better" or "worse" among
them below the significance level. A success rate alone gets the Wilson score interval
(``scipy.stats.binomtest``).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from scipy.stats import binomtest

CONFIDENCE = 0.95  # of the intervals
SIGNIFICANCE = 0.05  # a paired difference is called one below this p-value


def success_interval(successes: int, runs: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a success rate ``successes / runs``, as fractions.

    Raises:
        ValueError: ``runs`` is not positive, or ``successes`` is outside ``[0, runs]``.
    """
    if runs <= 0 or not 0 <= successes <= runs:
        raise ValueError(f"success interval: {successes} successes of {runs} runs")
    ci = binomtest(successes, runs).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the order given (each at most 1)."""
    m = len(p_values)
    order = sorted(range(m), key=lambda i: p_values[i])
    adjusted = [1.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p_values[i]))
        adjusted[i] = running
    return adjusted


def interval_text(successes: int, runs: int) -> str:
    """The Wilson interval of ``successes / runs`` in percent, ``lo-hi%`` ("-" without runs)."""
    if runs <= 0:
        return "-"
    lo, hi = success_interval(successes, runs)
    return f"{100 * lo:.1f}-{100 * hi:.1f}%"


@dataclass(frozen=True)
class PairedOutcomes:
    """Two stacks on the grid points both ran (one plant): where they differ, and McNemar's p-value."""

    stack: str
    baseline: str
    plant: str
    points: int  # grid points both ran
    successes: int  # of ``stack`` on those points
    baseline_successes: int
    only_stack: int  # points where ``stack`` succeeded and the baseline did not
    only_baseline: int  # and the other way round
    p_value: float  # exact two-sided McNemar test; 1.0 when no point differs

    def verdict(self, p_value: float | None = None) -> str:
        """``better``, ``worse`` or ``not significant`` against the baseline at :data:`SIGNIFICANCE`.

        Args:
            p_value: the p-value to judge by (an adjusted one); default :attr:`p_value`.
        """
        if (self.p_value if p_value is None else p_value) >= SIGNIFICANCE:
            return "not significant"
        return "better" if self.only_stack > self.only_baseline else "worse"


def _point(row: Mapping[str, Any]) -> tuple:
    """A run's grid point: robot, scenario, grid levels and seed (the stack and plant aside)."""
    params = json.dumps(row.get("params") or {}, sort_keys=True)
    return (row.get("robot"), row["scenario"], params, row.get("seed"))


def paired_outcomes(
    rows: Iterable[Mapping[str, Any]], stack: str, baseline: str, plant: str
) -> PairedOutcomes | None:
    """``stack`` against ``baseline`` on ``plant``, over the grid points both ran; None if there is none."""
    success: dict[str, dict[tuple, bool]] = {stack: {}, baseline: {}}
    for row in rows:
        if row["plant"] == plant and row["stack"] in success:
            success[row["stack"]][_point(row)] = bool(row["success"])
    a, b = success[stack], success[baseline]
    points = [p for p in a if p in b]
    if not points:
        return None
    only_a = sum(a[p] and not b[p] for p in points)
    only_b = sum(b[p] and not a[p] for p in points)
    discordant = only_a + only_b
    p_value = 1.0 if discordant == 0 else float(binomtest(only_a, discordant, 0.5).pvalue)
    return PairedOutcomes(
        stack=stack,
        baseline=baseline,
        plant=plant,
        points=len(points),
        successes=sum(a[p] for p in points),
        baseline_successes=sum(b[p] for p in points),
        only_stack=only_a,
        only_baseline=only_b,
        p_value=p_value,
    )
