"""One simulation: observe -> locomotion -> stabilizer -> IK -> plant, every cycle, each stage timed.

Besides the plant's fall test, the loop watches for a *stall*: a run that makes no
progress ends as ``stalled`` once ``scenario.stall_time`` has passed without a touchdown
while the robot is away from its goal (measured from the last touchdown, goal change, push
or cycle at the goal), either with a step due that never lands (touchdown postponed) or
with no step at all. At every touchdown it records the capture-point error: the distance
from the measured capture point to the landed sole's centre, and how far it lies outside
the support polygon of both soles.
"""

from __future__ import annotations

import contextlib
import gc
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers import IK_STAGES, STABILIZERS, build_locomotion
from controllers.geometry import distance_outside, support_polygon
from controllers.params import ControllerError, ParameterError
from controllers.types import Pose2, wrap_angle
from workbench.config import RunConfig
from workbench.errors import ConfigError, RunError
from workbench.plants import PLANTS
from workbench.quiet import silenced_fds

REACH_TOLERANCE_M = 0.02  # [m] the body is "at the goal" within this distance
REACH_TOLERANCE_DEG = 3.0  # [deg] and this yaw error

TRACE_COLUMNS = (
    "t",
    "com_x", "com_y", "com_z", "com_vx", "com_vy",
    "cp_x", "cp_y",
    "zmp_des_x", "zmp_des_y",
    "zmp_x", "zmp_y",
    "com_ref_x", "com_ref_y",
    "left_x", "left_y", "left_yaw", "left_z",
    "right_x", "right_y", "right_yaw", "right_z",
    "phase", "swing",
    "target_x", "target_y", "target_yaw",
    "goal_x", "goal_y", "goal_yaw",
    "time_to_touchdown",
    "touchdown_cp_error",
)  # fmt: skip
"""Trace columns: SI units, yaw in rad; ``zmp`` is the applied (lipm) or measured ZMP;
``phase`` 0 double, 1 left support, 2 right support; ``swing`` -1 none, 0 left, 1 right;
``touchdown_cp_error`` the capture point's distance to the landed sole's centre in the cycle
at whose end a foot lands, NaN in the others."""


@dataclass
class RunResult:
    """Everything a run produced."""

    trace: np.ndarray  # (cycles, len(TRACE_COLUMNS))
    # stage -> per-cycle ns: footstep and com (composed stacks), locomotion, ik, plant, cycle;
    # a plant with a physics engine adds physics (inside plant) and control (cycle - physics)
    timings_ns: dict[str, np.ndarray]
    footsteps: list[dict[str, Any]]
    fell: bool
    fall_time_s: float | None
    fall_reason: str
    sim_time_s: float
    wall_time_s: float
    stats: dict[str, Any] = field(default_factory=dict)
    final_body: Pose2 | None = None
    stalled: bool = False
    stall_time_s: float | None = None
    stall_reason: str = ""
    keyframes: list[tuple[float, tuple, tuple, tuple]] = field(default_factory=list)  # see Plant


def initial_stance(config: RunConfig) -> tuple[Pose2, Pose2]:
    """Feet of the robot standing at the origin at the rail half-width."""
    w = config.robot.rail_half_width
    return Pose2(0.0, w, 0.0), Pose2(0.0, -w, 0.0)


def simulate(config: RunConfig, progress: Any = None) -> RunResult:
    """Run ``config`` to the end of its scenario (or a fall) and return what it produced.

    Args:
        config: validated configuration.
        progress: optional callable ``progress(t)`` called about every simulated second.
    """
    plant, locomotion, stabilizer, ik = build_stages(config)
    try:
        with stage_errors("locomotion", config.locomotion_kind):
            return _loop(config, plant, locomotion, stabilizer, ik, progress)
    finally:
        plant.close()


@contextlib.contextmanager
def stage_errors(section: str, kind: str) -> Iterator[None]:
    """A stage's parameter error as the one-line ConfigError; another controller error as RunError.

    The message is prefixed with the section and kind of the stage (``locomotion (preview):``)
    unless it already names the section.
    """
    try:
        yield
    except (ConfigError, RunError):
        raise
    except ControllerError as exc:
        message = str(exc)
        if not message.startswith(f"{section}."):
            message = f"{section} ({kind}): {message}"
        if isinstance(exc, ParameterError):
            raise ConfigError(message) from None
        raise RunError(message) from None


def build_stages(config: RunConfig) -> tuple[Any, Any, Any, Any]:
    """The plant, locomotion, stabilizer and IK stages of ``config``.

    Raises:
        ConfigError: a stage refused its parameters (a cross-field check, e.g. a period that
            is not a multiple of the control cycle): one line naming the stage.
    """
    robot, dt = config.robot, config.dt
    plant = None
    try:
        with silenced_fds():  # C++ libraries (PyBullet, PlaCo) print while loading models
            with stage_errors("plant", config.plant.kind):
                plant = PLANTS.get(config.plant.kind)(config.plant.params, robot, dt)
            with stage_errors("locomotion", config.locomotion_kind):
                locomotion = build_locomotion(config.locomotion_kind, config.locomotion, robot, dt)
            with stage_errors("stabilizer", config.stabilizer.kind):
                stabilizer = STABILIZERS.get(config.stabilizer.kind)(config.stabilizer.params, robot, dt)
            with stage_errors("ik", config.ik.kind):
                ik = IK_STAGES.get(config.ik.kind)(config.ik.params, robot, dt)
    except BaseException:
        if plant is not None:
            plant.close()
        raise
    return plant, locomotion, stabilizer, ik


