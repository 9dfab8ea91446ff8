"""Report tables, after qpbenchmark: success rates, shifted geometric means, timing, pushes.

Success rates come with their Wilson interval, and every stack is compared with the baseline
on the grid points both ran, by McNemar's exact test (:mod:`workbench.suites.stats`).

Metrics are compared as *shifted geometric means* over the runs of a stack on a plant,
``sgm = exp(mean(log(v + shift))) - shift``, and normalised by the best stack on the same
plant as the ratio of the geometric means of ``v + shift`` (1.0 = best; the shift keeps a
zero, e.g. a reaction delay of 0 s, from dominating). A run that failed the metric's
criterion is scored at the metric's *tolerance* (e.g. a run that never reached its goal
counts as reaching it at the end of the run).
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.report.data import SuiteData
from workbench.suites.stats import (
    CONFIDENCE,
    SIGNIFICANCE,
    PairedOutcomes,
    holm,
    interval_text,
    paired_outcomes,
)
from workbench.suites.tally import tally
from workbench.suites.worker import FAILED_OUTCOMES

BASELINE_STACK = "rail-zmp"
TIMING_STAGES = (
    "footstep", "com", "footstep+com", "locomotion", "stabilizer", "ik", "plant", "physics", "control",
    "cycle",
)  # fmt: skip


@dataclass(frozen=True)
class Table:
    """A titled table (the title goes on its own line, so that two reports diff cleanly)."""

    title: str
    headers: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    note: str = ""


@dataclass(frozen=True)
class MetricSpec:
    """How a metric is compared across stacks."""

    column: str
    title: str
    unit: str
    shift: float
    tolerance: float | None  # failure score; None: the run's duration [s]
    scored_on: str = "success"  # "success": failures of the suite's criterion get the tolerance;
    # "missing": only a missing value does (the metric is meaningful for falls too)


METRICS: dict[str, MetricSpec] = {
    spec.column: spec
    for spec in (
        MetricSpec("time_to_reach_s", "time to reach the final goal", "s", 0.1, None),
        MetricSpec("goal_error_m", "final goal error", "m", 1e-3, 0.5),
        MetricSpec("zmp_tracking_rms_m", "desired vs measured ZMP, RMS", "m", 1e-3, 0.05),
        MetricSpec("steps", "steps taken", "-", 1.0, 50.0),
        MetricSpec(
            "touchdown_cp_error_max_m",
            "capture point at touchdown, largest miss of the landed sole's centre",
            "m",
            1e-3,
            0.2,
            "missing",
        ),
        MetricSpec(
            "touchdown_cp_error_rms_m",
            "capture point at touchdown, RMS miss of the landed sole's centre",
            "m",
            1e-3,
            0.2,
            "missing",
        ),
        MetricSpec("cycle_median_us", "compute per cycle, median", "us", 1.0, None, "missing"),
        MetricSpec(
            "locomotion_median_us", "locomotion compute per cycle, median", "us", 1.0, None, "missing"
        ),
        MetricSpec("target_delay_s", "footstep target reaction delay", "s", 1e-3, None, "missing"),
        MetricSpec("zmp_delay_s", "ZMP command reaction delay", "s", 1e-3, None, "missing"),
    )
}


def label(stack: str, plant: str) -> str:
    """Row label of a stack on a plant."""
    return f"{stack} ({plant})"


def _fmt(value: float | None, digits: int = 3) -> str:
    """A number for a table: integers of large values, 2 decimals from 1, 3 significant below."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if abs(value) < 1e-9:
        return "0"
    if abs(value) >= 100 or (float(value).is_integer() and abs(value) < 1e6):
        return f"{value:.0f}"
    if abs(value) >= 1:
        return f"{value:.2f}"
    return f"{value:.{digits}g}"


def shifted_geometric_mean(values: Sequence[float], shift: float) -> float:
    """``exp(mean(log(v + shift))) - shift`` (values clipped at 0)."""
    v = np.maximum(np.asarray(values, dtype=float), 0.0)
    sgm = float(np.exp(np.mean(np.log(v + shift))) - shift)
    return 0.0 if abs(sgm) < 1e-12 * max(shift, 1.0) else sgm


