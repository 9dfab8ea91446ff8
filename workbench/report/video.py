"""An animation of a run, rendered headless from the recorded poses.

The forward-dynamics plants record the robot's pose now and then (``Plant.keyframes``); each
recorded pose becomes a frame: the robot replayed in a fresh headless PyBullet connection and
rendered by its TinyRenderer (no display, no GPU), with the goal in force (red arrow), the
footsteps taken (grey soles), the current target footstep (green sole), the desired ZMP (red
square) and the measured ZMP (blue square) on the floor, and the time in the corner. The file
is an MP4 when ``ffmpeg`` is on the path, else an animated WebP (Pillow), which every browser
plays.
"""

from __future__ import annotations

import math
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from robots import RobotDescription
from workbench.metrics import COL
from workbench.quiet import silenced_fds

WIDTH, HEIGHT = 320, 240  # [px]
# the camera looks at a point this many COM heights above the floor, from this many COM heights
# away: the whole robot in the frame whatever its size (mighty: 0.24 m from 1.15 m)
CAMERA_TARGET_HEIGHT = 0.92
CAMERA_DISTANCE = 4.4


class Scene:
    """The robot and its floor markers in a headless PyBullet connection, posed and rendered on demand.

    Args:
        robot: the robot description (its URDF is loaded).
        footsteps: the run's footsteps (``t_s``, ``x_m``, ``y_m``, ``yaw_deg``).
    """

    def __init__(self, robot: RobotDescription, footsteps: Sequence[dict[str, Any]]) -> None:
        from workbench.plants.pybullet_plant import load_floor, load_robot

        with silenced_fds():
            import pybullet as pb

            self.cid = pb.connect(pb.DIRECT)
        self.pb = pb
        cid = self.cid
        load_floor(cid, 1.0)
        self.body, links = load_robot(cid, robot)
        self.camera_height = CAMERA_TARGET_HEIGHT * robot.com_height
        self.camera_distance = CAMERA_DISTANCE * robot.com_height
        self.joints = [links["joint:" + n] for n in robot.joint_names]
        sole = robot.sole
        half_sole = (0.5 * sole.length, 0.5 * sole.width, 0.0015)
        self.sole_offset = (0.5 * (sole.x_min + sole.x_max), 0.5 * (sole.y_min + sole.y_max))
        self.goal = self._marker((0.05, 0.006, 0.002), (0.9, 0.1, 0.1, 1.0))
        self.goal_tip = self._marker((0.012, 0.018, 0.002), (0.9, 0.1, 0.1, 1.0))
        self.target = self._marker(half_sole, (0.1, 0.75, 0.2, 1.0))
        self.zmp_desired = self._marker((0.006, 0.006, 0.003), (0.85, 0.1, 0.1, 1.0))
        self.zmp_measured = self._marker((0.006, 0.006, 0.0035), (0.1, 0.2, 0.9, 1.0))
        self.footsteps = list(footsteps)
        self.steps = [self._marker(half_sole, (0.55, 0.55, 0.55, 1.0)) for _ in self.footsteps]
        self.projection = pb.computeProjectionMatrixFOV(40.0, WIDTH / HEIGHT, 0.05, 10.0, physicsClientId=cid)

    def _marker(self, half_extents: Sequence[float], rgba: Sequence[float]) -> int:
        pb, cid = self.pb, self.cid
        visual = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=list(half_extents), rgbaColor=list(rgba), physicsClientId=cid
        )
        return pb.createMultiBody(0.0, -1, visual, basePosition=[0.0, 0.0, -1.0], physicsClientId=cid)

    def _place(self, body: int, x: float, y: float, z: float, yaw: float) -> None:
        quat = self.pb.getQuaternionFromEuler([0.0, 0.0, yaw])
        self.pb.resetBasePositionAndOrientation(body, [x, y, z], quat, physicsClientId=self.cid)

    def _sole(self, body: int, x: float, y: float, yaw: float, z: float) -> None:
        c, s = math.cos(yaw), math.sin(yaw)
        ox, oy = self.sole_offset
        self._place(body, x + c * ox - s * oy, y + s * ox + c * oy, z, yaw)

    def view(self, p_base: Sequence[float]) -> list[float]:
        """The camera's view matrix: from behind the robot's left, towards its base at ``p_base``."""
        return self.pb.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=[p_base[0], p_base[1], self.camera_height], distance=self.camera_distance,
            yaw=50.0, pitch=-25.0, roll=0.0, upAxisIndex=2, physicsClientId=self.cid,
        )  # fmt: skip

    def render(self, keyframe: tuple, goals: Sequence[Any], row: np.ndarray | None) -> np.ndarray:
        """The image (HEIGHT, WIDTH, 3) of the robot at a recorded pose, markers as of its time."""
        pb, cid = self.pb, self.cid
        t, p_base, q_base, q_joints = keyframe
        pb.resetBasePositionAndOrientation(self.body, list(p_base), list(q_base), physicsClientId=cid)
        for j, q in zip(self.joints, q_joints, strict=True):
            pb.resetJointState(self.body, j, q, 0.0, physicsClientId=cid)
        active = [g for g in goals if g.t <= t + 1e-9]
        if active:
            gx, gy, gyaw = active[-1].pose
            self._place(self.goal, gx, gy, 0.002, gyaw)
            self._place(self.goal_tip, gx + 0.05 * math.cos(gyaw), gy + 0.05 * math.sin(gyaw), 0.002, gyaw)
        for marker, step in zip(self.steps, self.footsteps, strict=True):
            if step["t_s"] <= t + 1e-9:
                self._sole(marker, step["x_m"], step["y_m"], math.radians(step["yaw_deg"]), 0.0012)
            else:
                self._place(marker, 0.0, 0.0, -1.0, 0.0)
        for marker in (self.target, self.zmp_desired, self.zmp_measured):
            self._place(marker, 0.0, 0.0, -1.0, 0.0)
        if row is not None:
            tx, ty, tyaw = row[COL["target_x"]], row[COL["target_y"]], row[COL["target_yaw"]]
            if math.isfinite(tx):
                self._sole(self.target, tx, ty, tyaw, 0.0025)
            for marker, (zx, zy) in (
                (self.zmp_desired, (row[COL["zmp_des_x"]], row[COL["zmp_des_y"]])),
                (self.zmp_measured, (row[COL["zmp_x"]], row[COL["zmp_y"]])),
            ):
                if math.isfinite(zx) and math.isfinite(zy):
                    self._place(marker, zx, zy, 0.004, 0.0)
        _w, _h, rgba, _depth, _seg = pb.getCameraImage(
            WIDTH,
            HEIGHT,
            self.view(p_base),
            self.projection,
            renderer=pb.ER_TINY_RENDERER,
            physicsClientId=cid,
        )
        return np.reshape(np.asarray(rgba, dtype=np.uint8), (HEIGHT, WIDTH, 4))[:, :, :3]

    def close(self) -> None:
        """Disconnect."""
        with silenced_fds():
            self.pb.disconnect(physicsClientId=self.cid)


