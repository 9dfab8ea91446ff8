"""A snapshot strip of a run (the paper's Fig. 3): the robot at a few instants, rendered headless.

The ``pybullet`` plant records the robot's pose now and then (``Plant.keyframes``); this
module replays the poses nearest to a few instants in a fresh headless PyBullet connection
and renders each with PyBullet's TinyRenderer (``ER_TINY_RENDERER``, no display needed).
The floor markers are those of :class:`workbench.report.video.Scene`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from robots import RobotDescription


def default_times(duration: float, count: int = 6) -> list[float]:
    """``count`` instants evenly spread over a run of ``duration`` [s], ends included."""
    return [float(t) for t in np.linspace(0.0, duration, count)]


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
    from workbench.report.plots import _pyplot
    from workbench.report.video import Scene, trace_row

    if not keyframes:
        raise ValueError("no recorded poses to render (the plant does not record keyframes)")
    key_t = np.array([k[0] for k in keyframes])
    times = default_times(float(key_t[-1])) if times is None else list(times)
    scene = Scene(robot, footsteps)
    try:
        images = []
        for t in times:
            key = keyframes[int(np.argmin(np.abs(key_t - t)))]
            images.append((key[0], scene.render(key, goals, trace_row(trace, key[0]))))
    finally:
        scene.close()
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(images), figsize=(2.6 * len(images), 2.4))
    for ax, (t_key, image) in zip(np.atleast_1d(axes), images, strict=True):
        ax.imshow(image)
        ax.set_title(f"t = {t_key:.2f} s", fontsize=9)
        ax.axis("off")
    fig.suptitle(
        "goal (red arrow), target footstep (green), footsteps taken (grey), "
        "ZMP desired (red) and measured (blue)",
        fontsize=8,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