def _loop(config, plant, locomotion, stabilizer, ik, progress) -> RunResult:
    left0, right0 = initial_stance(config)
    with silenced_fds():
        obs = plant.reset(left0, right0)
        locomotion.reset(obs)
        stabilizer.reset(obs)
        ik.reset(obs)
    # no cyclic garbage collection during the cycles (as timeit does): its passes, over
    # what the stages built and over the growing trace, would land in the timing of
    # whichever cycle set them off. The stages make no reference cycles (tested), so
    # reference counting frees what a cycle drops; what the stages built stays frozen.
    gc.collect()
    gc.freeze()
    collecting = gc.isenabled()
    gc.disable()
    try:
        return _cycles(config, plant, locomotion, stabilizer, ik, progress, obs)
    finally:
        if collecting:
            gc.enable()
        gc.unfreeze()


def _cycles(config, plant, locomotion, stabilizer, ik, progress, obs) -> RunResult:
    dt = config.dt
    scenario = config.scenario
    n = int(round(scenario.duration / dt))
    zeta = config.robot.zeta
    clock = time.perf_counter_ns
    sub = locomotion.sub_timings_ns
    sub_names = tuple(sub)
    t_loco = np.zeros(n, dtype=np.int64)
    t_stab = np.zeros(n, dtype=np.int64)
    t_ik = np.zeros(n, dtype=np.int64)
    t_plant = np.zeros(n, dtype=np.int64)
    t_cycle = np.zeros(n, dtype=np.int64)
    t_sub = {name: np.zeros(n, dtype=np.int64) for name in sub_names}
    plant_sub = plant.sub_timings_ns  # e.g. the physics step inside plant.step
    plant_sub_names = tuple(plant_sub)
    t_plant_sub = {name: np.zeros(n, dtype=np.int64) for name in plant_sub_names}
    ik_sub = ik.sub_timings_ns  # e.g. the IK library's own calls inside ik.solve
    ik_sub_names = tuple(ik_sub)
    t_ik_sub = {name: np.zeros(n, dtype=np.int64) for name in ik_sub_names}
    rows: list[tuple] = []
    footsteps: list[dict[str, Any]] = []
    pushes = list(scenario.pushes)
    standing_goal = obs.T_world_body
    wall0 = time.perf_counter()
    next_report = 1.0
    settle = scenario.stop_when_settled
    settle_after = scenario.last_event_time
    last_goal = scenario.last_goal.pose
    settled_since: float | None = None
    stall_time = scenario.stall_time
    sole = config.robot.sole
    progress_t = 0.0  # last touchdown, goal change, push or cycle at the goal
    stall: tuple[float, str] | None = None
    previous_goal: Pose2 | None = None
    cycles = 0
    for k in range(n):
        c0 = clock()
        t = obs.t
        goal = scenario.goal_at(t) or standing_goal
        if goal != previous_goal:
            progress_t, previous_goal = t, goal
        while pushes and pushes[0].t <= t + 1e-12:
            push = pushes.pop(0)
            plant.push(push.impulse, push.duration)
            progress_t = t
        cp = clock()
        com = stabilizer.planning_state(obs)
        cs = clock()
        command = locomotion.step(obs, goal, com)
        cl = clock()
        command = stabilizer.step(command, obs)
        c1 = clock()
        q = ik.solve(command, obs)
        c2 = clock()
        new_obs = plant.step(command, q)
        c3 = clock()
        com = obs.p_world_com
        vel = obs.v_world_com
        target = command.T_world_target
        swing = command.swing
        L, R = obs.T_world_left, obs.T_world_right
        zmp = new_obs.p_world_zmp or (math.nan, math.nan)
        cp_error = math.nan
        if command.touchdown and swing is not None:
            cp_error, cp_outside = touchdown_capture_point(new_obs, swing, sole, zeta)
        rows.append((
            t, com[0], com[1], com[2], vel[0], vel[1],
            com[0] + vel[0] / zeta, com[1] + vel[1] / zeta,
            command.p_world_zmp[0], command.p_world_zmp[1],
            zmp[0], zmp[1],
            command.p_world_com[0], command.p_world_com[1],
            L.x, L.y, L.yaw, obs.z_left, R.x, R.y, R.yaw, obs.z_right,
            int(command.phase), -1 if swing is None else int(swing),
            *(target if target is not None else (math.nan, math.nan, math.nan)),
            goal.x, goal.y, goal.yaw,
            math.nan if command.time_to_touchdown is None else command.time_to_touchdown,
            cp_error,
        ))  # fmt: skip
        if command.touchdown and swing is not None:
            pose = command.foot(swing)
            footsteps.append({
                "t_s": round(new_obs.t, 6),
                "foot": swing.label,
                "x_m": pose.x,
                "y_m": pose.y,
                "yaw_deg": math.degrees(wrap_angle(pose.yaw)),
                "cp_error_m": round(cp_error, 6),
                "cp_outside_m": round(cp_outside, 6),
            })  # fmt: skip
            progress_t = t
        obs = new_obs
        t_loco[k] = cl - cs
        t_stab[k] = (cs - cp) + (c1 - cl)
        t_ik[k] = c2 - c1
        t_plant[k] = c3 - c2
        for name in sub_names:
            t_sub[name][k] = sub[name]
        for name in plant_sub_names:
            t_plant_sub[name][k] = plant_sub[name]
        for name in ik_sub_names:
            t_ik_sub[name][k] = ik_sub[name]
        cycles = k + 1
        t_cycle[k] = clock() - c0
        if progress is not None and obs.t >= next_report:
            progress(obs.t)
            next_report += 1.0
        if plant.fall.fell:
            break
        if stall_time > 0.0:
            if _at_goal(obs, goal):
                progress_t = t
            elif t - progress_t >= stall_time:
                distance = math.hypot(obs.T_world_body.x - goal.x, obs.T_world_body.y - goal.y)
                if command.swing is not None:
                    why = f"touchdown_postponed: a step due for {t - progress_t:.2f} s and none landed"
                else:
                    why = f"no_step: none for {t - progress_t:.2f} s"
                stall = (obs.t, f"{why}, {1e3 * distance:.0f} mm from the goal")
                break
        if settle > 0.0 and t >= settle_after:
            if command.swing is None and command.phase == 0 and _at_goal(obs, last_goal):
                settled_since = t if settled_since is None else settled_since
                if t - settled_since >= settle:
                    break
            else:
                settled_since = None
    wall = time.perf_counter() - wall0
    timings = {
        "locomotion": t_loco[:cycles],
        "stabilizer": t_stab[:cycles],
        "ik": t_ik[:cycles],
        "plant": t_plant[:cycles],
    }
    for name in sub_names:
        timings[name] = t_sub[name][:cycles]
    timings["cycle"] = t_cycle[:cycles]
    for name in plant_sub_names:
        timings[name] = t_plant_sub[name][:cycles]
    for name in ik_sub_names:
        timings[name] = t_ik_sub[name][:cycles]
    if "physics" in plant_sub:
        timings["control"] = timings["cycle"] - timings["physics"]  # the cycle without physics
    stats = {**locomotion.stats(), **stabilizer.stats(), **ik.stats(), **plant.stats()}
    return RunResult(
        trace=np.array(rows, dtype=float).reshape(-1, len(TRACE_COLUMNS)),
        timings_ns=timings,
        footsteps=footsteps,
        fell=plant.fall.fell,
        fall_time_s=plant.fall.time,
        fall_reason=plant.fall.reason,
        sim_time_s=obs.t,
        wall_time_s=wall,
        stats=stats,
        final_body=obs.T_world_body,
        keyframes=list(plant.keyframes),
        stalled=stall is not None,
        stall_time_s=None if stall is None else round(stall[0], 6),
        stall_reason="" if stall is None else stall[1],
    )