def _p(value: float) -> str:
    """A p-value in a table or a sentence: two significant digits."""
    return "1" if value >= 1.0 else f"{value:.2g}"


def success_table(suite: SuiteData) -> Table:
    """Runs, success rate (with its interval), falls and failures per stack and plant."""
    criterion = suite.record.get("options", {}).get("success", "reached")
    rows = []
    for t in tally(suite.rows):
        cp = "-" if t.cp_error_max_m is None else f"{1e3 * t.cp_error_max_m:.1f}"
        rows.append(
            (
                t.stack, t.plant, str(t.runs), f"{100 * t.success_rate:.1f}%",
                interval_text(t.successes, t.runs), str(t.fell), str(t.stalled), str(t.failed), cp,
            )
        )  # fmt: skip
    return Table(
        f"{suite.name}: success rate per stack (success = {criterion})",
        (
            "stack",
            "plant",
            "runs",
            "success",
            f"{100 * CONFIDENCE:.0f}% interval",
            "fell",
            "stalled",
            "failed",
            "cp error max [mm]",
        ),  # fmt: skip
        tuple(rows),
        f"interval = the Wilson score interval of the success rate at {100 * CONFIDENCE:.0f}% confidence; "
        "stalled = no touchdown for scenario.stall_time away from the goal; failed = the run raised, was "
        "refused (invalid), diverged (NaN) or exceeded its wall-clock limit; cp error = the capture point's "
        "distance to the landed sole's centre at a touchdown, the largest over the runs",
    )


def paired_comparisons(
    suite: SuiteData, baseline: str = BASELINE_STACK
) -> list[tuple[PairedOutcomes, float]]:
    """Every other stack against ``baseline`` on each plant, over the grid points both ran.

    Returns:
        Each comparison with its p-value adjusted by Holm's method over all of them.
    """
    found = []
    for stack, plant in suite.pairs():
        if stack != baseline:
            paired = paired_outcomes(suite.rows, stack, baseline, plant)
            if paired is not None:
                found.append(paired)
    return list(zip(found, holm([c.p_value for c in found]), strict=True))


def paired_table(suite: SuiteData, baseline: str = BASELINE_STACK) -> Table | None:
    """Each stack against ``baseline`` point by point (McNemar's exact test); None without pairs."""
    rows = [
        (
            c.stack, c.plant, str(c.points), f"{c.successes} / {c.baseline_successes}", str(c.only_stack),
            str(c.only_baseline), _p(c.p_value), _p(adjusted), c.verdict(adjusted),
        )
        for c, adjusted in paired_comparisons(suite, baseline)
    ]  # fmt: skip
    if not rows:
        return None
    return Table(
        f"{suite.name}: each stack against {baseline} on the same grid points",
        (
            "stack",
            "plant",
            "points",
            f"successes (stack / {baseline})",
            "stack only",
            f"{baseline} only",
            "p (McNemar, exact)",
            "p (Holm)",
            f"at {SIGNIFICANCE:g}",
        ),  # fmt: skip
        tuple(rows),
        f"stack only, {baseline} only = the points where one of the two succeeded and the other did not, "
        "the only ones that tell them apart; p = the two-sided binomial test of those points at one half; "
        f"p (Holm) = adjusted over the {len(rows)} comparisons of this table; better or worse when it is "
        f"below {SIGNIFICANCE:g}",
    )


def outcomes_by_scenario(suite: SuiteData) -> Table | None:
    """Outcome of every (scenario, stack, plant) when a suite has few runs per scenario."""
    scenarios = list(dict.fromkeys(r["scenario"] for r in suite.rows))
    if len(scenarios) < 2:
        return None
    pairs = suite.pairs()
    rows = []
    for scenario in scenarios:
        cells = [scenario]
        for stack, plant in pairs:
            group = [
                r for r in suite.rows if (r["scenario"], r["stack"], r["plant"]) == (scenario, stack, plant)
            ]
            outcomes = sorted({r["outcome"] for r in group})
            ok = sum(bool(r["success"]) for r in group)
            cells.append(f"{'/'.join(outcomes) or '-'} ({ok}/{len(group)})")
        rows.append(tuple(cells))
    return Table(
        f"{suite.name}: outcome per scenario and stack (successes/runs)",
        ("scenario", *(label(s, p) for s, p in pairs)),
        tuple(rows),
    )


