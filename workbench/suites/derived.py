"""Derived keys: grid and ``--set`` parameters that turn into configuration items.

A grid key, or a ``--set`` of ``workbench run`` and ``workbench bench``, ``group.name`` whose
group is listed here is not a configuration path: the values of a group are collected per
run and converted into configuration items by the group's function (a ``--set`` value wins
over a grid level of the same key). The groups:

- ``push``: ``push.magnitude`` [N s], ``push.direction`` [deg, 0 = +x (forward), 90 = +y
  (left)], ``push.t`` [s] start time, ``push.duration`` [s] (default 0.1): one push appended
  to ``scenario.pushes`` as ``{t, impulse = [m cos d, m sin d], duration}``.
- ``goals``: a seeded random goal sequence replacing ``scenario.goals``. ``goals.seed``
  (an integer, required); ``goals.count`` goals (default 3), the first at 0 s, each next one
  ``goals.min_interval`` to ``goals.max_interval`` [s] after the previous (defaults 0.3 and
  3.0); each goal's x and y uniform in ``[-goals.reach, goals.reach]`` [m] (default 0.5) of
  the start, its yaw uniform in ``[-goals.yaw, goals.yaw]`` [deg] (default 180). Rounded to
  1 mm, 0.1 deg and 1 ms. Python's ``random.Random(seed).random()``, whose sequence Python
  keeps from version to version, draws them: a seed gives the same goals everywhere.
"""

from __future__ import annotations

import inspect
import math
import random
from collections.abc import Callable, Mapping, Sequence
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


def random_goals(
    seed: int,
    count: int = 3,
    reach: float = 0.5,
    yaw: float = 180.0,
    min_interval: float = 0.3,
    max_interval: float = 3.0,
) -> list[dict[str, float]]:
    """A seeded random goal sequence (the ``goals`` group of the module docstring).

    Returns:
        ``count`` goals ``{t [s], x [m], y [m], yaw [deg]}``, the first at 0 s.
    """
    draw = random.Random(seed).random
    goals = []
    t = 0.0
    for i in range(count):
        if i:
            t += min_interval + (max_interval - min_interval) * draw()
        x = reach * (2.0 * draw() - 1.0)
        y = reach * (2.0 * draw() - 1.0)
        heading = yaw * (2.0 * draw() - 1.0)
        goals.append(
            {"t": round(t, 3), "x": round(x, 3) + 0.0, "y": round(y, 3) + 0.0, "yaw": round(heading, 1) + 0.0}
        )
    return goals


GOAL_DEFAULTS = {
    name: p.default for name, p in inspect.signature(random_goals).parameters.items() if name != "seed"
}
"""The ``goals`` group's keys but the seed, and their defaults (:func:`random_goals`'s)."""


def _goals(values: Mapping[str, Any], data: dict[str, Any]) -> None:
    if "seed" not in values:
        raise ConfigError("goals.seed: missing (a random goal sequence needs goals.seed)")
    seed = values["seed"]
    if isinstance(seed, bool) or not isinstance(seed, (int, float)) or not float(seed).is_integer():
        raise ConfigError(f"goals.seed = {seed!r}: expected an integer")
    given = {**GOAL_DEFAULTS, **{k: v for k, v in values.items() if k != "seed"}}
    for key, value in given.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"goals.{key} = {value!r}: expected a finite number")
    count = given["count"]
    if not float(count).is_integer() or count < 1:
        raise ConfigError(f"goals.count = {count!r}: expected an integer >= 1")
    for key in ("reach", "yaw", "min_interval"):
        if given[key] < 0.0:
            raise ConfigError(f"goals.{key} = {given[key]!r}: must be >= 0")
    if given["min_interval"] <= 0.0:
        raise ConfigError(f"goals.min_interval = {given['min_interval']!r}: must be > 0")
    if given["max_interval"] < given["min_interval"]:
        raise ConfigError(
            f"goals.max_interval = {given['max_interval']!r}: must be >= goals.min_interval "
            f"({given['min_interval']!r})"
        )
    if given["yaw"] > 180.0:
        raise ConfigError(f"goals.yaw = {given['yaw']!r}: must be <= 180 (deg)")
    given = {key: (int if key == "count" else float)(value) for key, value in given.items()}
    data.setdefault("scenario", {})["goals"] = random_goals(int(seed), **given)


# group -> (valid keys, function applying the collected values to the tables)
DERIVED: dict[str, tuple[tuple[str, ...], Callable[[Mapping[str, Any], dict[str, Any]], None]]] = {
    "push": (("magnitude", "direction", "t", "duration"), _push),
    "goals": (("seed", *GOAL_DEFAULTS), _goals),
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


def split_overrides(overrides: Sequence[str]) -> tuple[list[str], dict[str, Any]]:
    """The ``--set`` assignments of configuration paths, and the derived keys' values, checked.

    Raises:
        ConfigError: an assignment without ``=``, or an unknown key of a derived group.
    """
    from workbench.config import parse_value

    plain: list[str] = []
    derived: dict[str, Any] = {}
    for assignment in overrides:
        path, sep, text = assignment.partition("=")
        path = path.strip()
        if sep and is_derived(path):
            check_derived(path)
            derived[path] = parse_value(text.strip())
        else:
            plain.append(assignment)
    return plain, derived


def apply_overrides(data: dict[str, Any], overrides: Sequence[str]) -> None:
    """Apply ``--set`` overrides to the tables ``data``: configuration paths, then derived keys."""
    from workbench.config import apply_override

    plain, derived = split_overrides(overrides)
    for assignment in plain:
        apply_override(data, assignment)
    apply_derived(derived, data)


def apply_derived(values: Mapping[str, Any], data: dict[str, Any]) -> None:
    """Apply the derived ``values`` (path -> value) of one run to the tables ``data``."""
    groups: dict[str, dict[str, Any]] = {}
    for path, value in values.items():
        group, _, key = path.partition(".")
        groups.setdefault(group, {})[key] = value
    for group, collected in groups.items():
        DERIVED[group][1](collected, data)