def touchdown_capture_point(obs: Any, landed: Any, sole: Any, zeta: float) -> tuple[float, float]:
    """Capture-point error of a touchdown [m]: distance to the landed sole's centre, and outside both soles.

    Both from the measured state after the touchdown cycle (``obs``): the capture point
    ``p + v / zeta`` of the COM, the landed foot's pose.
    """
    xi_x = obs.p_world_com[0] + obs.v_world_com[0] / zeta
    xi_y = obs.p_world_com[1] + obs.v_world_com[1] / zeta
    foot = obs.foot(landed)
    cx, cy = 0.5 * (sole.x_min + sole.x_max), 0.5 * (sole.y_min + sole.y_max)
    centre = foot.compose(cx, cy)
    error = math.hypot(xi_x - centre.x, xi_y - centre.y)
    outside = distance_outside(support_polygon(obs.T_world_left, obs.T_world_right, sole), xi_x, xi_y)
    return error, outside


def _at_goal(obs: Any, goal: Pose2) -> bool:
    """Whether the mid-feet frame is within the reach tolerance of ``goal``."""
    left, right = obs.T_world_left, obs.T_world_right  # obs.T_world_body, without the pose
    x, y = 0.5 * (left.x + right.x), 0.5 * (left.y + right.y)
    if math.hypot(x - goal.x, y - goal.y) > REACH_TOLERANCE_M:
        return False
    yaw = right.yaw + 0.5 * wrap_angle(left.yaw - right.yaw)
    return abs(math.degrees(wrap_angle(yaw - goal.yaw))) <= REACH_TOLERANCE_DEG