def _score(row: Mapping[str, Any], spec: MetricSpec) -> float | None:
    value = row.get(spec.column)
    failed = row["outcome"] in FAILED_OUTCOMES or (spec.scored_on == "success" and not row["success"])
    if value is None or failed:
        if spec.scored_on == "missing" and row["outcome"] in FAILED_OUTCOMES and spec.tolerance is None:
            if spec.column.endswith("_us"):
                return None  # no timing from a run that did not run
        tolerance = spec.tolerance if spec.tolerance is not None else row.get("duration_s")
        return None if tolerance is None else float(tolerance)
    return float(value)


def metric_table(suite: SuiteData, column: str) -> Table | None:
    """Shifted geometric mean of ``column`` per stack and plant, normalised by the best."""
    spec = METRICS.get(column)
    if spec is None:
        return None
    per_pair: dict[tuple[str, str], list[float]] = {}
    scored: dict[tuple[str, str], int] = {}
    for row in suite.rows:
        key = (row["stack"], row["plant"])
        value = _score(row, spec)
        if value is None:
            continue
        per_pair.setdefault(key, []).append(value)
        raw = row.get(spec.column)
        scored[key] = scored.get(key, 0) + int(value != raw)
    if not per_pair:
        return None
    sgm = {key: shifted_geometric_mean(v, spec.shift) for key, v in per_pair.items()}
    best = {}
    for (_, plant), value in sgm.items():
        best[plant] = min(best.get(plant, math.inf), value)
    rows = []
    for (stack, plant), value in sgm.items():
        ratio = (value + spec.shift) / (best[plant] + spec.shift)
        rows.append(
            (
                stack,
                plant,
                f"{ratio:.2f}",
                _fmt(value),
                str(len(per_pair[(stack, plant)])),
                str(scored[(stack, plant)]),
            )
        )
    unit = "" if spec.unit == "-" else f" {spec.unit}"
    if spec.column.endswith("_us"):
        note = "runs that failed before giving timings are left out"
    else:
        what = "no value" if spec.scored_on == "missing" else "runs without success"
        tolerance = "the run's duration" if spec.tolerance is None else f"{_fmt(spec.tolerance)}{unit}"
        note = f"failures ({what}) scored at {tolerance}"
    return Table(
        f"{suite.name}: {spec.title} [{spec.unit}], shifted geometric mean"
        f" (shift {_fmt(spec.shift)}), 1.0 = best",
        ("stack", "plant", "ratio", f"sgm [{spec.unit}]", "runs", "scored at tolerance"),
        tuple(sorted(rows, key=lambda r: (r[1], float(r[2])))),
        note,
    )


def _stage_stats(rows: Sequence[Mapping[str, Any]], stage: str) -> tuple[float, float, float] | None:
    stats = [
        r["timing_us"][stage]
        for r in rows
        if isinstance(r.get("timing_us"), Mapping) and stage in r["timing_us"]
    ]
    stats = [s for s in stats if all(isinstance(s.get(k), (int, float)) for k in ("median", "p99", "max"))]
    if not stats:
        return None
    return (
        statistics.median(s["median"] for s in stats),
        statistics.median(s["p99"] for s in stats),
        max(s["max"] for s in stats),
    )


def timing_table(suite: SuiteData) -> Table:
    """Median, p99 and max compute per cycle, per stage, stack and plant [us]."""
    rows = []
    for stack, plant in suite.pairs():
        group = [r for r in suite.rows if (r["stack"], r["plant"]) == (stack, plant)]
        for stage in TIMING_STAGES:
            stats = _stage_stats(group, stage)
            if stats is not None:
                rows.append((stack, plant, stage, *(_fmt(v) for v in stats)))
    return Table(
        f"{suite.name}: compute per cycle per stage [us] (median and p99: medians over runs; max: over runs)",
        ("stack", "plant", "stage", "median", "p99", "max"),
        tuple(rows),
    )


