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
from controllers.registry import COM_STAGES, FOOTSTEP_STAGES, LOCOMOTION_STAGES, Registry, UnknownKindError
from robots import RobotDescription


@dataclass(frozen=True)
class StackPreset:
    """A named pair of footstep and COM stages."""

    name: str
    footstep: str
    com: str
    summary: str
    settings: Mapping[str, Any] = field(default_factory=dict)  # defaults the preset sets


STACKS: Registry[StackPreset] = Registry("stack")


def register_stack(
    name: str, footstep: str, com: str, summary: str, settings: Mapping[str, Any] | None = None
) -> None:
    """Register a stack preset under ``name``; ``settings`` are defaults the user may override."""
    STACKS.add(name, StackPreset(name, footstep, com, summary, dict(settings or {})))


register_stack(
    "rail-zmp", "virtual-rail", "zmp-stepping", "the paper's controller: virtual rails + ZMP law (11)"
)

register_stack(
    "rail-zmp-adaptive",
    "virtual-rail",
    "zmp-stepping",
    "rail-zmp with the time-aware allowable region (the paper's proposed extension)",
    # the target stops moving 20 ms before touchdown: the swing foot's reach is then
    # +-0.7 mm, and corrections only chase the capture point's last tracking errors (on
    # pybullet, paper_a: 182 corrected cycles, ZMP RMS 19.5 mm; frozen: none, 9.6 mm).
    # 30 ms cost one fall in goal-change on pybullet (backwards, changed at 2.38 s)
    {"time_aware": True, "freeze_time": 0.02},
)

# keys of [locomotion] that swap the halves of a composed stack
STAGE_KEYS = ("footstep", "com")


def locomotion_names() -> list[str]:
    """Every valid ``locomotion.kind``: stacks, then monolithic stages."""
    return STACKS.names() + LOCOMOTION_STAGES.names()


def locomotion_params(kind: str, settings: Mapping[str, Any]) -> dict[str, type]:
    """Parameter classes that a locomotion kind takes, by stage role.

    Raises:
        UnknownKindError: ``kind`` (or a swapped stage) is not registered.
    """
    if kind in STACKS:
        preset = STACKS.get(kind)
        footstep = settings.get("footstep", preset.footstep)
        com = settings.get("com", preset.com)
        for role, name, registry in (("footstep", footstep, FOOTSTEP_STAGES), ("com", com, COM_STAGES)):
            if not isinstance(name, str):
                raise ParameterError(f"locomotion.{role} = {name!r}: expected a stage name")
            try:
                registry.get(name)
            except UnknownKindError as exc:
                raise UnknownKindError(f"locomotion.{role}: {exc}") from None
        return {"footstep": FOOTSTEP_STAGES.get(footstep).Params, "com": COM_STAGES.get(com).Params}
    if kind in LOCOMOTION_STAGES:
        return {"locomotion": LOCOMOTION_STAGES.get(kind).Params}
    unavailable = {**STACKS.unavailable(), **LOCOMOTION_STAGES.unavailable()}
    if kind in unavailable:
        raise UnknownKindError(f"locomotion stage {kind!r} is unavailable: {unavailable[kind]}")
    raise UnknownKindError(f"unknown locomotion.kind {kind!r}; valid: {', '.join(locomotion_names())}")


def split_settings(kind: str, settings: Mapping[str, Any], section: str = "locomotion") -> dict[str, Any]:
    """Validate flat ``settings`` of a locomotion kind into parameter instances by role.

    In a composed stack a key goes to every stage that declares it; ``footstep`` and
    ``com`` name the stages. A key no stage declares is an error listing the valid keys.
    """
    if kind in STACKS:
        settings = {**STACKS.get(kind).settings, **settings}
    classes = locomotion_params(kind, settings)
    fields = {role: param_fields(cls) for role, cls in classes.items()}
    stage_keys = STAGE_KEYS if kind in STACKS else ()
    valid = sorted({name for f in fields.values() for name in f} | set(stage_keys))
    per_role: dict[str, dict[str, Any]] = {role: {} for role in classes}
    for key, value in settings.items():
        if key in stage_keys:
            continue
        roles = [role for role, f in fields.items() if key in f]
        if not roles:
            raise ParameterError(
                f"{section}.{key}: unknown key for locomotion.kind {kind!r}; valid keys: {', '.join(valid)}"
            )
        for role in roles:
            per_role[role][key] = value
    return {role: build_params(classes[role], per_role[role], section) for role in classes}


def build_locomotion(
    kind: str, settings: Mapping[str, Any], robot: RobotDescription, dt: float
) -> LocomotionStage:
    """Build the locomotion stage ``kind`` with flat ``settings`` (a TOML table)."""
    params = split_settings(kind, settings)
    if kind in STACKS:
        preset = STACKS.get(kind)
        footstep_cls = FOOTSTEP_STAGES.get(settings.get("footstep", preset.footstep))
        com_cls = COM_STAGES.get(settings.get("com", preset.com))
        return ComposedLocomotion(
            footstep_cls(params["footstep"], robot, dt), com_cls(params["com"], robot, dt), name=kind
        )
    cls = LOCOMOTION_STAGES.get(kind)
    return cls(params["locomotion"], robot, dt)
