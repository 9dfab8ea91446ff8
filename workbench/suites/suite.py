"""Suite files: stacks x plants x scenarios x parameter grids x seeds, expanded to runs.

A suite file has a ``[suite]`` table (see :data:`SUITE_KEYS`), an optional ``[base]`` with
configuration tables merged into every run, an optional ``[grid]`` of axes (see
:mod:`workbench.suites.grid`) and an optional ``[report]`` table that tells the report which
metrics and plots suit it (see :mod:`workbench.report`). Each run is a full, validated
configuration with a stable id: a hash of its canonical form (every parameter, defaults
included, plus the seed), so the same run has the same id in every process and session.

Stacks and plants are either ``"all"`` (every registered one; the unavailable ones are
skipped with a note) or a list of names (an unavailable one is skipped with a note, an
unknown one is a :class:`ConfigError` listing the valid names).
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controllers.registry import LOCOMOTION_STAGES
from controllers.stacks import STACKS, locomotion_names, split_settings, stage_kinds
from workbench.config import SECTIONS, RunConfig, apply_override, build_config, parse_value, read_toml
from workbench.errors import ConfigError
from workbench.paths import resolve_config, suite_files
from workbench.plants import PLANTS
from workbench.scenario import scenario_to_dict
from workbench.suites.derived import DERIVED, apply_derived, check_derived, is_derived, split_overrides
from workbench.suites.grid import Axis, parse_levels, path_depth, product, set_path, split_path

SUITE_KEYS = {
    "name": "suite name (default: the file name)",
    "description": "what the suite measures",
    "stacks": '"all" or a list of locomotion kinds',
    "plants": '"all" or a list of plant kinds',
    "scenarios": "bundled scenario names or TOML paths (default: [base] alone)",
    "seeds": "list of integer seeds (default [0])",
    "timeout": "per-run wall-clock limit [s]",
    "success": '"reached" (no fall and final goal reached) or "survived" (no fall)',
    "metrics": 'extra metric groups: "responsiveness", "push"',
    "traces": "keep decimated traces: true, false or a list of scenario names",
    "trace_period": "trace decimation period [s]",
    "timing_samples": "keep per-stage timing percentiles per run (timing plots)",
    "executor": '"pool" (workers / Dask) or "in-process" (every run in the bench process)',
}
TOP_KEYS = ("suite", "base", "grid", "report")
SUCCESS = ("reached", "survived")
METRIC_GROUPS = ("responsiveness", "push")
EXECUTORS = ("pool", "in-process")
SEED_DEFAULT = (0,)


@dataclass(frozen=True)
class RunOptions:
    """How the runs of a suite are executed and what they keep."""

    timeout: float = 120.0  # [s] per-run wall-clock limit
    success: str = "reached"
    metrics: tuple[str, ...] = ()
    keep_trace: bool = False
    trace_period: float = 0.02  # [s]
    timing_samples: bool = False


@dataclass(frozen=True)
class RunSpec:
    """One run of a suite: a validated configuration and what to record about it."""

    run_id: str
    suite: str
    tables: Mapping[str, Any]  # configuration tables, valid for build_config
    params: tuple[tuple[str, str], ...]  # grid path -> level label
    seed: int
    stack: str
    plant: str
    robot: str
    scenario: str
    options: RunOptions


@dataclass(frozen=True)
class Suite:
    """A parsed suite file."""

    name: str
    description: str
    source: str
    stacks: tuple[str, ...]
    plants: tuple[str, ...]
    scenario_files: tuple[Path | None, ...]
    base: Mapping[str, Any]
    axes: tuple[Axis, ...]
    seeds: tuple[int, ...]
    options: RunOptions
    executor: str
    report: Mapping[str, Any]
    notes: tuple[str, ...]  # stacks or plants skipped, and why
    trace_scenarios: tuple[str, ...] | None = None  # keep traces of these only (None: all or none)


@dataclass(frozen=True)
class Expansion:
    """The runs of a suite, after overrides and de-duplication."""

    suite: Suite
    runs: tuple[RunSpec, ...]
    duplicates: int  # runs that collapsed into another after overrides


def _select(
    value: Any, what: str, names: list[str], unavailable: Mapping[str, str]
) -> tuple[tuple[str, ...], list[str]]:
    notes = [f"{what} {name!r} skipped: unavailable ({reason})" for name, reason in unavailable.items()]
    if value == "all":
        return tuple(names), notes
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise ConfigError(
            f'suite.{what}s = {value!r}: expected "all" or a list of names; valid: {", ".join(names)}'
        )
    chosen, notes = [], []
    for name in value:
        if name in names:
            chosen.append(name)
        elif name in unavailable:
            notes.append(f"{what} {name!r} skipped: unavailable ({unavailable[name]})")
        else:
            raise ConfigError(
                f"suite.{what}s: unknown {what} {name!r}; valid: {', '.join(names) or '(none)'}"
            )
    return tuple(dict.fromkeys(chosen)), notes


def _bool(table: Mapping[str, Any], key: str, default: bool) -> bool:
    value = table.get(key, default)
    if not isinstance(value, bool):
        raise ConfigError(f"suite.{key} = {value!r}: expected true or false")
    return value


def _positive(table: Mapping[str, Any], key: str, default: float) -> float:
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ConfigError(f"suite.{key} = {value!r}: expected a positive number")
    return float(value)


def _choice(table: Mapping[str, Any], key: str, default: str, valid: Sequence[str]) -> str:
    value = table.get(key, default)
    if value not in valid:
        raise ConfigError(f"suite.{key} = {value!r}: valid: {', '.join(valid)}")
    return value


def _apply_suite_override(data: dict[str, Any], assignment: str) -> None:
    path, _, text = assignment.partition("=")
    key = path.strip().split(".", 1)[1]
    if key not in SUITE_KEYS:
        raise ConfigError(f"--set {assignment!r}: unknown suite key {key!r}; valid: {', '.join(SUITE_KEYS)}")
    data.setdefault("suite", {})[key] = parse_value(text.strip())


def load_suite(path: str | Path, overrides: Sequence[str] = ()) -> Suite:
    """Read and check a suite file; ``suite.KEY=VALUE`` overrides change its ``[suite]`` table.

    Raises:
        ConfigError: one line naming the bad item and the valid choices.
    """
    path = Path(path)
    if not path.exists():
        bundled = ", ".join(p.stem for p in suite_files()) or "(none)"
        raise ConfigError(f"{path}: no such suite file; bundled suites: {bundled}")
    data = read_toml(path)
    for assignment in overrides:
        if assignment.strip().startswith("suite."):
            _apply_suite_override(data, assignment)
    for key in data:
        if key not in TOP_KEYS:
            raise ConfigError(f"{path}: [{key}]: unknown table; valid: {', '.join(TOP_KEYS)}")
    table = data.get("suite", {})
    if not isinstance(table, Mapping):
        raise ConfigError(f"{path}: suite must be a table [suite]")
    for key in table:
        if key not in SUITE_KEYS:
            raise ConfigError(f"{path}: suite.{key}: unknown key; valid: {', '.join(SUITE_KEYS)}")
    name = table.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{path}: suite.name = {name!r}: expected a non-empty string")
    description = table.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"{path}: suite.description: expected a string")
    stacks, stack_notes = _select(
        table.get("stacks", "all"),
        "stack",
        locomotion_names(),
        {**STACKS.unavailable(), **LOCOMOTION_STAGES.unavailable()},
    )
    plants, plant_notes = _select(table.get("plants", "all"), "plant", PLANTS.names(), PLANTS.unavailable())
    scenario_names = table.get("scenarios", [])
    if not isinstance(scenario_names, list) or not all(isinstance(s, str) for s in scenario_names):
        raise ConfigError(
            f"{path}: suite.scenarios = {scenario_names!r}: expected a list of scenario names or paths"
        )
    scenario_files: list[Path | None] = []
    for scenario in scenario_names:
        try:
            resolved = resolve_config(scenario)
        except ConfigError as exc:
            raise ConfigError(f"{path}: suite.scenarios: {exc}") from None
        if resolved is None or not resolved.is_file():
            raise ConfigError(f"{path}: suite.scenarios: no scenario {scenario!r} (bundled or as a path)")
        scenario_files.append(resolved)
    if not scenario_files:
        scenario_files.append(None)
    seeds = table.get("seeds", list(SEED_DEFAULT))
    if (
        not isinstance(seeds, list)
        or not seeds
        or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds)
    ):
        raise ConfigError(f"{path}: suite.seeds = {seeds!r}: expected a non-empty list of integers")
    metrics = table.get("metrics", [])
    if not isinstance(metrics, list) or any(m not in METRIC_GROUPS for m in metrics):
        raise ConfigError(f"{path}: suite.metrics = {metrics!r}: valid groups: {', '.join(METRIC_GROUPS)}")
    traces = table.get("traces", False)
    if not isinstance(traces, (bool, list)):
        raise ConfigError(
            f"{path}: suite.traces = {traces!r}: expected true, false or a list of scenario names"
        )
    base = data.get("base", {})
    if not isinstance(base, Mapping):
        raise ConfigError(f"{path}: base must be a table [base]")
    for section in base:
        if section not in SECTIONS:
            raise ConfigError(f"{path}: [base.{section}]: unknown section; valid: {', '.join(SECTIONS)}")
    grid = data.get("grid", {})
    if not isinstance(grid, Mapping):
        raise ConfigError(f"{path}: grid must be a table [grid]")
    axes = []
    for key, spec in grid.items():
        _check_path(key)
        axes.append(parse_levels(key, spec))
    report = data.get("report", {})
    if not isinstance(report, Mapping):
        raise ConfigError(f"{path}: report must be a table [report]")
    options = RunOptions(
        timeout=_positive(table, "timeout", RunOptions.timeout),
        success=_choice(table, "success", "reached", SUCCESS),
        metrics=tuple(metrics),
        keep_trace=bool(traces),
        trace_period=_positive(table, "trace_period", RunOptions.trace_period),
        timing_samples=_bool(table, "timing_samples", False),
    )
    return Suite(
        name=name,
        description=description.strip(),
        source=str(path),
        stacks=stacks,
        plants=plants,
        scenario_files=tuple(scenario_files),
        base=base,
        axes=tuple(axes),
        seeds=tuple(seeds),
        options=options,
        executor=_choice(table, "executor", "pool", EXECUTORS),
        report=dict(report),
        notes=tuple(stack_notes + plant_notes),
        trace_scenarios=tuple(traces) if isinstance(traces, list) else None,
    )


def _check_path(path: str) -> None:
    if is_derived(path):
        check_derived(path)
        return
    parts = split_path(path)
    if parts[0] not in SECTIONS or len(parts) < 2:
        raise ConfigError(
            f"grid.{path}: expected section.key (section one of {', '.join(SECTIONS)})"
            f" or a derived key ({', '.join(f'{group}.*' for group in DERIVED)})"
        )


def _merge(into: dict[str, Any], tables: Mapping[str, Any]) -> None:
    for key, value in tables.items():
        if isinstance(value, Mapping) and isinstance(into.get(key), dict):
            _merge(into[key], value)
        else:
            into[key] = copy.deepcopy(value)


def _rounded(value: Any) -> Any:
    if isinstance(value, float):
        return round(value, 10) + 0.0
    if isinstance(value, Mapping):
        return {str(k): _rounded(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_rounded(v) for v in value]
    return value


def canonical_config(config: RunConfig, seed: int) -> dict[str, Any]:
    """Every parameter of a run, defaults included, as plain JSON-able data."""
    roles = split_settings(config.locomotion_kind, config.locomotion)
    locomotion: dict[str, Any] = {"kind": config.locomotion_kind}
    for role, stage in stage_kinds(config.locomotion_kind, config.locomotion).items():
        locomotion[role] = stage
    for role, params in roles.items():
        locomotion[f"{role}_params"] = dataclasses.asdict(params)
    scenario = scenario_to_dict(config.scenario)
    scenario.pop("description", None)
    data = {
        "robot": dict(config.to_dict()["robot"]),
        "plant": {"kind": config.plant.kind, **dataclasses.asdict(config.plant.params)},
        "ik": {"kind": config.ik.kind, **dataclasses.asdict(config.ik.params)},
        "stabilizer": {"kind": config.stabilizer.kind, **dataclasses.asdict(config.stabilizer.params)},
        "locomotion": locomotion,
        "scenario": scenario,
        "seed": seed,
    }
    return _rounded(json.loads(json.dumps(data, default=str)))


def run_id(config: RunConfig, seed: int) -> str:
    """A stable id of a run: 16 hex digits of the SHA-256 of its canonical configuration."""
    text = json.dumps(canonical_config(config, seed), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _trace_wanted(suite: Suite, scenario: str) -> bool:
    if suite.trace_scenarios is not None:
        return scenario in suite.trace_scenarios
    return suite.options.keep_trace


def _forced(overrides: Sequence[str], key: str, names: tuple[str, ...]) -> tuple[str, ...]:
    """The one name an override forces ``key`` to (the runs would collapse into it), else ``names``."""
    forced = names
    for assignment in overrides:
        path, _, text = assignment.partition("=")
        if path.strip() == key:
            value = parse_value(text.strip())
            forced = (value,) if isinstance(value, str) else names
    return forced


def expand(suite: Suite, overrides: Sequence[str] = ()) -> Expansion:
    """Every run of ``suite``; ``section.key=value`` overrides apply to each run last.

    Runs that become identical after the overrides (e.g. ``plant.kind`` forced to one
    plant) are kept once.

    Raises:
        ConfigError: a run's configuration is invalid; the message names the run.
    """
    run_overrides, derived_overrides = split_overrides(
        [o for o in overrides if not o.strip().startswith("suite.")]
    )
    stacks, plants = (
        _forced(run_overrides, "locomotion.kind", suite.stacks),
        _forced(run_overrides, "plant.kind", suite.plants),
    )
    ordered = sorted(range(len(suite.axes)), key=lambda i: path_depth(suite.axes[i].path))
    runs: dict[str, RunSpec] = {}
    duplicates = 0
    for scenario_file in suite.scenario_files:
        file_tables = read_toml(scenario_file) if scenario_file is not None else {}
        for stack in stacks:
            for plant in plants:
                for levels in product(suite.axes):
                    for seed in suite.seeds:
                        data: dict[str, Any] = copy.deepcopy(file_tables)
                        _merge(data, suite.base)
                        data.setdefault("locomotion", {})["kind"] = stack
                        data.setdefault("plant", {})["kind"] = plant
                        derived: dict[str, Any] = {}
                        params = tuple(
                            (axis.path, level.label) for axis, level in zip(suite.axes, levels, strict=False)
                        )
                        where = f"suite {suite.name}: run {stack} on {plant}" + (
                            f" ({', '.join(f'{p}={v}' for p, v in params)})" if params else ""
                        )
                        try:
                            for i in ordered:
                                path, value = suite.axes[i].path, levels[i].value
                                if is_derived(path):
                                    derived[path] = value
                                else:
                                    set_path(data, path, copy.deepcopy(value))
                            apply_derived({**derived, **derived_overrides}, data)
                            for assignment in run_overrides:
                                apply_override(data, assignment)
                            config = build_config(data, source=suite.source)
                        except ConfigError as exc:
                            raise ConfigError(f"{where}: {exc}") from None
                        rid = run_id(config, seed)
                        if rid in runs:
                            duplicates += 1
                            continue
                        name = config.scenario.name
                        options = suite.options
                        keep = _trace_wanted(suite, name)
                        if keep != options.keep_trace:
                            options = dataclasses.replace(options, keep_trace=keep)
                        runs[rid] = RunSpec(
                            run_id=rid,
                            suite=suite.name,
                            tables=config.to_dict(),
                            params=params,
                            seed=seed,
                            stack=config.locomotion_kind,
                            plant=config.plant.kind,
                            robot=config.robot.name,
                            scenario=name,
                            options=options,
                        )
    return Expansion(suite, tuple(runs.values()), duplicates)


def suite_record(expansion: Expansion) -> dict[str, Any]:
    """What ``suites/<name>.json`` in a results folder says about a suite."""
    suite = expansion.suite
    return {
        "name": suite.name,
        "description": suite.description,
        "source": suite.source,
        "stacks": list(dict.fromkeys(r.stack for r in expansion.runs)),
        "plants": list(dict.fromkeys(r.plant for r in expansion.runs)),
        "scenarios": list(dict.fromkeys(r.scenario for r in expansion.runs)),
        "axes": {axis.path: [level.label for level in axis.levels] for axis in suite.axes},
        "seeds": list(suite.seeds),
        "runs": len(expansion.runs),
        "run_ids": [r.run_id for r in expansion.runs],
        "options": dataclasses.asdict(suite.options),
        "executor": suite.executor,
        "report": dict(suite.report),
        "notes": list(suite.notes),
    }
