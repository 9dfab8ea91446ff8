"""Compute per cycle of every locomotion stack on the three paper scenarios, in one process.

Every stack registered (``workbench list``) runs paper_a, paper_b and paper_c on the chosen
plant; ``herdt-mpc`` runs once per installed QP back-end (DAQP, qpsolvers and CasADi).
Printed per stack: the locomotion stage's compute per cycle (median, p99, max over every
cycle of the runs) and the ratio of each figure to ``rail-zmp``'s in the same run (rail-zmp
always runs, as the baseline), and whether each scenario ended without a fall at its goal.
Then, for ``herdt-mpc`` per back-end, over the cycles that solved a QP: the QP solve
(``sub_timings_ns["qp"]``), the QP build (``["qp_build"]``), the whole solve cycle (the
locomotion stage's time on those cycles) and the rest of it (the solve cycle less the solve,
cycle by cycle: the Python work around the solve), as median and p99; the solve cycle over
the solve (medians); and the solve cycle in rail-zmp cycles (medians).

    python benchmarks/bench_stacks.py [--plant lipm] [--replan 0.1] [--only NAME ...]
        [--scenarios paper_a ...] [--duration S]

``--replan`` sets herdt-mpc's ``replan_period`` [s] (else its default; the plant's cycle,
``--replan 0.001`` on lipm, re-plans every cycle); ``--duration`` cuts every scenario to
``S`` seconds (a quick check; the goals may then be missed). Timings are wall-clock: run on
a quiet machine.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field

import numpy as np

from controllers import compiled, locomotion_names
from workbench.config import load_config
from workbench.errors import ConfigError
from workbench.loop import simulate
from workbench.metrics import summarize
from workbench.paths import resolve_config

SCENARIOS = ("paper_a", "paper_b", "paper_c")
BASELINE = "rail-zmp"


def variants(
    only: list[str] | None, replan: float | None, solvers: list[str] | None = None
) -> list[tuple[str, list[str]]]:
    """(label, overrides) of every stack (the baseline always), herdt-mpc once per QP back-end."""
    out = []
    for kind in locomotion_names():
        if only and kind not in only and kind != BASELINE:
            continue
        if kind == "herdt-mpc":
            from controllers.mpc.qp import available_solvers

            extra = [] if replan is None else [f"locomotion.replan_period={replan}"]
            known = available_solvers()
            unknown = sorted(set(solvers or ()) - set(known))
            if unknown:
                raise SystemExit(f"unknown QP back-end(s) {unknown}; installed: {', '.join(known)}")
            for solver in solvers or known:
                out.append(
                    (
                        f"herdt-mpc/{solver}",
                        [f"locomotion.kind={kind}", f"locomotion.solver={solver}", *extra],
                    )
                )
        else:
            out.append((kind, [f"locomotion.kind={kind}"]))
    return out


@dataclass
class Row:
    """One stack's timings over its runs [us] and their outcomes."""

    label: str
    cycle: list[np.ndarray] = field(default_factory=list)  # every cycle's locomotion time
    qp: list[np.ndarray] = field(default_factory=list)  # on the cycles that solved: the solve
    build: list[np.ndarray] = field(default_factory=list)  # the build
    solve_cycle: list[np.ndarray] = field(default_factory=list)  # the whole cycle
    around: list[np.ndarray] = field(default_factory=list)  # the whole cycle less the solve
    outcome: list[str] = field(default_factory=list)

    def add(self, timings_ns: dict[str, np.ndarray]) -> None:
        """Record one run's per-cycle timings."""
        loco = timings_ns["locomotion"] / 1e3
        self.cycle.append(loco)
        if "qp" in timings_ns:
            solved = timings_ns["qp"] > 0
            self.qp.append(timings_ns["qp"][solved] / 1e3)
            self.build.append(timings_ns["qp_build"][solved] / 1e3)
            self.solve_cycle.append(loco[solved])
            self.around.append(loco[solved] - self.qp[-1])