def timing_ratio_table(suite: SuiteData, baseline: str = BASELINE_STACK) -> Table:
    """Median and p99 compute of each stack over the baseline stack's, per stage, on the same plant."""
    columns = (("locomotion", 0), ("locomotion", 1), ("ik", 0), ("plant", 0), ("cycle", 0), ("cycle", 1))
    rows = []
    note = ""
    stacks = [s for s, _ in suite.pairs()]
    if baseline not in stacks:  # stacks labelled with their IK (several IKs in one suite)
        baseline = next((s for s in stacks if s.startswith(f"{baseline} + ")), baseline)
    for stack, plant in suite.pairs():
        group = [r for r in suite.rows if (r["stack"], r["plant"]) == (stack, plant)]
        base = [r for r in suite.rows if (r["stack"], r["plant"]) == (baseline, plant)]
        cells = [stack, plant]
        for stage, i in columns:
            mine, ref = _stage_stats(group, stage), _stage_stats(base, stage)
            cells.append(f"{mine[i] / ref[i]:.2f}" if mine and ref and ref[i] > 0 else "-")
        rows.append(tuple(cells))
    if not any(s == baseline for s, _ in suite.pairs()):
        note = f"no {baseline} runs in this suite: no ratios"
    return Table(
        f"{suite.name}: compute per cycle relative to {baseline} (1.0 = same cost)",
        ("stack", "plant", *(f"{stage} {'median' if i == 0 else 'p99'}" for stage, i in columns)),
        tuple(rows),
        note,
    )


def push_envelope(
    suite: SuiteData, magnitude: str, direction: str, phase: str | None, by: str | None = None
) -> dict[tuple[str, str], dict[float, float]]:
    """Per (stack, plant), per direction [deg]: the largest impulse [N s] survived at every
    phase, with every smaller impulse survived too (0 when the smallest already falls).

    ``by``: a further grid path (``stabilizer.kind``) whose values get an envelope each, the
    stack labelled ``stack, kind = value`` (its last component).
    """
    out: dict[tuple[str, str], dict[float, float]] = {}
    groups: dict[tuple[str, str], list[dict]] = {}
    for stack, plant in suite.pairs():
        for r in suite.rows:
            if (r["stack"], r["plant"]) != (stack, plant):
                continue
            name = stack
            if by is not None:
                name = f"{stack}, {by.rsplit('.', 1)[-1]} = {(r['params'] or {}).get(by)}"
            groups.setdefault((name, plant), []).append(r)
    for (stack, plant), group in groups.items():
        by_dir: dict[float, dict[float, bool]] = {}
        for r in group:
            params = r["params"] or {}
            if magnitude not in params or direction not in params:
                continue
            d, m = float(params[direction]), float(params[magnitude])
            ok = bool(r["success"])
            by_dir.setdefault(d, {})
            by_dir[d][m] = by_dir[d].get(m, True) and ok
        envelope = {}
        for d, survived in sorted(by_dir.items()):
            largest = 0.0
            for m in sorted(survived):
                if not survived[m]:
                    break
                largest = m
            envelope[d] = largest
        out[(stack, plant)] = envelope
    return out


def push_table(suite: SuiteData, envelope: Mapping[tuple[str, str], Mapping[float, float]]) -> Table:
    """The push envelope as a table: stacks by direction."""
    directions = sorted({d for env in envelope.values() for d in env})
    rows = [
        (stack, plant, *(_fmt(env.get(d)) for d in directions)) for (stack, plant), env in envelope.items()
    ]
    return Table(
        f"{suite.name}: largest impulse survived at every phase [N s], per push direction [deg]",
        ("stack", "plant", *(f"{d:g} deg" for d in directions)),
        tuple(rows),
        "0 deg = forward (+x), 90 deg = left (+y); every smaller impulse in the grid was survived too",
    )


