"""Accuracy and cost of the IK stages (``placo``, ``lm``) on the paper's reference motion.

The Commands of a ``lipm`` run of a scenario (default ``paper_a``) are replayed through each IK
stage kinematically (no simulator): every cycle the IK takes the command, and its own model
says how far its COM and feet are from the commanded ones. Then an out-of-reach phase holds
the final stance and asks for targets no leg can reach, one after the other (1 s each): the
COM 0.5 m ahead, the swing foot 1 m ahead, the swing foot 1 m up; then the reachable final
command again (1 s), to see each IK recover.

Printed per IK and phase: COM error (horizontal and height, m), worst foot position error
(m), median / max; then solve time median / p99 (us); for the out-of-reach phases, whether
the joints stayed finite and the largest joint angle.

Usage::

    python benchmarks/ik_compare.py [scenario] [--ik placo lm] [--robot mighty]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from controllers import IK_STAGES, build_locomotion  # noqa: E402
from controllers.types import Command, Observation, Phase, Pose2  # noqa: E402
from workbench.config import load_config  # noqa: E402
from workbench.loop import initial_stance  # noqa: E402
from workbench.paths import resolve_config  # noqa: E402
from workbench.plants import PLANTS  # noqa: E402
from workbench.quiet import silenced_fds  # noqa: E402


@dataclass
class Target:
    """What one cycle asks of the IK (a copy of the Command's IK-relevant fields)."""

    phase: Phase
    com_xy: tuple[float, float]
    left: Pose2
    right: Pose2
    z_left: float
    z_right: float

    def command(self) -> Command:
        """The Command carrying this target."""
        com = (self.com_xy[0], self.com_xy[1], 0.0)
        return Command(self.phase, com, (0.0, 0.0, 0.0), self.com_xy, self.left, self.right,
                       z_left=self.z_left, z_right=self.z_right)  # fmt: skip


def reference_commands(scenario: str, robot: str) -> tuple[list[Target], Observation]:
    """Run ``scenario`` on the lipm plant; return every cycle's IK target and the first observation."""
    config = load_config(resolve_config(scenario), ["plant.kind=lipm", f"robot.kind={robot}"])
    plant = PLANTS.get("lipm")(config.plant.params, config.robot, config.dt)
    locomotion = build_locomotion(config.locomotion_kind, config.locomotion, config.robot, config.dt)
    obs = plant.reset(*initial_stance(config))
    locomotion.reset(obs)
    first = obs
    standing = obs.T_world_body
    targets = []
    for _ in range(int(round(config.scenario.duration / config.dt))):
        goal = config.scenario.goal_at(obs.t) or standing
        c = locomotion.step(obs, goal)
        targets.append(Target(c.phase, (c.p_world_com[0], c.p_world_com[1]), c.T_world_left, c.T_world_right,
                              c.z_left, c.z_right))  # fmt: skip
        obs = plant.step(c, None)
        if plant.fall.fell:
            raise SystemExit(f"the lipm reference run fell ({plant.fall.reason})")
    return targets, first


def out_of_reach(last: Target, cycles: int) -> list[tuple[str, list[Target]]]:
    """The out-of-reach phases after the final (standing) target, then the recovery."""
    L, R = last.left, last.right
    c, s = math.cos(R.yaw), math.sin(R.yaw)
    ahead = (last.com_xy[0] + 0.5 * c, last.com_xy[1] + 0.5 * s)
    far_right = Pose2(R.x + 1.0 * c, R.y + 1.0 * s, R.yaw)
    phases = [
        ("com 0.5 m ahead", Target(Phase.DOUBLE, ahead, L, R, 0.0, 0.0)),
        ("foot 1 m ahead", Target(Phase.LEFT_SUPPORT, last.com_xy, L, far_right, 0.0, 0.0)),
        ("foot 1 m up", Target(Phase.LEFT_SUPPORT, last.com_xy, L, R, 0.0, 1.0)),
        ("recovery", last),
    ]
    return [(name, [t] * cycles) for name, t in phases]


class Probe:
    """Reads the COM and feet of an IK stage's own model (PlaCo or pinocchio)."""

    def __init__(self, ik) -> None:
        self.ik = ik
        self.kin = ik.kinematics

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        kin = self.kin
        if hasattr(kin, "solver"):  # PlaCo
            model = kin.model
            return (
                model.com_world(),
                model.get_T_world_frame("left_foot"),
                model.get_T_world_frame("right_foot"),
            )
        return kin.p_world_com, kin.T_world_frame("left_foot"), kin.T_world_frame("right_foot")


def replay(
    ik, probe: Probe, targets: list[Target], obs: Observation, com_height: float
) -> dict[str, np.ndarray]:
    """Feed ``targets`` to ``ik``; per cycle errors and solve time."""
    n = len(targets)
    com_xy, com_z, feet, times, qmax = (np.zeros(n) for _ in range(5))
    finite = True
    clock = time.perf_counter_ns
    for k, target in enumerate(targets):
        command = target.command()
        t0 = clock()
        q = ik.solve(command, obs)
        times[k] = (clock() - t0) / 1e3
        finite = finite and bool(np.isfinite(q).all())
        qmax[k] = float(np.abs(q).max())
        p_com, T_left, T_right = probe.state()
        com_xy[k] = math.hypot(p_com[0] - target.com_xy[0], p_com[1] - target.com_xy[1])
        com_z[k] = abs(p_com[2] - com_height)
        feet[k] = max(
            math.dist(T_left[:3, 3], (target.left.x, target.left.y, target.z_left)),
            math.dist(T_right[:3, 3], (target.right.x, target.right.y, target.z_right)),
        )
    return {"com_xy": com_xy, "com_z": com_z, "feet": feet, "us": times, "qmax": qmax, "finite": finite}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="paper_a")
    parser.add_argument("--ik", nargs="+", default=["placo", "lm"])
    parser.add_argument("--robot", default="mighty")
    parser.add_argument("--reach-cycles", type=int, default=1000, help="cycles of each out-of-reach phase")
    args = parser.parse_args(argv)
    targets, first = reference_commands(args.scenario, args.robot)
    config = load_config(resolve_config(args.scenario), [f"robot.kind={args.robot}"])
    robot = config.robot
    phases = [(args.scenario, targets), *out_of_reach(targets[-1], args.reach_cycles)]
    print(f"IK accuracy on the {args.scenario} reference ({len(targets)} cycles, lipm), robot {robot.name}")
    header = (
        f"{'ik':6} {'phase':16} {'com_xy med/max [m]':>22} {'com_z max [m]':>13} "
        f"{'feet med/max [m]':>22} {'us med/p99':>14} {'finite':>6} {'|q|max':>7}"
    )
    print(header)
    for kind in args.ik:
        cls = IK_STAGES.get(kind)
        with silenced_fds():
            ik = cls(cls.Params(), robot, config.dt)
            ik.reset(first)
        probe = Probe(ik)
        for name, chunk in phases:
            r = replay(ik, probe, chunk, first, robot.com_height)
            print(
                f"{kind:6} {name:16} {np.median(r['com_xy']):10.2e}/{r['com_xy'].max():.2e} "
                f"{r['com_z'].max():13.2e} {np.median(r['feet']):10.2e}/{r['feet'].max():.2e} "
                f"{np.median(r['us']):6.1f}/{np.percentile(r['us'], 99):6.1f} "
                f"{str(r['finite']):>6} {r['qmax'].max():7.3f}"
            )
        if name == "recovery":
            end = f"com_xy {r['com_xy'][-1]:.2e} m, feet {r['feet'][-1]:.2e} m"
            print(f"{kind:6} {'recovery (end)':16} {end}; stats {ik.stats()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