def _stats(parts: list[np.ndarray]) -> tuple[float, float] | None:
    """(median, p99) of the concatenated parts, None when empty."""
    us = np.concatenate(parts) if parts else np.zeros(0)
    return (float(np.median(us)), float(np.percentile(us, 99))) if us.size else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plant", default="lipm", help="plant kind (default lipm)")
    parser.add_argument("--replan", type=float, default=None, help="herdt-mpc replan_period [s]")
    parser.add_argument("--only", nargs="*", help=f"stacks to run (default: all; {BASELINE} always)")
    parser.add_argument(
        "--scenarios", nargs="*", default=list(SCENARIOS), help="scenarios (default: the paper's)"
    )
    parser.add_argument("--solvers", nargs="*", help="herdt-mpc QP back-ends (default: every installed one)")
    parser.add_argument("--duration", type=float, default=None, help="cut every scenario to this [s]")
    args = parser.parse_args()
    cut = [] if args.duration is None else [f"scenario.duration={args.duration}"]
    rows = []
    for label, overrides in variants(args.only, args.replan, args.solvers):
        row = Row(label)
        for name in args.scenarios:
            try:
                config = load_config(resolve_config(name), [f"plant.kind={args.plant}", *overrides, *cut])
            except ConfigError as exc:
                row.outcome.append(f"{name}: {exc}")
                continue
            result = simulate(config)
            summary = summarize(result, config)
            row.add(result.timings_ns)
            ok = not summary["fell"] and summary["goal_reached"]
            row.outcome.append(f"{name} {'ok' if ok else 'FELL' if summary['fell'] else 'missed'}")
        if not row.cycle:
            print(f"{label}: skipped ({'; '.join(row.outcome)})")
            continue
        rows.append(row)

    base = next((r for r in rows if r.label == BASELINE), None)
    base_cycle = np.concatenate(base.cycle) if base else None
    base_figures = (float(np.median(base_cycle)), float(np.percentile(base_cycle, 99))) if base else None
    print(
        f"locomotion compute per cycle on {args.plant}, all cycles of {', '.join(args.scenarios)} [us] "
        f"(control cycle: {compiled.STATE})"
    )
    print(f"{'stack':24s} {'median':>9s} {'p99':>9s} {'max':>10s}   {'x median':>9s} {'x p99':>8s}   outcome")
    for row in rows:
        us = np.concatenate(row.cycle)
        med, p99, mx = float(np.median(us)), float(np.percentile(us, 99)), float(us.max())
        ratio = (
            f"{med / base_figures[0]:9.1f} {p99 / base_figures[1]:8.1f}"
            if base_figures
            else f"{'-':>9s} {'-':>8s}"
        )
        print(f"{row.label:24s} {med:9.2f} {p99:9.2f} {mx:10.1f}   {ratio}   {', '.join(row.outcome)}")

    mpc = [r for r in rows if r.qp]
    if not mpc:
        return
    replan = "its default" if args.replan is None else f"{args.replan:g} s"
    print()
    print(f"herdt-mpc per QP back-end, the cycles that solved (replan_period {replan}) [us, median / p99]")
    print(
        f"{'stack':24s} {'solves':>6s}   {'QP solve':>19s}   {'QP build':>19s}   {'solve cycle':>19s}"
        f"   {'cycle - solve':>19s}   {'cycle/solve':>11s}   {'x ' + BASELINE:>11s}"
    )
    for row in mpc:
        qp, build, cycle = _stats(row.qp), _stats(row.build), _stats(row.solve_cycle)
        around = _stats(row.around)
        if qp is None:
            print(f"{row.label:24s} {0:6d}   (no solve)")
            continue
        solves = sum(len(a) for a in row.qp)
        per_solve = f"{cycle[0] / qp[0]:11.2f}" if qp[0] > 0 else f"{'-':>11s}"
        in_base = f"{cycle[0] / base_figures[0]:11.1f}" if base_figures else f"{'-':>11s}"
        print(
            f"{row.label:24s} {solves:6d}   {qp[0]:8.1f} / {qp[1]:8.1f}   {build[0]:8.1f} / {build[1]:8.1f}"
            f"   {cycle[0]:8.1f} / {cycle[1]:8.1f}   {around[0]:8.1f} / {around[1]:8.1f}"
            f"   {per_solve}   {in_base}"
        )


if __name__ == "__main__":
    main()