def responsiveness_table(suite: SuiteData) -> Table:
    """Reaction delays to a goal change [ms] per stack: median, max, and how many within a cycle."""
    rows = []
    for stack, plant in suite.pairs():
        group = [r for r in suite.rows if (r["stack"], r["plant"]) == (stack, plant)]
        cells = [stack, plant, str(len(group))]
        for column in ("target_delay_s", "zmp_delay_s"):
            values = [r[column] for r in group if r.get(column) is not None]
            never = len(group) - len(values)
            if values:
                within = sum(v <= 1e-3 + 1e-9 for v in values)
                cells += [
                    _fmt(1e3 * statistics.median(values)),
                    _fmt(1e3 * max(values)),
                    f"{within}",
                    str(never),
                ]
            else:
                cells += ["-", "-", "0", str(never)]
        rows.append(tuple(cells))
    return Table(
        f"{suite.name}: reaction delay to a goal change [ms]",
        ("stack", "plant", "runs",
         "target median", "target max", "target <= 1 cycle", "target never",
         "ZMP median", "ZMP max", "ZMP <= 1 cycle", "ZMP never"),
        tuple(rows),
        "delay from the first cycle that sees the new goal to the first cycle where the footstep target "
        "(target_x/y/yaw) or the ZMP command (zmp_des_x/y) differs by > 1e-6 m or rad from the same run "
        "without the change; 0 ms = the same cycle",
    )  # fmt: skip


def goal_change_table(suite: SuiteData, x_path: str, y_path: str) -> Table:
    """Per stack and second goal: the change-time window in which the goal was reached."""
    rows = []
    for stack, plant in suite.pairs():
        group = [r for r in suite.rows if (r["stack"], r["plant"]) == (stack, plant)]
        goals = list(dict.fromkeys((r["params"] or {}).get(y_path) for r in group))
        for goal in goals:
            sub = [r for r in group if (r["params"] or {}).get(y_path) == goal]
            ok = sorted(float(r["params"][x_path]) for r in sub if r["success"])
            fell = sorted(float(r["params"][x_path]) for r in sub if r["outcome"] == "fell")
            reach = [r["time_to_reach_s"] for r in sub if r["success"] and r["time_to_reach_s"] is not None]
            steps = [r["steps"] for r in sub if r["success"] and r["steps"] is not None]
            rows.append((
                stack, plant, str(goal), f"{len(ok)}/{len(sub)}",
                f"{_fmt(fell[0])}" if fell else "-",
                _fmt(statistics.median(reach)) if reach else "-",
                _fmt(statistics.median(steps)) if steps else "-",
            ))  # fmt: skip
    return Table(
        f"{suite.name}: per second goal, reached runs, first fall time and medians over reached runs",
        ("stack", "plant", "second goal", "reached", "earliest change time that fell [s]",
         "time to reach [s]", "steps"),
        tuple(rows),
    )  # fmt: skip


def cross_plant_table(suite: SuiteData) -> Table | None:
    """Per stack and pair of forward-dynamics plants: grid points with the same outcome, and who fell.

    A grid point is a run's scenario, grid levels and seed; two plants agree on it when their
    outcomes are equal. None when no stack ran on two plants (``lipm`` is left out: a reduced
    model, not another simulator of the same robot).
    """
    groups: dict[tuple[str, tuple], dict[str, str]] = {}
    for r in suite.rows:
        if r["plant"] == "lipm":
            continue
        point = (r["scenario"], tuple(sorted((r.get("params") or {}).items())), r.get("seed"))
        groups.setdefault((r["stack"], point), {})[r["plant"]] = r["outcome"]
    plants = sorted({p for outcomes in groups.values() for p in outcomes})
    rows = []
    for stack in dict.fromkeys(key[0] for key in groups):
        for i, a in enumerate(plants):
            for b in plants[i + 1 :]:
                both = [o for (s, _), o in groups.items() if s == stack and a in o and b in o]
                if not both:
                    continue
                same = sum(o[a] == o[b] for o in both)
                only_a = sum(o[a] == "fell" and o[b] != "fell" for o in both)
                only_b = sum(o[b] == "fell" and o[a] != "fell" for o in both)
                rows.append(
                    (
                        stack,
                        f"{a} / {b}",
                        str(len(both)),
                        f"{100 * same / len(both):.1f}%",
                        str(only_a),
                        str(only_b),
                    )
                )
    if not rows:
        return None
    return Table(
        f"{suite.name}: agreement of outcomes between plants (same grid point)",
        ("stack", "plants", "points", "same outcome", "fell on the first only", "fell on the second only"),
        tuple(rows),
    )


