"""Named controller stacks and the factory that builds a locomotion stage from settings.

A stack is a named preset: a footstep stage and a COM stage composed by
:class:`~controllers.base.ComposedLocomotion`. A monolithic locomotion stage (an MPC) is
registered in ``LOCOMOTION_STAGES`` directly. Either kind is selected by one name.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from controllers.base import ComposedLocomotion, LocomotionStage
from controllers.params import ParameterError, build_params, param_fields
from controllers.registry import (
    COM_STAGES,
    FOOTSTEP_STAGES,
    LOCOMOTION_STAGES,
    STABILIZERS,
    Registry,
    UnknownKindError,
)
from robots import RobotDescription


@dataclass(frozen=True)
class StackPreset:
    """A named pair of footstep and COM stages."""

    name: str
    footstep: str
    com: str
    summary: str
    settings: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)  # stage kind -> defaults


STACKS: Registry[StackPreset] = Registry("stack")


def register_stack(
    name: str, footstep: str, com: str, summary: str, settings: Mapping[str, Mapping[str, Any]] | None = None
) -> None:
    """Register a stack preset under ``name``; ``settings`` (stage kind -> key -> value) are defaults."""
    STACKS.add(name, StackPreset(name, footstep, com, summary, dict(settings or {})))


register_stack(
    "rail-zmp", "virtual-rail", "zmp-stepping", "the paper's controller: virtual rails + ZMP law (11)"
)

register_stack(
    "rail-zmp-adaptive",
    "virtual-rail",
    "zmp-stepping",
    "rail-zmp with the time-aware allowable region (the paper's proposed extension)",
    # the target stops moving 20 ms before touchdown (docs/design/time-aware-region.md)
    {"virtual-rail": {"time_aware": True, "freeze_time": 0.02}},
)

# keys of [locomotion] that swap the halves of a composed stack
STAGE_KEYS = ("footstep", "com")


def locomotion_names() -> list[str]:
    """Every valid ``locomotion.kind``: stacks, then monolithic stages."""
    return STACKS.names() + LOCOMOTION_STAGES.names()


def stage_kinds(kind: str, table: Mapping[str, Any]) -> dict[str, str]:
    """The stage kind of each role of ``locomotion.kind = kind`` (``footstep``/``com`` swaps applied).

    Raises:
        UnknownKindError: ``kind`` (or a swapped stage) is not registered.
    """
    if kind in STACKS:
        preset = STACKS.get(kind)
        kinds = {}
        for role, default, registry in (
            ("footstep", preset.footstep, FOOTSTEP_STAGES), ("com", preset.com, COM_STAGES)
        ):  # fmt: skip
            name = table.get(role, default)
            if not isinstance(name, str):
                raise ParameterError(f"locomotion.{role} = {name!r}: expected a stage name")
            try:
                registry.get(name)
            except UnknownKindError as exc:
                raise UnknownKindError(f"locomotion.{role}: {exc}") from None
            kinds[role] = name
        return kinds
    if kind in LOCOMOTION_STAGES:
        LOCOMOTION_STAGES.get(kind)
        return {"locomotion": kind}
    unavailable = {**STACKS.unavailable(), **LOCOMOTION_STAGES.unavailable()}
    if kind in unavailable:
        raise UnknownKindError(f"locomotion stage {kind!r} is unavailable: {unavailable[kind]}")
    raise UnknownKindError(f"unknown locomotion.kind {kind!r}; valid: {', '.join(locomotion_names())}")


def stage_class(role: str, stage: str) -> type:
    """The class registered for ``stage`` in the registry of ``role``."""
    registry = {"footstep": FOOTSTEP_STAGES, "com": COM_STAGES}.get(role, LOCOMOTION_STAGES)
    return registry.get(stage)


def locomotion_params(kind: str, table: Mapping[str, Any]) -> dict[str, type]:
    """Parameter classes that a locomotion kind takes, by stage role."""
    return {role: stage_class(role, stage).Params for role, stage in stage_kinds(kind, table).items()}


def stage_tables(
    kind: str, table: Mapping[str, Any], section: str = "locomotion"
) -> dict[str, dict[str, Any]]:
    """The settings of each role from a ``[locomotion]`` table, not yet validated.

    The stack's preset comes first, then the table: a sub-table named after a stage kind
    (``[locomotion.virtual-rail]``) goes to that stage, and a flat key to the one stage that
    declares it; a flat key that two stages declare is an error naming both, as is a key that
    none declares, or a sub-table of a stage that is not part of the run.
    """
    kinds = stage_kinds(kind, table)
    fields = {role: param_fields(stage_class(role, stage).Params) for role, stage in kinds.items()}
    by_kind = {stage: role for role, stage in kinds.items()}
    per_role: dict[str, dict[str, Any]] = {role: {} for role in kinds}
    preset = STACKS.get(kind).settings if kind in STACKS else {}
    for stage, settings in preset.items():
        if stage in by_kind:
            per_role[by_kind[stage]].update(settings)
    stage_keys = STAGE_KEYS if kind in STACKS else ()
    flat: dict[str, Any] = {}
    for key, value in table.items():
        if key == "kind" or key in stage_keys:
            continue
        if isinstance(value, Mapping):
            if key not in by_kind:
                stages = ", ".join(kinds.values())
                raise ParameterError(
                    f"{section}.{key}: not a stage of locomotion.kind {kind!r} (its stages: {stages})"
                )
            per_role[by_kind[key]].update(value)
        else:
            flat[key] = value
    for key, value in flat.items():
        roles = [role for role, f in fields.items() if key in f]
        if not roles:
            valid = sorted({name for f in fields.values() for name in f} | set(stage_keys))
            raise ParameterError(
                f"{section}.{key}: unknown key for locomotion.kind {kind!r}{_stabilizer_hint(key)}; "
                f"valid keys: {', '.join(valid)}"
            )
        if len(roles) > 1:
            names = [kinds[r] for r in roles]
            raise ParameterError(
                f"{section}.{key}: declared by {' and '.join(names)}; set it as "
                + " or ".join(f"{section}.{n}.{key}" for n in names)
            )
        per_role[roles[0]][key] = value
    return per_role


def _stabilizer_hint(key: str) -> str:
    """A pointer to the stabilizer for a key that is one of its settings (they were locomotion keys)."""
    if key == "feedback":
        return " (the feedback scheme is the stabilizer's kind now: stabilizer.kind)"
    for name in STABILIZERS:
        if key in param_fields(STABILIZERS.get(name).Params):
            return f" (a setting of the stabilizer: stabilizer.{key})"
    return ""


def split_settings(kind: str, table: Mapping[str, Any], section: str = "locomotion") -> dict[str, Any]:
    """Validate a ``[locomotion]`` table of ``kind`` into parameters by role (:func:`stage_tables`)."""
    kinds = stage_kinds(kind, table)
    per_role = stage_tables(kind, table, section)
    return {
        role: build_params(stage_class(role, kinds[role]).Params, per_role[role], f"{section}.{kinds[role]}")
        for role in kinds
    }


def build_locomotion(
    kind: str, settings: Mapping[str, Any], robot: RobotDescription, dt: float
) -> LocomotionStage:
    """Build the locomotion stage ``kind`` from a ``[locomotion]`` table (:func:`stage_tables`)."""
    params = split_settings(kind, settings)
    kinds = stage_kinds(kind, settings)
    if kind in STACKS:
        footstep_cls = FOOTSTEP_STAGES.get(kinds["footstep"])
        com_cls = COM_STAGES.get(kinds["com"])
        return ComposedLocomotion(
            footstep_cls(params["footstep"], robot, dt), com_cls(params["com"], robot, dt), name=kind
        )
    cls = LOCOMOTION_STAGES.get(kind)
    return cls(params["locomotion"], robot, dt)
