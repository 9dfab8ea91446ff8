"""Compute per cycle of the paper's controller (`rail-zmp`) on the three paper scenarios.

Prints, per stage, the median and p99 over every cycle of the three runs (lipm plant by
default; on pybullet and mujoco also the physics step, the control cycle without it and
the ratio of their medians; where the plant and the IK time their libraries' calls, the
part of the control cycle spent in them, which no leaner Python removes), the footstep
stage's cost on a cache miss (a full search, as after every goal change or touchdown), and
each run's real-time factor.

    python benchmarks/bench_rail_zmp.py [--repeat N] [--plant lipm|pybullet|mujoco]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from controllers.footstep.virtual_rail import VirtualRail, VirtualRailParams
from controllers.types import Pose2
from workbench.config import load_config
from workbench.loop import simulate
from workbench.metrics import COL
from workbench.paths import resolve_config

SCENARIOS = ("paper_a", "paper_b", "paper_c")


def _stats(us: np.ndarray) -> str:
    return f"median {np.median(us):7.2f} us   p99 {np.percentile(us, 99):7.2f} us   max {us.max():8.1f} us"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs of each scenario")
    parser.add_argument("--plant", default="lipm", help="plant kind (default lipm)")
    args = parser.parse_args()
    per_stage: dict[str, list[np.ndarray]] = {}
    cold_inputs = []
    print(f"rail-zmp on {args.plant}, {args.repeat} run(s) of each of {', '.join(SCENARIOS)}")
    for name in SCENARIOS:
        config = load_config(resolve_config(name), [f"plant.kind={args.plant}"])
        for _ in range(args.repeat):
            result = simulate(config)
            rtf = result.sim_time_s / result.wall_time_s
            for stage, ns in result.timings_ns.items():
                per_stage.setdefault(stage, []).append(ns / 1e3)
            per_stage.setdefault("footstep+com", []).append(
                (result.timings_ns["footstep"] + result.timings_ns["com"]) / 1e3
            )
        print(
            f"  {name}: {result.sim_time_s:.1f} s simulated in {result.wall_time_s:.3f} s, "
            f"{rtf:.1f}x real time"
        )
        tr = result.trace
        for row in tr[::50]:
            left = Pose2(row[COL["left_x"]], row[COL["left_y"]], row[COL["left_yaw"]])
            right = Pose2(row[COL["right_x"]], row[COL["right_y"]], row[COL["right_yaw"]])
            goal = Pose2(row[COL["goal_x"]], row[COL["goal_y"]], row[COL["goal_yaw"]])
            cold_inputs.append((goal, left, right))
    print("per cycle, all cycles of all runs:")
    stages = (
        "footstep", "com", "footstep+com", "locomotion", "stabilizer",
        "ik", "ik_placo", "plant", "physics", "sim_io", "control", "cycle",
    )  # fmt: skip
    for stage in (s for s in stages if s in per_stage):
        print(f"  {stage:13s} {_stats(np.concatenate(per_stage[stage]))}")
    if "physics" in per_stage:
        control, physics = (np.median(np.concatenate(per_stage[s])) for s in ("control", "physics"))
        print(f"  control / physics (medians, the same runs): {control / physics:.2f}x")
        calls = {"sim_io": "the simulator's API", "ik_placo": "PlaCo"}
        timed = [name for name in calls if name in per_stage]
        if timed:
            floor = np.median(np.sum([np.concatenate(per_stage[name]) for name in timed], axis=0))
            print(
                f"  of the control cycle, in {' and '.join(calls[name] for name in timed)}: "
                f"{floor:.1f} us median = {floor / physics:.2f}x physics; the rest (Python, "
                f"pinocchio, the plant's own reading): {(control - floor) / physics:.2f}x"
            )
    rail = VirtualRail(VirtualRailParams(), config.robot, config.dt)
    cold = []
    for goal, left, right in cold_inputs:
        t0 = time.perf_counter_ns()
        rail.decide(goal, left, right)
        cold.append((time.perf_counter_ns() - t0) / 1e3)
    print(f"footstep decision on a cache miss ({len(cold)} states from the traces):")
    print(f"  {'decide':13s} {_stats(np.array(cold))}")


if __name__ == "__main__":
    main()
