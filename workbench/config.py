"""Run configuration: TOML files with ``--set`` overrides, validated into a frozen object.

A configuration has the sections ``[robot]``, ``[plant]``, ``[locomotion]``, ``[stabilizer]``,
``[ik]``, ``[scenario]`` and ``[profile]``. In the first five, ``kind`` picks a registered
implementation and the other keys are its parameters (see ``workbench list --params``). In
``[locomotion]`` a flat key goes to the one stage that declares it, and a sub-table named
after a stage kind (``[locomotion.virtual-rail]``) to that stage; in ``[stabilizer]`` a
sub-table named after a stabilizer kind (``[stabilizer.dcm]``) applies when that kind runs.

**Profiles.** What a plant and a robot need of the controllers (servo gains, the stabilizer's
kind and gains, step times scaled to the robot) is data: a profile file per (plant, robot),
``workbench/profiles/<plant>-<robot>.toml``, taken by default (``profile.name = "auto"``), or
another one by name, or none (``"none"``). Its tables apply under the configuration's own:
a ``[locomotion.<stage kind>]`` table of the profile reaches that stage when it runs, a
``[stabilizer.<kind>]`` table that kind. The profile used is recorded with the run.
Everything wrong is reported as one :class:`ConfigError` line naming the item and the valid
choices.
"""

from __future__ import annotations

import copy
import dataclasses
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controllers.params import ParameterError, build_params, coerce
from controllers.registry import IK_STAGES, STABILIZERS, UnknownKindError
from controllers.stacks import split_settings, stage_kinds
from robots import RobotDescription, RobotError, get_robot
from workbench.errors import ConfigError
from workbench.paths import profile_files
from workbench.plants import PLANTS
from workbench.scenario import Scenario, parse_scenario, scenario_to_dict

SECTIONS = ("robot", "plant", "locomotion", "stabilizer", "ik", "scenario", "profile")
DEFAULT_KINDS = {
    "robot": "mighty", "plant": "pybullet", "locomotion": "rail-zmp", "stabilizer": "measured", "ik": "auto",
}  # fmt: skip
NESTED = ("locomotion", "stabilizer")  # sections whose sub-tables are named after kinds
PROFILE_KEYS = ("name",)

# robot fields that a [robot] table may override, with their units
ROBOT_OVERRIDES = {
    "mass": "kg",
    "com_height": "m",
    "rail_half_width": "m",
    "leg_reach": "m",
    "swing_height": "m",
}


@dataclass(frozen=True)
class StageChoice:
    """A registered implementation and its validated parameters."""

    kind: str
    params: Any


@dataclass(frozen=True)
class RunConfig:
    """A validated configuration of one simulation run."""

    robot: RobotDescription
    plant: StageChoice
    locomotion_kind: str
    locomotion: Mapping[str, Any]  # the [locomotion] table, profile merged in (validated)
    stabilizer: StageChoice
    ik: StageChoice
    scenario: Scenario
    raw: Mapping[str, Any]  # the merged tables, for the record
    source: str = ""
    profile: str = ""  # the profile applied, "" for none

    @property
    def dt(self) -> float:
        """Control cycle and simulation step [s]."""
        return self.plant.params.dt

    def to_dict(self) -> dict[str, Any]:
        """The configuration as TOML-like tables (what summary.json records)."""
        data = copy.deepcopy(dict(self.raw))
        data["robot"] = {**data.get("robot", {}), "kind": self.robot.name}
        data["plant"] = {**data.get("plant", {}), "kind": self.plant.kind}
        data["locomotion"] = {**data.get("locomotion", {}), "kind": self.locomotion_kind}
        data["stabilizer"] = {**data.get("stabilizer", {}), "kind": self.stabilizer.kind}
        data["ik"] = {**data.get("ik", {}), "kind": self.ik.kind}
        data["scenario"] = scenario_to_dict(self.scenario)
        data["profile"] = {"name": self.profile or "none"}
        return data


