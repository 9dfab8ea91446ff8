"""Run configuration: TOML files with ``--set`` overrides, validated into a frozen object.

A configuration has the sections ``[robot]``, ``[plant]``, ``[locomotion]``, ``[ik]`` and
``[scenario]``. In the first four, ``kind`` picks a registered implementation and the other
keys are its parameters (see ``workbench list --params``). A plant may suggest locomotion
settings it needs (``Plant.locomotion_defaults``, e.g. the COM feedback scheme on
``pybullet``), and so may a robot (``RobotDescription.locomotion_defaults``, e.g. a step
time scaled to its size; the robot's win over the plant's); they apply when the
configuration leaves them unset, and are recorded. A suggestion ``KIND.KEY`` applies only
to ``locomotion.kind = KIND`` (:func:`resolve_suggestions`). Everything wrong is reported as
one :class:`ConfigError` line naming the item and the valid choices.
"""

from __future__ import annotations

import copy
import dataclasses
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controllers.params import ParameterError, build_params, coerce, param_fields
from controllers.registry import IK_STAGES, UnknownKindError
from controllers.stacks import locomotion_params, split_settings
from robots import RobotDescription, RobotError, get_robot
from workbench.errors import ConfigError
from workbench.plants import PLANTS
from workbench.scenario import Scenario, parse_scenario, scenario_to_dict

SECTIONS = ("robot", "plant", "locomotion", "ik", "scenario")
DEFAULT_KINDS = {"robot": "mighty", "plant": "pybullet", "locomotion": "rail-zmp", "ik": "auto"}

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
    locomotion: Mapping[str, Any]  # validated flat settings (re-checked when built)
    ik: StageChoice
    scenario: Scenario
    raw: Mapping[str, Any]  # the merged tables, for the record
    source: str = ""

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
        data["ik"] = {**data.get("ik", {}), "kind": self.ik.kind}
        data["scenario"] = scenario_to_dict(self.scenario)
        return data


def parse_value(text: str) -> Any:
    """A ``--set`` value: read as a TOML value, a bare word as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_override(data: dict[str, Any], assignment: str) -> None:
    """Apply one ``section.key=value`` to the tables in ``data``."""
    if "=" not in assignment:
        raise ConfigError(f"--set {assignment!r}: expected section.key=value")
    path, text = assignment.split("=", 1)
    parts = path.strip().split(".")
    if len(parts) != 2 or not all(parts):
        raise ConfigError(
            f"--set {assignment!r}: expected section.key=value with section one of {', '.join(SECTIONS)}"
        )
    section, key = parts
    if section not in SECTIONS:
        raise ConfigError(f"--set {assignment!r}: unknown section {section!r}; valid: {', '.join(SECTIONS)}")
    table = data.setdefault(section, {})
    if not isinstance(table, dict):
        raise ConfigError(f"[{section}]: expected a table")
    table[key] = parse_value(text.strip())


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
        plant = _stage(tables["plant"], "plant", PLANTS, plant_kind)
        plant_cls = PLANTS.get(plant_kind)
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
        loco_settings = {k: v for k, v in tables["locomotion"].items() if k != "kind"}
        declared = {
            name for cls in locomotion_params(loco_kind, loco_settings).values() for name in param_fields(cls)
        }
        # the robot's suggestions override the plant's; the configuration overrides both
        suggestions = {
            **resolve_suggestions(loco_kind, plant_cls.locomotion_defaults),
            **resolve_suggestions(loco_kind, dict(robot.locomotion_defaults)),
        }
        for key, value in suggestions.items():
            if key in declared and key not in loco_settings:
                loco_settings[key] = value  # a suggestion, recorded with the run
                tables["locomotion"][key] = value
        split_settings(loco_kind, loco_settings)  # validates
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
        locomotion=loco_settings,
        ik=ik,
        scenario=scenario,
        raw=tables,
        source=source,
    )


def resolve_suggestions(kind: str, suggestions: Mapping[str, Any]) -> dict[str, Any]:
    """The suggested locomotion settings that apply to ``locomotion.kind = kind``.

    A key ``KEY`` applies to every stage that declares it; a key ``KIND.KEY`` only when the
    locomotion kind is ``KIND`` (e.g. ``herdt-mpc.weight_zmp``, whose meaning differs from
    the ``preview`` stage's ``weight_zmp``), and then it wins over a plain ``KEY``.
    """
    plain = {key: value for key, value in suggestions.items() if "." not in key}
    for key, value in suggestions.items():
        qualifier, _, name = key.rpartition(".")
        if qualifier == kind:
            plain[name] = value
    return plain


def load_config(path: str | Path | None, overrides: Sequence[str] = ()) -> RunConfig:
    """Read a TOML file (or start empty), apply ``--set`` overrides, validate."""
    data: dict[str, Any] = read_toml(Path(path)) if path is not None else {}
    data = copy.deepcopy(data)
    for assignment in overrides:
        apply_override(data, assignment)
    return build_config(data, source=str(path) if path is not None else "")
