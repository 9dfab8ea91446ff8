"""Report figures from a results folder: x-y and ZMP plots per stack (re-using the per-run
plots of :mod:`workbench.report.plots`), goal-change success maps, push envelopes, timing
distributions and reaction delays. Each function writes PNG files and returns their paths."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from controllers.types import Pose2
from robots import RobotError, get_robot
from workbench.report.data import SuiteData
from workbench.report.plots import _pyplot, plot_xy, plot_zmp
from workbench.report.tables import label
from workbench.scenario import Goal
from workbench.suites.results import read_json, read_trace_file, trace_path

OUTCOME_CODES = {
    "reached": 0, "walked": 1, "stalled": 2, "fell": 3, "error": 4, "invalid": 4, "timeout": 4, "diverged": 4,
}  # fmt: skip
OUTCOME_COLORS = (
    "#2ca02c",
    "#ffcc33",
    "#9467bd",
    "#d62728",
    "#000000",
    "#ffffff",
)  # reached, walked, stalled, fell, failed, missing
OUTCOME_NAMES = ("reached", "walked, not reached", "stalled", "fell", "failed", "no run")
NO_RUN = len(OUTCOME_NAMES) - 1


def _horizontal() -> dict[str, Any]:
    """boxplot's keyword for horizontal boxes (``orientation`` since Matplotlib 3.10, ``vert`` before)."""
    import matplotlib

    major, minor = (int(part) for part in matplotlib.__version__.split(".")[:2])
    return {"orientation": "horizontal"} if (major, minor) >= (3, 10) else {"vert": False}


_HORIZONTAL = _horizontal()


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "-" for c in text)


def trace_figures(folder: Path, suite: SuiteData, scenario: str, out: Path) -> list[tuple[str, Path]]:
    """Fig. 4-style x-y plot and desired-vs-measured ZMP plot per stack for ``scenario``."""
    figures = []
    for row in suite.rows:
        if row["scenario"] != scenario or row["outcome"] in ("error", "invalid", "timeout"):
            continue
        trace = read_trace_file(folder, row["run_id"])
        sidecar = read_json(trace_path(folder, row["run_id"], "json"))
        if trace is None or sidecar is None:
            continue
        summary = {**sidecar["summary"], "footsteps": sidecar["footsteps"]}
        goals = [Goal(g["t"], Pose2(g["x"], g["y"], math.radians(g["yaw_deg"]))) for g in sidecar["goals"]]
        try:
            sole = get_robot(row["robot"]).sole
        except RobotError:
            continue
        name = _slug(f"{suite.name}-{scenario}-{row['stack']}-{row['plant']}-{row['run_id'][:6]}")
        xy = plot_xy(trace, summary, goals, sole, out / f"xy-{name}.png")
        zmp = plot_zmp(trace, summary, out / f"zmp-{name}.png")
        figures.append((f"{scenario}: x-y plane, {label(row['stack'], row['plant'])}", xy))
        figures.append((f"{scenario}: desired vs measured ZMP, {label(row['stack'], row['plant'])}", zmp))
    return figures


