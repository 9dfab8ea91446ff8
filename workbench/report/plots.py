"""Plots of one run: the paper's Fig. 4a (x-y) and Fig. 4b (desired vs. measured ZMP)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from workbench.metrics import COL


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _sole_outline(x: float, y: float, yaw: float, sole: Any) -> np.ndarray:
    corners = np.array(sole.corners + (sole.corners[0],))
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    return corners @ R.T + np.array([x, y])


def plot_xy(trace: np.ndarray, summary: dict[str, Any], goals: list[Any], sole: Any, path: Path) -> Path:
    """x-y plane: goals, target footsteps, desired ZMP, COM and feet trajectories."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 6))
    ax.plot(trace[:, COL["left_x"]], trace[:, COL["left_y"]], color="tab:blue", lw=0.8, label="left foot")
    ax.plot(
        trace[:, COL["right_x"]], trace[:, COL["right_y"]], color="tab:orange", lw=0.8, label="right foot"
    )
    ax.plot(
        trace[:, COL["zmp_des_x"]],
        trace[:, COL["zmp_des_y"]],
        color="tab:purple",
        lw=0.7,
        label="desired ZMP",
    )
    ax.plot(trace[:, COL["com_x"]], trace[:, COL["com_y"]], color="black", lw=1.4, label="COM")
    for i, step in enumerate(summary.get("footsteps", [])):
        outline = _sole_outline(step["x_m"], step["y_m"], math.radians(step["yaw_deg"]), sole)
        ax.plot(
            outline[:, 0], outline[:, 1], color="tab:green", lw=0.9, label="footsteps" if i == 0 else None
        )
    for i, goal in enumerate(goals):
        x, y, yaw = goal.pose
        ax.plot(x, y, "o", color="red", ms=7, mfc="none", label="goals" if i == 0 else None)
        ax.arrow(x, y, 0.05 * math.cos(yaw), 0.05 * math.sin(yaw), color="red", head_width=0.012)
        ax.annotate(
            f"{goal.t:g} s", (x, y), textcoords="offset points", xytext=(6, 6), fontsize=8, color="red"
        )
    title = f"{summary['scenario']}: {summary['locomotion']} on {summary['plant']}"
    if summary.get("fell"):
        title += f" (fell at {summary['fall_time_s']:.2f} s: {summary['fall_reason']})"
    ax.set_title(title)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_zmp(trace: np.ndarray, summary: dict[str, Any], path: Path) -> Path:
    """Desired versus applied/measured ZMP against time, per axis."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    t = trace[:, COL["t"]]
    for ax, axis in zip(axes, ("x", "y"), strict=True):
        ax.plot(t, trace[:, COL[f"zmp_des_{axis}"]], lw=0.9, label="desired ZMP")
        ax.plot(t, trace[:, COL[f"zmp_{axis}"]], lw=0.7, label="measured ZMP", alpha=0.8)
        ax.plot(t, trace[:, COL[f"com_{axis}"]], lw=0.9, color="black", label="COM")
        ax.set_ylabel(f"{axis} [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    axes[0].set_title(
        f"{summary['scenario']}: ZMP tracking, RMS {summary['zmp_tracking_rms_m'] * 1e3:.1f} mm"
    )
    axes[1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
