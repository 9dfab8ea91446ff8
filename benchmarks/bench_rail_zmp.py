"""Compute per cycle of the paper's controller (`rail-zmp`) on the three paper scenarios.

Prints, per stage, the median and p99 over every cycle of the three runs (lipm plant by
default; on pybullet and mujoco also the physics step, the control cycle without it and
the ratio of their medians; where the plant and the IK time their libraries' calls, the
part of the control cycle spent in them, which no leaner Python removes), the footstep
stage's cost on a cache miss (a full search, as after every goal change or touchdown), and
each run's real-time factor. Given several plants (``--plant pybullet mujoco``), the runs
alternate between them (scenario by scenario, repetition by repetition, so that a change of
the machine's load falls on every plant alike), and the real-time factors of each scenario
(median over the repetitions, whole runs: every cycle with its bookkeeping) are compared
with the first plant's.

    python benchmarks/bench_rail_zmp.py [--repeat N] [--plant lipm|pybullet|mujoco ...]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from controllers import compiled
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
    parser.add_argument("--plant", nargs="+", default=["lipm"], help="plant kind(s) (default lipm)")
    args = parser.parse_args()
    plants = list(dict.fromkeys(args.plant))
    per_stage: dict[str, dict[str, list[np.ndarray]]] = {plant: {} for plant in plants}
    rtf: dict[tuple[str, str], list[float]] = {}
    cold_inputs = []
    print(
        f"rail-zmp on {', '.join(plants)}, {args.repeat} run(s) of each of {', '.join(SCENARIOS)} "
        f"(control cycle: {compiled.STATE}, `workbench compile --status`)"
    )
    for name in SCENARIOS:
        configs = {plant: load_config(resolve_config(name), [f"plant.kind={plant}"]) for plant in plants}
        for _ in range(args.repeat):
            for plant, config in configs.items():
                result = simulate(config)
                rtf.setdefault((plant, name), []).append(result.sim_time_s / result.wall_time_s)
                stages = per_stage[plant]
                for stage, ns in result.timings_ns.items():
                    stages.setdefault(stage, []).append(ns / 1e3)
                stages.setdefault("footstep+com", []).append(
                    (result.timings_ns["footstep"] + result.timings_ns["com"]) / 1e3
                )
        for plant in plants:
            print(
                f"  {name} on {plant}: {result.sim_time_s:.1f} s simulated, real time x "
                + ", ".join(f"{f:.2f}" for f in rtf[(plant, name)])
            )
        tr = result.trace
        for row in tr[::50]:
            left = Pose2(row[COL["left_x"]], row[COL["left_y"]], row[COL["left_yaw"]])
            right = Pose2(row[COL["right_x"]], row[COL["right_y"]], row[COL["right_yaw"]])
            goal = Pose2(row[COL["goal_x"]], row[COL["goal_y"]], row[COL["goal_yaw"]])
            cold_inputs.append((goal, left, right))
    for plant in plants:
        _stage_table(plant, per_stage[plant])
    if len(plants) > 1:
        _compare_plants(plants, rtf, per_stage)
    rail = VirtualRail(VirtualRailParams(), config.robot, config.dt)
    cold = []
    for goal, left, right in cold_inputs:
        t0 = time.perf_counter_ns()
        rail.decide(goal, left, right)
        cold.append((time.perf_counter_ns() - t0) / 1e3)
    print(f"footstep decision on a cache miss ({len(cold)} states from the traces):")
    print(f"  {'decide':13s} {_stats(np.array(cold))}")


def _stage_table(plant: str, per_stage: dict[str, list[np.ndarray]]) -> None:
    print(f"{plant}, per cycle, all cycles of all runs:")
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


def _compare_plants(
    plants: list[str],
    rtf: dict[tuple[str, str], list[float]],
    per_stage: dict[str, dict[str, list[np.ndarray]]],
) -> None:
    first = plants[0]
    print(f"real-time factor per scenario (median of the runs) and its ratio to {first}'s:")
    for name in SCENARIOS:
        base = float(np.median(rtf[(first, name)]))
        cells = [f"{first} {base:.2f}x"]
        for plant in plants[1:]:
            value = float(np.median(rtf[(plant, name)]))
            cells.append(f"{plant} {value:.2f}x = {value / base:.2f} x {first}")
        print(f"  {name}: " + ", ".join(cells))
    total = {plant: np.concatenate(per_stage[plant]["cycle"]) for plant in plants}
    base = np.median(total[first])
    print(
        f"whole cycle, median over every cycle: {first} {base:.1f} us, "
        + ", ".join(
            f"{plant} {np.median(total[plant]):.1f} us ({base / np.median(total[plant]):.2f}x faster)"
            for plant in plants[1:]
        )
    )


if __name__ == "__main__":
    main()
