"""``workbench report``: Markdown and HTML comparison report from a results folder alone.

What each suite section contains is driven by the suite file's ``[report]`` table, which
the bench copies into ``suites/<name>.json``:

- ``metrics``: result columns compared as shifted geometric means (see
  :data:`workbench.report.tables.METRICS`);
- ``xy_scenario``: scenario whose kept traces give the x-y and ZMP plots per stack;
- ``success_map = { x, y }``: grid paths of the goal-change success map;
- ``push_envelope = { magnitude, direction, phase, by }``: grid paths of the push sweep
  (``by``, optional: one envelope per value of that path, e.g. ``stabilizer.kind``);
- ``timing = true``: timing tables, ratios to rail-zmp and distributions;
- ``responsiveness = true``: reaction-delay table and plot.
"""

from __future__ import annotations

import collections
import time
from pathlib import Path

from workbench import __version__
from workbench.errors import ConfigError
from workbench.report import figures, tables
from workbench.report.animations import animation_figures
from workbench.report.data import ResultsData, SuiteData, load_results
from workbench.report.render import Block, Bullets, Figure, Heading, Paragraph, to_html, to_markdown
from workbench.suites.environment import environment
from workbench.suites.worker import FAILED_OUTCOMES

KNOWN_LIMITATIONS = (
    "lipm is a reduced model: the ZMP is applied exactly (clipped to the support polygon), so "
    "desired and measured ZMP coincide and a push is an instantaneous COM velocity change.",
    "Timing figures are wall-clock per cycle on a shared machine; compare stacks within one suite "
    "(the timing suite runs every stack in one process, one after another).",
    "Timing p99 columns are medians of per-run p99s, not pooled percentiles.",
    "A fall is the plant's criterion (lipm: COM out of reach or capture point unrecoverable).",
)


def _env_table(env: dict | None, title: str) -> tables.Table:
    if not env:
        return tables.Table(title, ("item", "value"), (("environment", "not recorded"),))
    rows = [
        ("workbench", str(env.get("workbench"))),
        ("commit", str(env.get("commit", "unknown"))),
        ("date", str(env.get("date"))),
        ("host", str(env.get("host"))),
        ("CPU", f"{env.get('cpu')} ({env.get('cores')} cores)"),
        ("BLAS (numpy)", str(env.get("blas", "not recorded"))),
        ("load average (1, 5, 15 min)", ", ".join(str(x) for x in env.get("load_average", []))),
        ("platform", str(env.get("platform"))),
        ("Python", str(env.get("python"))),
        ("control cycle", str(env.get("control_cycle", "not recorded"))),
    ]
    rows += [(name, version) for name, version in env.get("libraries", {}).items()]
    return tables.Table(title, ("item", "value"), tuple(rows))


def _sessions_table(data: ResultsData) -> tables.Table:
    """Every bench invocation that wrote the results: when, on which commit, with which command."""
    rows = []
    for session in data.sessions:
        env = session.get("environment") or {}
        command = " ".join(["workbench", *session.get("command", [])[1:]]) if session.get("command") else "-"
        rows.append(
            (str(env.get("date", "-")), str(env.get("commit", "unknown")), str(session.get("runs", "-")),
             str(session.get("skipped", "-")), command)
        )  # fmt: skip
    return tables.Table(
        "sessions: the bench invocations that wrote these results (run the same command to regenerate)",
        ("date", "commit", "runs", "already done", "command"),
        tuple(rows),
    )


def _suites_table(data: ResultsData) -> tables.Table:
    rows = []
    for suite in data.suites:
        failed = sum(r["outcome"] in FAILED_OUTCOMES for r in suite.rows)
        fell = sum(r["outcome"] == "fell" for r in suite.rows)
        stalled = sum(r["outcome"] == "stalled" for r in suite.rows)
        planned = suite.planned
        ids = set(suite.record.get("run_ids", []))
        left = "-" if planned is None else str(len(ids - {r["run_id"] for r in suite.rows}))
        rows.append(
            (
                suite.name,
                str(planned if planned is not None else "-"),
                str(len(suite.rows)),
                str(fell),
                str(stalled),
                str(failed),
                left,
                str(suite.superseded),
                ", ".join(dict.fromkeys(r["stack"] for r in suite.rows)),
            )
        )
    return tables.Table(
        "suites: runs planned, runs in the results file, falls, stalls, failures, runs left",
        ("suite", "planned", "runs", "fell", "stalled", "failed", "left", "superseded", "stacks"),
        tuple(rows),
        "planned and left: runs of the suite's last bench invocation; superseded: older rows of the same run "
        "(stack, plant, scenario, grid levels, seed) whose id changed with the code's defaults",
    )


def _failure_reasons(suite: SuiteData) -> tables.Table | None:
    counts = collections.Counter(
        (r["stack"], r["plant"], r["outcome"], (r["reason"] or "")[:120])
        for r in suite.rows
        if r["outcome"] in FAILED_OUTCOMES or r["outcome"] == "stalled"
    )
    if not counts:
        return None
    return tables.Table(
        f"{suite.name}: failure and stall reasons",
        ("stack", "plant", "outcome", "reason", "runs"),
        tuple((*key, str(n)) for key, n in counts.most_common(20)),
    )


