"""A snapshot strip of a run (the paper's Fig. 3): the robot at a few instants, rendered headless.

The ``pybullet`` plant records the robot's pose now and then (``Plant.keyframes``); this
module replays the poses nearest to a few instants in a fresh headless PyBullet connection
and renders each with PyBullet's TinyRenderer (``ER_TINY_RENDERER``, no display needed).
The goal in force is marked by a red arrow on the floor, the current target footstep by a
green sole outline, the footsteps already taken by grey soles.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from robots import RobotDescription
from workbench.metrics import COL
from workbench.quiet import silenced_fds

WIDTH, HEIGHT = 320, 240  # [px] per snapshot


def default_times(duration: float, count: int = 6) -> list[float]:
    """``count`` instants evenly spread over a run of ``duration`` [s], ends included."""
    return [float(t) for t in np.linspace(0.0, duration, count)]


def _marker(pb: Any, cid: int, half_extents: Sequence[float], rgba: Sequence[float]) -> int:
    visual = pb.createVisualShape(
        pb.GEOM_BOX, halfExtents=list(half_extents), rgbaColor=list(rgba), physicsClientId=cid
    )
    return pb.createMultiBody(0.0, -1, visual, basePosition=[0.0, 0.0, -1.0], physicsClientId=cid)


def _place(pb: Any, cid: int, body: int, x: float, y: float, z: float, yaw: float) -> None:
    quat = pb.getQuaternionFromEuler([0.0, 0.0, yaw])
    pb.resetBasePositionAndOrientation(body, [x, y, z], quat, physicsClientId=cid)


def render_strip(
    robot: RobotDescription,
    keyframes: Sequence[tuple[float, tuple, tuple, tuple]],
    trace: np.ndarray,
    goals: Sequence[Any],
    footsteps: Sequence[dict[str, Any]],
    path: Path,
    times: Sequence[float] | None = None,
) -> Path:
    """Render the robot at ``times`` (default: six instants) side by side into a PNG.

    Args:
        robot: the robot description (its URDF is loaded).
        keyframes: (t, base position, base orientation (x, y, z, w), joint positions) records.
        trace: the run's trace (target footsteps).
        goals: the scenario's goals (``t`` and ``pose``).
        footsteps: the run's footsteps (``t_s``, ``x_m``, ``y_m``, ``yaw_deg``).
        path: the PNG to write.
        times: instants [s]; each is shown at the nearest recorded pose.

    Raises:
        ValueError: no keyframes (the plant does not record poses).
    """
    from workbench.plants.pybullet_plant import load_floor, load_robot
    from workbench.report.plots import _pyplot

    if not keyframes:
        raise ValueError("no recorded poses to render (the plant does not record keyframes)")
    with silenced_fds():
        import pybullet as pb

        cid = pb.connect(pb.DIRECT)
    try:
        load_floor(cid, 1.0)
        body, _links = load_robot(cid, robot)
        joints = [_links["joint:" + n] for n in robot.joint_names]
        sole = robot.sole
        half_sole = (0.5 * sole.length, 0.5 * sole.width, 0.0015)
        sole_offset = (0.5 * (sole.x_min + sole.x_max), 0.5 * (sole.y_min + sole.y_max))
        goal_marker = _marker(pb, cid, (0.05, 0.006, 0.002), (0.9, 0.1, 0.1, 1.0))
        goal_tip = _marker(pb, cid, (0.012, 0.018, 0.002), (0.9, 0.1, 0.1, 1.0))
        target_marker = _marker(pb, cid, half_sole, (0.1, 0.75, 0.2, 1.0))
        step_markers = [_marker(pb, cid, half_sole, (0.55, 0.55, 0.55, 1.0)) for _ in footsteps]
        key_t = np.array([k[0] for k in keyframes])
        t_end = float(key_t[-1])
        times = default_times(t_end) if times is None else list(times)
        trace_t = trace[:, COL["t"]] if trace.size else np.zeros(0)
        proj = pb.computeProjectionMatrixFOV(40.0, WIDTH / HEIGHT, 0.05, 10.0, physicsClientId=cid)
        images = []
        for t in times:
            t_key, p_base, q_base, q_joints = keyframes[int(np.argmin(np.abs(key_t - t)))]
            pb.resetBasePositionAndOrientation(body, list(p_base), list(q_base), physicsClientId=cid)
            for j, q in zip(joints, q_joints, strict=True):
                pb.resetJointState(body, j, q, 0.0, physicsClientId=cid)
            active = [g for g in goals if g.t <= t_key + 1e-9]
            if active:
                gx, gy, gyaw = active[-1].pose
                c, s = math.cos(gyaw), math.sin(gyaw)
                _place(pb, cid, goal_marker, gx, gy, 0.002, gyaw)
                _place(pb, cid, goal_tip, gx + 0.05 * c, gy + 0.05 * s, 0.002, gyaw)
            for marker, step in zip(step_markers, footsteps, strict=True):
                if step["t_s"] <= t_key + 1e-9:
                    yaw = math.radians(step["yaw_deg"])
                    c, s = math.cos(yaw), math.sin(yaw)
                    x = step["x_m"] + c * sole_offset[0] - s * sole_offset[1]
                    y = step["y_m"] + s * sole_offset[0] + c * sole_offset[1]
                    _place(pb, cid, marker, x, y, 0.0012, yaw)
                else:
                    _place(pb, cid, marker, 0.0, 0.0, -1.0, 0.0)
            _place(pb, cid, target_marker, 0.0, 0.0, -1.0, 0.0)
            if trace_t.size:
                row = trace[int(np.argmin(np.abs(trace_t - t_key)))]
                tx, ty, tyaw = row[COL["target_x"]], row[COL["target_y"]], row[COL["target_yaw"]]
                if math.isfinite(tx):
                    c, s = math.cos(tyaw), math.sin(tyaw)
                    x = tx + c * sole_offset[0] - s * sole_offset[1]
                    y = ty + s * sole_offset[0] + c * sole_offset[1]
                    _place(pb, cid, target_marker, x, y, 0.0025, tyaw)
            view = pb.computeViewMatrixFromYawPitchRoll(
                cameraTargetPosition=[p_base[0], p_base[1], 0.24], distance=1.15, yaw=50.0, pitch=-25.0,
                roll=0.0, upAxisIndex=2, physicsClientId=cid,
            )  # fmt: skip
            _w, _h, rgba, _depth, _seg = pb.getCameraImage(
                WIDTH, HEIGHT, view, proj, renderer=pb.ER_TINY_RENDERER, physicsClientId=cid
            )
            images.append((t_key, np.reshape(np.asarray(rgba, dtype=np.uint8), (HEIGHT, WIDTH, 4))[:, :, :3]))
    finally:
        with silenced_fds():
            pb.disconnect(physicsClientId=cid)
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(images), figsize=(2.6 * len(images), 2.4))
    for ax, (t_key, image) in zip(np.atleast_1d(axes), images, strict=True):
        ax.imshow(image)
        ax.set_title(f"t = {t_key:.2f} s", fontsize=9)
        ax.axis("off")
    fig.suptitle("goal (red arrow), target footstep (green), footsteps taken (grey)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