def findings(suite: SuiteData) -> tuple[str, ...]:
    """Sentences generated from a suite's numbers (none is written by hand).

    Successes per stack and plant against the baseline stack, where the falls of each stack
    happened in the step (the time left before a touchdown when the goal changed), the
    largest capture-point miss at a touchdown, and the agreement between plants.
    """
    out: list[str] = []
    criterion = suite.record.get("options", {}).get("success", "reached")
    by_plant: dict[str, list] = {}
    for t in tally(suite.rows):
        by_plant.setdefault(t.plant, []).append(t)
    paired = {(c.stack, c.plant): (c, adjusted) for c, adjusted in paired_comparisons(suite)}
    for plant, ts in by_plant.items():
        base = next((t for t in ts if t.stack == BASELINE_STACK), None)
        for t in ts:
            if base is not None and t is not base:
                ci, base_ci = interval_text(t.successes, t.runs), interval_text(base.successes, base.runs)
                sentence = (
                    f"On {plant}, {t.stack} {criterion} {t.successes}/{t.runs} ({ci}) where "
                    f"{base.stack} {criterion} {base.successes}/{base.runs} ({base_ci})"
                )
                c, adjusted = paired.get((t.stack, plant), (None, 1.0))
                if c is not None and c.only_stack + c.only_baseline:
                    sentence += (
                        f"; on the {c.points} points both ran, it succeeded on {c.only_stack} where "
                        f"{base.stack} did not and failed on {c.only_baseline} where {base.stack} succeeded "
                        f"(McNemar's exact p = {_p(c.p_value)}, {_p(adjusted)} after Holm: "
                        f"{c.verdict(adjusted)})"
                    )
                elif c is not None:
                    sentence += f"; the same outcome on each of the {c.points} points both ran"
                out.append(sentence + ".")
        if base is None or len(ts) == 1:
            for t in ts:
                out.append(f"On {plant}, {t.stack} {criterion} {t.successes}/{t.runs}.")
    for stack, plant in suite.pairs():
        group = [r for r in suite.rows if (r["stack"], r["plant"]) == (stack, plant)]
        falls = [r for r in group if r["outcome"] == "fell"]
        times = [
            r["change_time_to_touchdown_s"] for r in falls if r.get("change_time_to_touchdown_s") is not None
        ]
        if falls and len(times) == len(falls):
            out.append(
                f"Every {stack} fall on {plant} ({len(falls)}) is a goal change {1e3 * max(times):.0f} ms or "
                f"less before a touchdown (the earliest {1e3 * min(times):.0f} ms)."
            )
        stalls = sum(r["outcome"] == "stalled" for r in group)
        if stalls:
            out.append(f"{stack} stalled in {stalls} run(s) on {plant}.")
        cps = [
            r["touchdown_cp_error_max_m"]
            for r in group
            if isinstance(r.get("touchdown_cp_error_max_m"), float)
        ]
        if cps and len(cps) >= 3:
            out.append(
                f"{stack} on {plant}: the capture point misses the landed sole's centre by at most "
                f"{1e3 * max(cps):.1f} mm (the median of each run's largest miss: "
                f"{1e3 * statistics.median(cps):.1f} mm)."
            )
    agreement = cross_plant_table(suite)
    if agreement is not None:
        for stack, plants, points, same, fell_a, fell_b in agreement.rows:
            out.append(
                f"{stack}: {plants} agree on {same} of {points} grid points "
                f"({fell_a} / {fell_b} falls on one only)."
            )
    return tuple(out)
