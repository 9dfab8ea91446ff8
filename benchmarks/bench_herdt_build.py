"""Where herdt-mpc's QP build spends its time, part by part, at one re-planning period or several.

The stage's build (``HerdtMpc._build``: the reference, the footstep yaws, the support plan, the
window reference, ``build_qp``, the warm start) timed per part on ``lipm`` over the three paper
scenarios, by wrapping each part for the run (the stage itself is unchanged). Printed per
re-planning period: each part's median and p99 over the solves, and the whole build's. At
the default 0.1 s the same numpy calls take several times as long as re-planning every cycle:
a solve comes after 99 cycles of other work, its code and data cold. The parts are timed on
the Python sources (``WORKBENCH_INTERPRETED=1``, set here): a compiled stage calls them directly,
past the wrappers.

    python benchmarks/bench_herdt_build.py [--replan 0.1 0.001] [--solver daqp]
"""

from __future__ import annotations

import argparse
import os
import time
from collections import defaultdict

import numpy as np

os.environ["WORKBENCH_INTERPRETED"] = "1"  # before controllers is imported (the module docstring)
import controllers.mpc.herdt.stage as stage  # noqa: E402
from workbench.config import load_config  # noqa: E402
from workbench.loop import simulate  # noqa: E402
from workbench.paths import resolve_config  # noqa: E402

SCENARIOS = ("paper_a", "paper_b", "paper_c")
FUNCTIONS = ("preview_reference", "window_reference", "build_qp")  # module functions the stage calls
METHODS = ("_grid", "_restart_state", "_foot_yaws", "_support_plan", "_standing_plan", "_standing_reference",
           "_warm_start")  # fmt: skip


def timed_parts(replan: float, solver: str) -> dict[str, np.ndarray]:
    """Per part of the build, its time [us] at every solve of the three scenarios."""
    times: dict[str, list[int]] = defaultdict(list)
    inside = [False]

    def wrap(name, f):
        def timed(*args, **kwargs):
            t0 = time.perf_counter_ns()
            out = f(*args, **kwargs)
            if inside[0]:
                times[name].append(time.perf_counter_ns() - t0)
            return out

        return timed

    originals = {name: getattr(stage, name) for name in FUNCTIONS}
    methods = {name: getattr(stage.HerdtMpc, name) for name in (*METHODS, "_build")}
    build = methods["_build"]

    def whole(self, *args):
        inside[0] = True
        t0 = time.perf_counter_ns()
        try:
            return build(self, *args)
        finally:
            times["whole build"].append(time.perf_counter_ns() - t0)
            inside[0] = False

    try:
        for name, f in originals.items():
            setattr(stage, name, wrap(name, f))
        for name in METHODS:
            setattr(stage.HerdtMpc, name, wrap(name, methods[name]))
        stage.HerdtMpc._build = whole
        for scenario in SCENARIOS:
            overrides = [
                "plant.kind=lipm", "locomotion.kind=herdt-mpc", f"locomotion.solver={solver}",
                f"locomotion.replan_period={replan}",
            ]  # fmt: skip
            simulate(load_config(resolve_config(scenario), overrides))
    finally:
        for name, f in originals.items():
            setattr(stage, name, f)
        for name, f in methods.items():
            setattr(stage.HerdtMpc, name, f)
    return {name: np.array(ns) / 1e3 for name, ns in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replan", type=float, nargs="+", default=[0.1, 0.001], help="replan_period(s) [s]")
    parser.add_argument("--solver", default="daqp", help="QP back-end (default daqp)")
    args = parser.parse_args()
    results = {replan: timed_parts(replan, args.solver) for replan in args.replan}
    names = [
        n
        for n in (*FUNCTIONS[:1], *METHODS, *FUNCTIONS[1:], "whole build")
        if any(n in r for r in results.values())
    ]
    print(f"herdt-mpc build on lipm, {', '.join(SCENARIOS)}, {args.solver}: median / p99 per solve [us]")
    print(f"  {'part':22s}" + "".join(f"{f'replan {r:g} s':>26s}" for r in args.replan))
    for name in names:
        cells = []
        for replan in args.replan:
            t = results[replan].get(name)
            cells.append(
                f"{np.median(t):9.1f} / {np.percentile(t, 99):7.1f} (n {len(t):5d})" if t is not None else "-"
            )
        print(f"  {name:22s}" + "".join(f"{c:>26s}" for c in cells))


if __name__ == "__main__":
    main()