def trace_row(trace: np.ndarray, t: float) -> np.ndarray | None:
    """The trace row nearest to ``t`` [s], None for an empty trace."""
    if not trace.size:
        return None
    return trace[int(np.argmin(np.abs(trace[:, COL["t"]] - t)))]


def _stamp(image: np.ndarray, text: str) -> np.ndarray:
    """``image`` with ``text`` written in its top left corner."""
    from PIL import Image, ImageDraw

    frame = Image.fromarray(image)
    draw = ImageDraw.Draw(frame)
    draw.rectangle((0, 0, 8 + 7 * len(text), 16), fill=(255, 255, 255))
    draw.text((4, 2), text, fill=(0, 0, 0))
    return np.asarray(frame)


def write_animation(frames: Sequence[np.ndarray], path: Path, fps: float) -> Path:
    """Write ``frames`` as an MP4 (``ffmpeg`` on the path, ``path`` ending .mp4) or an animated WebP.

    Returns the path written: ``path`` with the suffix of the format used.
    """
    ffmpeg = shutil.which("ffmpeg")
    if path.suffix == ".mp4" and ffmpeg is not None:
        command = [
            ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
            "-s", f"{WIDTH}x{HEIGHT}", "-r", f"{fps:g}", "-i", "-", "-c:v", "libx264",
            "-pix_fmt", "yuv420p", "-crf", "28", str(path),
        ]  # fmt: skip
        subprocess.run(command, input=b"".join(f.tobytes() for f in frames), check=True)
        return path
    from PIL import Image

    out = path.with_suffix(".webp")
    images = [Image.fromarray(f) for f in frames]
    images[0].save(
        out, save_all=True, append_images=images[1:], duration=int(round(1000.0 / fps)), loop=0,
        quality=55, method=4,
    )  # fmt: skip
    return out


def render_video(
    robot: RobotDescription,
    keyframes: Sequence[tuple[float, tuple, tuple, tuple]],
    trace: np.ndarray,
    goals: Sequence[Any],
    footsteps: Sequence[dict[str, Any]],
    path: Path,
    fps: float | None = None,
) -> Path:
    """Render every recorded pose as a frame and write the animation (``path``'s suffix: .mp4 or .webp).

    Args:
        robot: the robot description (its URDF is loaded).
        keyframes: (t, base position, base orientation (x, y, z, w), joint positions) records.
        trace: the run's trace (target footsteps, desired and measured ZMP).
        goals: the scenario's goals (``t`` and ``pose``).
        footsteps: the run's footsteps.
        path: where to write; the suffix of the format actually used replaces its own.
        fps: frames per second (default: real time, one frame per recorded pose).

    Raises:
        ValueError: no keyframes (the plant does not record poses).
    """
    if not keyframes:
        raise ValueError("no recorded poses to render (the plant does not record keyframes)")
    if fps is None:
        period = (keyframes[-1][0] - keyframes[0][0]) / max(len(keyframes) - 1, 1)
        fps = 1.0 / period if period > 0.0 else 20.0
    scene = Scene(robot, footsteps)
    try:
        frames = [
            _stamp(scene.render(key, goals, trace_row(trace, key[0])), f"t = {key[0]:5.2f} s")
            for key in keyframes
        ]
    finally:
        scene.close()
    return write_animation(frames, path, fps)
