"""Animations for a report: chosen runs of a results folder simulated again and rendered.

A suite's ``[report]`` table asks for them with ``animations``:

- ``stacks = [...]``: every scenario of these stacks (e.g. the paper's three, for
  ``rail-zmp`` and one baseline);
- ``worst = true``: the worst run of every stack (the earliest fall, else the largest goal
  error among the runs that missed, else the slowest to reach);
- ``plant = "pybullet"``: on this plant only (default: the first installed plant that records
  poses, :attr:`~workbench.plants.Plant.records_poses`).

A run is rebuilt from the suite file and the ``--set`` overrides that the last bench session
recorded (:mod:`workbench.suites.replay`), so it is the same run, simulated again with its
poses kept and rendered by :func:`workbench.report.video.render_video` (``workbench report DIR
--animations``).
An animation already in the report folder is kept, not rendered again, and a report built
without the option shows the ones there.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from workbench.errors import ConfigError
from workbench.report.data import ResultsData, SuiteData
from workbench.report.render import Figure
from workbench.suites.replay import expand_recorded
from workbench.suites.suite import RunSpec

SUFFIXES = (".mp4", ".webp")


def run_specs(data: ResultsData, suite: SuiteData) -> dict[str, RunSpec]:
    """The runs of ``suite`` by id, expanded again as its last bench session did."""
    return expand_recorded(suite.record, suite.name, data.sessions)


def _worst_key(row: Mapping[str, Any]) -> tuple:
    """Sort key, the worst first: a fall (earliest), then a miss (largest error), then the slowest."""
    if row.get("fell"):
        return (0, float(row.get("fall_time_s") or 0.0))
    if not row.get("success"):
        return (1, -float(row.get("goal_error_m") or 0.0))
    return (2, -float(row.get("time_to_reach_s") or 0.0))


def choose(suite: SuiteData) -> list[dict[str, Any]]:
    """The rows whose runs the report animates (``[report] animations``), in report order."""
    spec = suite.report.get("animations")
    if not spec:
        return []
    if not isinstance(spec, Mapping):
        raise ConfigError(f"suite {suite.name}: [report] animations must be a table, not {spec!r}")
    from workbench.plants import PLANTS

    posed = [name for name in PLANTS.names() if PLANTS.get(name).records_poses]
    plants = [p for p in posed if any(r.get("plant") == p for r in suite.rows)]
    plant = spec.get("plant", plants[0] if plants else None)
    rows = [r for r in suite.rows if r.get("plant") == plant and r.get("outcome") not in ("error", "invalid")]
    chosen: list[dict[str, Any]] = []
    for stack in spec.get("stacks", ()):
        chosen += sorted((r for r in rows if r.get("stack") == stack), key=lambda r: str(r.get("scenario")))
    if spec.get("worst"):
        for stack in dict.fromkeys(r["stack"] for r in rows):
            chosen.append(min((r for r in rows if r["stack"] == stack), key=_worst_key))
    return chosen


def caption(row: Mapping[str, Any]) -> str:
    """What an animation shows: the run and how it ended."""
    params = row.get("params") or {}
    where = ", ".join(f"{k} = {v}" for k, v in params.items())
    outcome = str(row.get("outcome"))
    if row.get("fell"):
        outcome += f" at {float(row.get('fall_time_s') or 0.0):.2f} s"
    elif row.get("goal_error_m") is not None:
        outcome += f", {1e3 * float(row['goal_error_m']):.0f} mm from the goal"
    where = f" ({where})" if where else ""
    return f"{row['stack']} on {row['plant']}, {row['scenario']}{where}: {outcome}"


def animate(spec: RunSpec, path: Path) -> Path:
    """Simulate ``spec`` again and write its animation to ``path`` (the suffix of the format used)."""
    from workbench.config import build_config
    from workbench.loop import simulate
    from workbench.report.video import render_video

    config = build_config(spec.tables, source=spec.suite)
    result = simulate(config)
    return render_video(
        config.robot, result.keyframes, result.trace, list(config.scenario.goals), result.footsteps, path
    )


def animation_figures(data: ResultsData, suite: SuiteData, out: Path, render: bool = True) -> list[Figure]:
    """The animations ``suite`` asks for, in ``out/animations``; ``render``: make the missing ones."""
    rows = choose(suite)
    if not rows:
        return []
    folder = Path(out) / "animations"
    folder.mkdir(parents=True, exist_ok=True)
    specs: dict[str, RunSpec] | None = None
    figures = []
    for row in rows:
        stem = folder / f"{suite.name}-{row['run_id']}"
        existing = [stem.with_suffix(s) for s in SUFFIXES if stem.with_suffix(s).exists()]
        if existing:
            path = existing[0]
        elif not render:
            continue
        else:
            specs = run_specs(data, suite) if specs is None else specs
            if row["run_id"] not in specs:
                continue  # the suite file changed since: that run is no longer in it
            path = animate(specs[row["run_id"]], stem.with_suffix(".mp4"))
        figures.append(Figure(caption(row), path))
    return figures
