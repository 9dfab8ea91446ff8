"""Derived grid keys: suite parameters that turn into configuration items.

A grid or ``[suite.derived]`` key ``group.name`` whose group is listed here is not a
configuration path: the values of a group are collected per run and converted into
configuration items by the group's function. The only group so far is ``push``:

- ``push.magnitude`` [N s], ``push.direction`` [deg, 0 = +x (forward), 90 = +y (left)],
  ``push.t`` [s] start time, ``push.duration`` [s] (default 0.1): one push appended to
  ``scenario.pushes`` as ``{t, impulse = [m cos d, m sin d], duration}``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

from workbench.errors import ConfigError


def _push(values: Mapping[str, Any], data: dict[str, Any]) -> None:
    for key in ("magnitude", "direction", "t"):
        if key not in values:
            raise ConfigError(f"push.{key}: missing (a push needs push.magnitude, push.direction and push.t)")
    for key, value in values.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"push.{key} = {value!r}: expected a number")
    magnitude = float(values["magnitude"])
    direction = math.radians(float(values["direction"]))
    push = {
        "t": float(values["t"]),
        "impulse": [round(magnitude * math.cos(direction), 12), round(magnitude * math.sin(direction), 12)],
        "duration": float(values.get("duration", 0.1)),
    }
    scenario = data.setdefault("scenario", {})
    scenario["pushes"] = [*scenario.get("pushes", []), push]


# group -> (valid keys, function applying the collected values to the tables)
DERIVED: dict[str, tuple[tuple[str, ...], Callable[[Mapping[str, Any], dict[str, Any]], None]]] = {
    "push": (("magnitude", "direction", "t", "duration"), _push),
}


def is_derived(path: str) -> bool:
    """Whether ``path`` names a derived key rather than a configuration item."""
    return path.split(".", 1)[0] in DERIVED


def check_derived(path: str) -> None:
    """Raise ConfigError when ``path`` is a derived group with an unknown key."""
    group, _, key = path.partition(".")
    keys, _ = DERIVED[group]
    if key not in keys:
        raise ConfigError(f"{path}: unknown key of {group}; valid: {', '.join(f'{group}.{k}' for k in keys)}")


def apply_derived(values: Mapping[str, Any], data: dict[str, Any]) -> None:
    """Apply the derived ``values`` (path -> value) of one run to the tables ``data``."""
    groups: dict[str, dict[str, Any]] = {}
    for path, value in values.items():
        group, _, key = path.partition(".")
        groups.setdefault(group, {})[key] = value
    for group, collected in groups.items():
        DERIVED[group][1](collected, data)
