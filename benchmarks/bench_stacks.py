"""Compute per cycle of every locomotion stack on the three paper scenarios, in one process.

Every stack registered (``workbench list``) runs paper_a, paper_b and paper_c on the chosen
plant; ``herdt-mpc`` runs once per installed QP back-end (qpsolvers and CasADi). Printed per
stack: the locomotion stage's compute per cycle (median, p99, max over every cycle of the
three runs), the ratio of each figure to ``rail-zmp``'s in the same run, the QP solve alone
where there is one, and whether each scenario ended without a fall at its goal.

    python benchmarks/bench_stacks.py [--plant lipm] [--replan 0.1] [--only NAME ...]
"""

from __future__ import annotations

import argparse

import numpy as np

from controllers import locomotion_names
from workbench.config import load_config
from workbench.errors import ConfigError
from workbench.loop import simulate
from workbench.metrics import summarize
from workbench.paths import resolve_config

SCENARIOS = ("paper_a", "paper_b", "paper_c")


def variants(only: list[str] | None, replan: float | None) -> list[tuple[str, list[str]]]:
    """(label, overrides) of every stack, herdt-mpc once per QP back-end."""
    out = []
    for kind in locomotion_names():
        if only and kind not in only:
            continue
        if kind == "herdt-mpc":
            from controllers.mpc.qp import available_solvers

            extra = [] if replan is None else [f"locomotion.replan_period={replan}"]
            for solver in available_solvers():
                out.append(
                    (
                        f"herdt-mpc/{solver}",
                        [f"locomotion.kind={kind}", f"locomotion.solver={solver}", *extra],
                    )
                )
        else:
            out.append((kind, [f"locomotion.kind={kind}"]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plant", default="lipm", help="plant kind (default lipm)")
    parser.add_argument("--replan", type=float, default=None, help="herdt-mpc replan_period [s]")
    parser.add_argument("--only", nargs="*", help="stacks to run (default: all)")
    args = parser.parse_args()
    rows = []
    for label, overrides in variants(args.only, args.replan):
        loco, qp, outcome = [], [], []
        for name in SCENARIOS:
            try:
                config = load_config(resolve_config(name), [f"plant.kind={args.plant}", *overrides])
            except ConfigError as exc:
                outcome.append(f"{name}: {exc}")
                continue
            result = simulate(config)
            summary = summarize(result, config)
            loco.append(result.timings_ns["locomotion"] / 1e3)
            if "qp" in result.timings_ns:
                solves = result.timings_ns["qp"]
                qp.append(solves[solves > 0] / 1e3)
            ok = not summary["fell"] and summary["goal_reached"]
            outcome.append(f"{name} {'ok' if ok else 'FELL' if summary['fell'] else 'missed'}")
        if not loco:
            print(f"{label}: skipped ({'; '.join(outcome)})")
            continue
        us = np.concatenate(loco)
        figures = (float(np.median(us)), float(np.percentile(us, 99)), float(us.max()))
        qp_us = np.concatenate(qp) if qp else None
        rows.append((label, figures, qp_us, ", ".join(outcome)))
    base = next((r[1] for r in rows if r[0] == "rail-zmp"), None)
    print(f"locomotion compute per cycle on {args.plant}, all cycles of {', '.join(SCENARIOS)} [us]")
    print(
        f"{'stack':24s} {'median':>9s} {'p99':>9s} {'max':>10s}   {'x median':>9s} {'x p99':>8s}"
        "   QP solve median/p99   outcome"
    )
    for label, (med, p99, mx), qp_us, outcome in rows:
        ratio = f"{med / base[0]:9.1f} {p99 / base[1]:8.1f}" if base else f"{'-':>9s} {'-':>8s}"
        qp_text = (
            f"{np.median(qp_us):8.1f} / {np.percentile(qp_us, 99):8.1f}"
            if qp_us is not None and qp_us.size
            else " " * 19
        )
        print(f"{label:24s} {med:9.2f} {p99:9.2f} {mx:10.1f}   {ratio}   {qp_text}   {outcome}")


if __name__ == "__main__":
    main()