def parse_value(text: str) -> Any:
    """A ``--set`` value: read as a TOML value, a bare word as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_override(data: dict[str, Any], assignment: str) -> None:
    """Apply one ``section.key=value`` (or ``section.kind.key=value``) to the tables in ``data``."""
    if "=" not in assignment:
        raise ConfigError(f"--set {assignment!r}: expected section.key=value")
    path, text = assignment.split("=", 1)
    parts = path.strip().split(".")
    nested = len(parts) == 3 and parts[0] in NESTED
    if not (len(parts) == 2 or nested) or not all(parts):
        raise ConfigError(
            f"--set {assignment!r}: expected section.key=value with section one of {', '.join(SECTIONS)}"
            f" (or {' / '.join(f'{n}.KIND.key' for n in NESTED)})"
        )
    section = parts[0]
    if section not in SECTIONS:
        raise ConfigError(f"--set {assignment!r}: unknown section {section!r}; valid: {', '.join(SECTIONS)}")
    table = data.setdefault(section, {})
    if not isinstance(table, dict):
        raise ConfigError(f"[{section}]: expected a table")
    if nested:
        table = table.setdefault(parts[1], {})
        if not isinstance(table, dict):
            raise ConfigError(f"--set {assignment!r}: {section}.{parts[1]} is not a table")
    table[parts[-1]] = parse_value(text.strip())


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file, raising ConfigError with the file and the parser's message."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such configuration file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, expected a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a UTF-8 text file") from None


def _kind(table: Mapping[str, Any], section: str) -> str:
    kind = table.get("kind", DEFAULT_KINDS[section])
    if not isinstance(kind, str):
        raise ConfigError(f"{section}.kind = {kind!r}: expected a name")
    return kind


def _robot(table: Mapping[str, Any]) -> RobotDescription:
    kind = _kind(table, "robot")
    try:
        robot = get_robot(kind)
    except RobotError as exc:
        raise ConfigError(f"robot.kind: {exc}") from None
    changes = {}
    for key, value in table.items():
        if key == "kind":
            continue
        if key not in ROBOT_OVERRIDES:
            valid = ", ".join(["kind", *ROBOT_OVERRIDES])
            raise ConfigError(f"robot.{key}: unknown key; valid keys: {valid}")
        changes[key] = coerce(value, float, f"robot.{key}")
    try:
        return dataclasses.replace(robot, **changes) if changes else robot
    except RobotError as exc:
        raise ConfigError(f"robot: {exc}") from None


def _stage(table: Mapping[str, Any], section: str, registry: Any, kind: str) -> StageChoice:
    try:
        cls = registry.get(kind)
    except UnknownKindError as exc:
        raise ConfigError(f"{section}.kind: {exc}") from None
    settings = {k: v for k, v in table.items() if k != "kind"}
    return StageChoice(kind, build_params(cls.Params, settings, section))


def profiles() -> dict[str, Path]:
    """The bundled profiles by name (``<plant>-<robot>``)."""
    return {path.stem: path for path in profile_files()}


def profile_summary(path: Path) -> str:
    """A profile's one-line summary: the first line of its leading comment ("" without one)."""
    for line in path.read_text().splitlines():
        if line.startswith("#"):
            return line.lstrip("#").strip()
        if line.strip():
            break
    return ""


def _profile(tables: Mapping[str, Any], plant: str, robot: str) -> tuple[str, dict[str, Any]]:
    """The profile's name and tables (``profile.name``: ``auto``, a profile's name or ``none``)."""
    table = tables["profile"]
    for key in table:
        if key not in PROFILE_KEYS:
            raise ConfigError(f"profile.{key}: unknown key; valid keys: {', '.join(PROFILE_KEYS)}")
    name = table.get("name", "auto")
    if not isinstance(name, str):
        raise ConfigError(f"profile.name = {name!r}: expected a profile name, auto or none")
    available = profiles()
    if name == "none":
        return "", {}
    if name == "auto":
        name = f"{plant}-{robot}"
        if name not in available:
            return "", {}
    if name not in available:
        raise ConfigError(
            f"profile.name = {name!r}: unknown profile; valid: auto, none, {', '.join(sorted(available))}"
        )
    data = read_toml(available[name])
    for section in data:
        if section not in ("plant", "locomotion", "stabilizer", "ik"):
            raise ConfigError(f"profile {name!r}: section [{section}] cannot be in a profile")
    return name, data


def _merge_kind_tables(
    profile: Mapping[str, Any], table: Mapping[str, Any], kinds: set[str]
) -> dict[str, Any]:
    """The profile's table under the user's: its sub-tables only for the kinds in the run."""
    merged: dict[str, Any] = {}
    for key, value in profile.items():
        if isinstance(value, Mapping):
            if key in kinds:
                merged[key] = dict(value)
        else:
            merged[key] = value
    for key, value in table.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def _stabilizer(table: Mapping[str, Any], kind: str) -> StageChoice:
    """The stabilizer: its flat keys, and its kind's sub-table over them."""
    try:
        cls = STABILIZERS.get(kind)
    except UnknownKindError as exc:
        raise ConfigError(f"stabilizer.kind: {exc}") from None
    settings = {}
    for key, value in table.items():
        if key == "kind":
            continue
        if isinstance(value, Mapping):
            if key not in STABILIZERS:
                raise ConfigError(
                    f"stabilizer.{key}: not a stabilizer kind; valid: {', '.join(STABILIZERS.names())}"
                )
            continue
        settings[key] = value
    own = table.get(kind, {})
    settings.update(own)
    sections = dict.fromkeys(own, f"stabilizer.{kind}")
    return StageChoice(kind, build_params(cls.Params, settings, "stabilizer", sections))