def _suite_blocks(data: ResultsData, suite: SuiteData, out: Path, animations: bool = False) -> list[Block]:
    hints = suite.report
    blocks: list[Block] = [Heading(f"Suite {suite.name}")]
    if suite.record.get("description"):
        blocks.append(Paragraph(suite.record["description"].replace("\n", " ")))
    if suite.record.get("notes"):
        blocks.append(Bullets(tuple(suite.record["notes"])))
    found = tables.findings(suite)
    if found:
        blocks += [Paragraph(f"Findings ({suite.name}, generated from the results):"), Bullets(found)]
    blocks.append(tables.success_table(suite))
    paired = tables.paired_table(suite)
    if paired is not None:
        blocks.append(paired)
    by_scenario = tables.outcomes_by_scenario(suite)
    if by_scenario is not None and len(by_scenario.rows) <= 12:
        blocks.append(by_scenario)
    agreement = tables.cross_plant_table(suite)
    if agreement is not None:
        blocks.append(agreement)
    for column in hints.get("metrics", []):
        table = tables.metric_table(suite, column)
        if table is not None:
            blocks.append(table)
    success_map = hints.get("success_map")
    if isinstance(success_map, dict) and {"x", "y"} <= set(success_map):
        _check_grid_paths(suite, "success_map", success_map["x"], success_map["y"])
        blocks.append(tables.goal_change_table(suite, success_map["x"], success_map["y"]))
        path = figures.success_map(suite, success_map["x"], success_map["y"], out, success_map.get("marks"))
        if path is not None:
            blocks.append(Figure(f"{suite.name}: outcome per change time and second goal, per stack", path))
    push = hints.get("push_envelope")
    if isinstance(push, dict) and {"magnitude", "direction"} <= set(push):
        if push.get("by") is not None:
            _check_grid_paths(suite, "push_envelope", push["by"])
        envelope = tables.push_envelope(
            suite, push["magnitude"], push["direction"], push.get("phase"), push.get("by")
        )
        blocks.append(tables.push_table(suite, envelope))
        path = figures.push_figure(suite, envelope, out)
        if path is not None:
            blocks.append(Figure(f"{suite.name}: largest impulse survived per direction", path))
    if hints.get("timing"):
        blocks += _timing_blocks(data, suite, out)
    if hints.get("responsiveness"):
        blocks.append(tables.responsiveness_table(suite))
        path = figures.delay_figure(suite, out)
        if path is not None:
            blocks.append(Figure(f"{suite.name}: reaction delays of every run", path))
    scenario = hints.get("xy_scenario")
    if scenario:
        for caption, path in figures.trace_figures(data.folder, suite, scenario, out):
            blocks.append(Figure(caption, path))
    path = figures.capture_point_figure(suite, out)
    if path is not None:
        blocks.append(Figure(f"{suite.name}: capture point at touchdown, per stack", path))
    blocks += animation_figures(data, suite, out, render=animations)
    reasons = _failure_reasons(suite)
    if reasons is not None:
        blocks.append(reasons)
    return blocks


def _timing_blocks(data: ResultsData, suite: SuiteData, out: Path) -> list[Block]:
    blocks: list[Block] = [tables.timing_table(suite), tables.timing_ratio_table(suite)]
    path = figures.timing_figure(data.folder, suite, out)
    if path is not None:
        blocks.append(Figure(f"{suite.name}: distribution of compute per cycle", path))
    path = figures.stage_boxes(data.folder, suite, out, tables.TIMING_STAGES)
    if path is not None:
        blocks.append(Figure(f"{suite.name}: compute per cycle per stage", path))
    return blocks


def _check_grid_paths(suite: SuiteData, hint: str, *paths: str) -> None:
    """Raise a one-line error if a report hint names a path that is not a grid axis."""
    axes = sorted({key for r in suite.rows for key in (r.get("params") or {})})
    for path in paths:
        if not all(path in (r.get("params") or {}) for r in suite.rows):
            raise ConfigError(
                f"suite {suite.name}: [report] {hint} names {path!r}, not a grid path of every run; "
                f"grid paths: {', '.join(axes) or 'none'}"
            )


def build_blocks(data: ResultsData, out: Path, animations: bool = False) -> list[Block]:
    """Every block of the report, writing its figures into ``out``."""
    blocks: list[Block] = [
        Heading("Biped workbench: benchmark report", 1),
        Paragraph(
            f"Results folder {data.folder}; report written {time.strftime('%Y-%m-%d %H:%M:%S %z')} "
            f"by workbench {__version__}."
        ),
        _env_table(data.environment, "environment of the last bench invocation")
        if data.environment
        else _env_table(environment(), "environment of this report (the bench recorded none)"),
        _suites_table(data),
        _sessions_table(data),
    ]
    for suite in data.suites:
        blocks += _suite_blocks(data, suite, out, animations)
    if not any(s.report.get("timing") for s in data.suites) and data.suites:
        pooled = SuiteData("all suites", {}, tuple(r for s in data.suites for r in s.rows))
        blocks.append(Heading("Timing (all suites)"))
        blocks += _timing_blocks(data, pooled, out)
    blocks += [Heading("Known limitations"), Bullets(KNOWN_LIMITATIONS)]
    return blocks


def build_report(results: Path, out: Path | None = None, animations: bool = False) -> dict[str, Path]:
    """Write ``report.md`` (figures beside it) and ``report.html`` (self-contained) into
    ``out`` (default ``results/report``); returns the files written. ``animations``: also
    render the animations the suites ask for that are not there yet (it simulates them again).

    Raises:
        ConfigError: ``results`` is not a results folder.
    """
    data = load_results(results)
    out = Path(out) if out is not None else Path(results) / "report"
    out.mkdir(parents=True, exist_ok=True)
    blocks = build_blocks(data, out, animations)
    markdown = out / "report.md"
    page = out / "report.html"
    markdown.write_text(to_markdown(blocks, out))
    page.write_text(to_html(blocks, "Biped workbench: benchmark report", out))
    return {"markdown": markdown, "html": page, "figures": out}