def success_map(
    suite: SuiteData,
    x_path: str,
    y_path: str,
    out: Path,
    marks: Mapping[str, Mapping[str, Any]] | None = None,
) -> Path | None:
    """Outcome per (change time, second goal), one panel per stack and plant, on one colour scale.

    ``marks``: label -> {x, y} grid points to outline on every panel (the paper's B and C).
    """
    pairs = suite.pairs()
    rows = [r for r in suite.rows if x_path in (r["params"] or {}) and y_path in (r["params"] or {})]
    if not rows:
        return None
    xs = sorted({float(r["params"][x_path]) for r in rows})
    ys = list(dict.fromkeys(r["params"][y_path] for r in rows))
    plt = _pyplot()
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    fig, axes = plt.subplots(len(pairs), 1, figsize=(10, 0.45 * len(ys) * len(pairs) + 1.6), squeeze=False)
    cmap = ListedColormap(OUTCOME_COLORS)
    x_index = {x: i for i, x in enumerate(xs)}
    y_index = {y: i for i, y in enumerate(ys)}
    step = xs[1] - xs[0] if len(xs) > 1 else 1.0
    for ax, (stack, plant) in zip(axes[:, 0], pairs, strict=False):
        grid = np.full((len(ys), len(xs)), NO_RUN, dtype=int)
        for r in rows:
            if (r["stack"], r["plant"]) == (stack, plant):
                grid[y_index[r["params"][y_path]], x_index[float(r["params"][x_path])]] = OUTCOME_CODES.get(
                    r["outcome"], NO_RUN - 1
                )
        ax.imshow(
            grid,
            cmap=cmap,
            vmin=0,
            vmax=NO_RUN,
            aspect="auto",
            interpolation="nearest",
            extent=(xs[0] - step / 2, xs[-1] + step / 2, len(ys) - 0.5, -0.5),
        )
        ax.set_yticks(range(len(ys)))
        ax.set_yticklabels(ys, fontsize=8)
        ax.set_title(label(stack, plant), fontsize=10)
        for text, point in (marks or {}).items():
            if point.get("y") in y_index:
                mx, my = float(point["x"]), y_index[point["y"]]
                ax.add_patch(plt.Rectangle((mx - step / 2, my - 0.5), step, 1.0, fill=False, lw=1.6, ec="k"))
                ax.annotate(text, (mx, my - 0.5), xytext=(0, 3), textcoords="offset points", ha="center",
                            fontsize=8, fontweight="bold")  # fmt: skip
        ax.set_xlabel(f"{x_path} [s]")
    handles = [Patch(color=c, label=n) for c, n in zip(OUTCOME_COLORS, OUTCOME_NAMES, strict=False)]
    handles[-1].set_edgecolor("0.5")
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    path = out / f"success-map-{_slug(suite.name)}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def push_figure(
    suite: SuiteData, envelope: Mapping[tuple[str, str], Mapping[float, float]], out: Path
) -> Path | None:
    """Largest impulse survived per direction: a polar curve per stack, a panel per plant (a stack
    keeps its colour from panel to panel)."""
    directions = sorted({d for env in envelope.values() for d in env})
    if not directions:
        return None
    plt = _pyplot()
    plants = list(dict.fromkeys(plant for _, plant in envelope))
    stacks = list(dict.fromkeys(stack for stack, _ in envelope))
    colours = {stack: f"C{i % 10}" for i, stack in enumerate(stacks)}
    fig = plt.figure(figsize=(1.0 + 4.6 * len(plants), 5.0))
    theta = np.radians([*directions, directions[0]])
    top = max(max(env.values(), default=0.0) for env in envelope.values()) or 1.0
    for i, plant in enumerate(plants):
        ax = fig.add_subplot(1, len(plants), i + 1, projection="polar")
        for (stack, on), env in envelope.items():
            if on != plant:
                continue
            radii = [env.get(d, 0.0) for d in directions]
            ax.plot(theta, [*radii, radii[0]], "o-", lw=1.5, ms=4, color=colours[stack], label=stack)
        ax.set_theta_zero_location("E")
        ax.set_ylim(0.0, 1.05 * top)
        ax.set_xticks(np.radians(directions))
        ax.set_xticklabels([f"{d:g}" for d in directions], fontsize=8)
        ax.set_title(plant, fontsize=10)
    handles = [plt.Line2D([], [], color=colours[s], marker="o", lw=1.5, ms=4, label=s) for s in stacks]
    fig.legend(handles=handles, loc="lower center", ncol=len(stacks), fontsize=8, frameon=False)
    fig.suptitle(
        f"{suite.name}: largest impulse survived at every phase [N s] (0 = forward, 90 = left)", fontsize=10
    )
    fig.tight_layout(rect=(0, 0.07, 1, 0.95))
    path = out / f"push-envelope-{_slug(suite.name)}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def stage_boxes(folder: Path, suite: SuiteData, out: Path, stages: tuple[str, ...]) -> Path | None:
    """Box plots of the compute per cycle of each stage, per stack (from the kept percentiles)."""
    plt = _pyplot()
    pairs = suite.pairs()
    present = []
    for stage in stages:
        data = [_pooled_percentiles(folder, [r for r in suite.rows if (r["stack"], r["plant"]) == p], stage)
                for p in pairs]  # fmt: skip
        if any(d is not None and d.size for d in data):
            present.append((stage, data))
    if not present:
        return None
    columns = min(3, len(present))
    rows = -(-len(present) // columns)
    height = 0.6 + 0.24 * len(pairs)
    fig, axes = plt.subplots(
        rows, columns, figsize=(4.4 * columns, height * rows), squeeze=False, sharey=True
    )
    labels = [label(s, p) for s, p in pairs]
    for ax in axes.flat[len(present) :]:
        ax.set_visible(False)
    for ax, (stage, data) in zip(axes.flat, present, strict=False):
        values = [d if d is not None and d.size else np.array([np.nan]) for d in data]
        ax.boxplot(values, whis=(1, 99), showfliers=False, **_HORIZONTAL)
        ax.set_yticks(range(1, len(pairs) + 1))
        ax.set_yticklabels(labels, fontsize=8)
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(plt.NullFormatter())  # the decades only: no overlapping labels
        ax.set_title(stage, fontsize=10)
        ax.grid(axis="x", alpha=0.3, which="both")
    axes.flat[0].invert_yaxis()  # the first stack on top (the axes share y)
    for ax in axes[-1]:
        ax.set_xlabel("compute per cycle [us]", fontsize=8)
    fig.suptitle(f"{suite.name}: compute per cycle per stage (box: quartiles, whiskers: 1-99 %)", fontsize=10)
    fig.tight_layout()
    path = out / f"stages-{_slug(suite.name)}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def capture_point_figure(suite: SuiteData, out: Path) -> Path | None:
    """The capture-point error at touchdown per stack: the largest of each run, as box plots."""
    pairs = suite.pairs()
    data = [
        [1e3 * r["touchdown_cp_error_max_m"] for r in suite.rows
         if (r["stack"], r["plant"]) == p and isinstance(r.get("touchdown_cp_error_max_m"), (int, float))]
        for p in pairs
    ]  # fmt: skip
    if not any(data):
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(max(4.0, 1.1 * len(pairs) + 1.5), 4.0))
    ax.boxplot([d if d else [np.nan] for d in data], whis=(0, 100))
    ax.set_xticks(range(1, len(pairs) + 1))
    ax.set_xticklabels([label(s, p) for s, p in pairs], rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("largest capture-point miss of the landed sole's centre [mm]")
    ax.set_title(f"{suite.name}: capture point at touchdown (one value per run)", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path = out / f"capture-point-{_slug(suite.name)}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _pooled_percentiles(folder: Path, rows: list[dict[str, Any]], stage: str) -> np.ndarray | None:
    samples = []
    for r in rows:
        timing = read_json(trace_path(folder, r["run_id"], "timing.json"))
        if timing and timing.get("percentiles_us", {}).get(stage):
            samples.append(np.asarray(timing["percentiles_us"][stage]))
    return np.sort(np.concatenate(samples)) if samples else None


def timing_figure(
    folder: Path, suite: SuiteData, out: Path, stages: tuple[str, ...] = ("locomotion", "cycle")
) -> Path | None:
    """Distribution (empirical CDF) of compute per cycle per stack, per stage.

    From the per-run timing percentiles when the suite kept them; else from the per-run
    medians in the results file."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(stages), figsize=(5 * len(stages), 4), squeeze=False)
    drawn = False
    for ax, stage in zip(axes[0], stages, strict=False):
        for stack, plant in suite.pairs():
            group = [r for r in suite.rows if (r["stack"], r["plant"]) == (stack, plant)]
            values = _pooled_percentiles(folder, group, stage)
            source = "cycles"
            if values is None:
                medians = [
                    r["timing_us"][stage]["median"]
                    for r in group
                    if isinstance(r.get("timing_us"), Mapping) and stage in r["timing_us"]
                ]
                values = np.sort(np.asarray(medians, dtype=float)) if medians else None
                source = "run medians"
            if values is None or values.size == 0:
                continue
            ax.plot(values, np.linspace(0, 1, values.size), label=f"{label(stack, plant)} ({source})")
            drawn = True
        ax.set_xscale("log")
        ax.set_xlabel(f"{stage} compute per cycle [us]")
        ax.set_ylabel("fraction of cycles")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle(f"{suite.name}: timing distributions")
    fig.tight_layout()
    path = out / f"timing-{_slug(suite.name)}.png"
    if drawn:
        fig.savefig(path, dpi=110)
    plt.close(fig)
    return path if drawn else None


def delay_figure(suite: SuiteData, out: Path) -> Path | None:
    """Reaction delays to a goal change per stack, as strip plots of all runs."""
    pairs = suite.pairs()
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5), sharey=True)
    drawn = False
    for ax, column, title in zip(
        axes, ("target_delay_s", "zmp_delay_s"), ("footstep target", "ZMP command"), strict=False
    ):
        for i, (stack, plant) in enumerate(pairs):
            values = [
                1e3 * r[column]
                for r in suite.rows
                if (r["stack"], r["plant"]) == (stack, plant) and r.get(column) is not None
            ]
            if values:
                jitter = np.linspace(-0.15, 0.15, len(values))
                ax.plot(np.full(len(values), i) + jitter, values, "o", ms=3, alpha=0.6)
                drawn = True
        ax.set_xticks(range(len(pairs)))
        ax.set_xticklabels([label(s, p) for s, p in pairs], fontsize=8, rotation=15)
        ax.set_title(f"{title} reaction delay")
        ax.set_ylabel("delay [ms]")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / f"delays-{_slug(suite.name)}.png"
    if drawn:
        fig.savefig(path, dpi=110)
    plt.close(fig)
    return path if drawn else None