def build_config(data: Mapping[str, Any], source: str = "") -> RunConfig:
    """Validate merged tables into a :class:`RunConfig`."""
    for section, table in data.items():
        if section not in SECTIONS:
            raise ConfigError(f"[{section}]: unknown section; valid: {', '.join(SECTIONS)}")
        if not isinstance(table, Mapping):
            raise ConfigError(f"{section} = {table!r}: expected a table [{section}]")
    tables = {s: dict(data.get(s, {})) for s in SECTIONS}
    try:
        robot = _robot(tables["robot"])
        plant_kind = _kind(tables["plant"], "plant")
        try:
            plant_cls = PLANTS.get(plant_kind)
        except UnknownKindError as exc:
            raise ConfigError(f"plant.kind: {exc}") from None
        profile, prof = _profile(tables, plant_kind, robot.name)
        for section in ("plant", "ik"):
            tables[section] = {**prof.get(section, {}), **tables[section]}
        plant = _stage(tables["plant"], "plant", PLANTS, plant_kind)
        ik_kind = _kind(tables["ik"], "ik")
        if ik_kind == "auto":
            ik_kind = plant_cls.default_ik
        ik = _stage(tables["ik"], "ik", IK_STAGES, ik_kind)
        if plant_cls.takes_joint_targets and not IK_STAGES.get(ik_kind).produces_joint_targets:
            valid = [n for n in IK_STAGES.names() if IK_STAGES.get(n).produces_joint_targets]
            raise ConfigError(
                f"ik.kind {ik_kind!r}: plant {plant_kind!r} needs joint targets; valid: {', '.join(valid)}"
            )
        loco_kind = _kind(tables["locomotion"], "locomotion")
        kinds = set(stage_kinds(loco_kind, tables["locomotion"]).values())
        tables["locomotion"] = _merge_kind_tables(prof.get("locomotion", {}), tables["locomotion"], kinds)
        tables["locomotion"].pop("kind", None)
        split_settings(loco_kind, tables["locomotion"])  # validates
        stab_table, stab_profile = tables["stabilizer"], prof.get("stabilizer", {})
        stab_kind = _kind({**stab_profile, **stab_table}, "stabilizer")
        # the user's keys, flat or in the kind's table, win over the profile's, flat or not
        own = {key for key, value in stab_table.items() if not isinstance(value, Mapping)}
        own |= set(stab_table.get(stab_kind, {}) if isinstance(stab_table.get(stab_kind), Mapping) else ())
        profile_table = {
            key: value for key, value in stab_profile.items() if isinstance(value, Mapping) or key not in own
        }
        if isinstance(profile_table.get(stab_kind), Mapping):
            profile_table[stab_kind] = {k: v for k, v in profile_table[stab_kind].items() if k not in own}
        tables["stabilizer"] = _merge_kind_tables(profile_table, stab_table, {stab_kind})
        tables["stabilizer"]["kind"] = stab_kind
        stabilizer = _stabilizer(tables["stabilizer"], stab_kind)
        if not tables["scenario"]:
            raise ConfigError("[scenario]: missing (goals and duration)")
        scenario = parse_scenario(tables["scenario"])
    except ConfigError:
        raise
    except (ParameterError, UnknownKindError, RobotError) as exc:
        raise ConfigError(str(exc)) from None
    if plant.params.dt * 2 > scenario.duration:
        raise ConfigError(f"scenario.duration = {scenario.duration}: shorter than two cycles")
    return RunConfig(
        robot=robot,
        plant=plant,
        locomotion_kind=loco_kind,
        locomotion=tables["locomotion"],
        stabilizer=stabilizer,
        ik=ik,
        scenario=scenario,
        raw=tables,
        source=source,
        profile=profile,
    )


def load_config(
    path: str | Path | None,
    overrides: Sequence[str] = (),
    then: Callable[[dict[str, Any]], None] | None = None,
) -> RunConfig:
    """Read a TOML file (or start empty), apply ``--set`` overrides, validate.

    ``then``, when given, changes the tables after the overrides and before the validation
    (the CLI applies its ``--set``, derived keys included, with it: :mod:`workbench.suites.derived`).
    """
    data: dict[str, Any] = read_toml(Path(path)) if path is not None else {}
    data = copy.deepcopy(data)
    for assignment in overrides:
        apply_override(data, assignment)
    if then is not None:
        then(data)
    return build_config(data, source=str(path) if path is not None else "")
