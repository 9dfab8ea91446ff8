"""Parameter grids of a suite: axes of values, and dotted paths that place them in a config.

A grid axis maps a *path* to its *levels*. A path is ``section.key`` with optional list
indices and deeper keys (``scenario.goals[1].t``, ``scenario.goals[1]``), or a derived key
(see :mod:`workbench.suites.derived`). Levels are written in one of three ways:

- a list: ``[0.1, 0.2]`` (each level labelled by its value);
- a range: ``{ from = 1.6, to = 3.2, step = 0.02 }`` (both ends included, values rounded
  to 9 decimals so that ids do not depend on floating-point noise; integers when ``from``,
  ``to`` and ``step`` all are: ``{ from = 0, to = 99, step = 1 }``, seeds);
- named levels: ``{ right-90 = { x = 0.25, y = -0.25, yaw = -90 }, backwards = {...} }``
  (a table whose keys are not exactly ``from``, ``to``, ``step``).
"""

from __future__ import annotations

import itertools
import json
import math
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from workbench.errors import ConfigError

RANGE_KEYS = frozenset({"from", "to", "step"})
MAX_RANGE_LEVELS = 100_000
_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_\-]*)((?:\[\d+\])*)")


@dataclass(frozen=True)
class Level:
    """One value of an axis, with the label that the results file records."""

    label: str
    value: Any


@dataclass(frozen=True)
class Axis:
    """A named list of levels swept over."""

    path: str
    levels: tuple[Level, ...]


def _label(value: Any) -> str:
    if isinstance(value, (dict, list)):
        return json.dumps(value, sort_keys=True, separators=(",", ":"))
    return str(value)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{where} = {value!r}: expected a finite number")
    return float(value)


def parse_levels(path: str, spec: Any) -> Axis:
    """Read the levels of the axis at ``path`` (a list, a range table or named levels).

    Raises:
        ConfigError: the spec is empty, or a range is malformed or too long.
    """
    where = f"grid.{path}"
    if isinstance(spec, list):
        if not spec:
            raise ConfigError(f"{where}: empty list of levels")
        return Axis(path, tuple(Level(_label(v), v) for v in spec))
    if isinstance(spec, Mapping):
        if set(spec) == RANGE_KEYS:
            start = _number(spec["from"], f"{where}.from")
            stop = _number(spec["to"], f"{where}.to")
            step = _number(spec["step"], f"{where}.step")
            if step <= 0.0 or stop < start:
                raise ConfigError(f"{where}: expected from <= to and step > 0 (got {start}, {stop}, {step})")
            count = int(math.floor((stop - start) / step + 1e-9)) + 1
            if count > MAX_RANGE_LEVELS:
                raise ConfigError(f"{where}: {count} levels, more than {MAX_RANGE_LEVELS}")
            if all(isinstance(spec[k], int) and not isinstance(spec[k], bool) for k in RANGE_KEYS):
                values = [spec["from"] + i * spec["step"] for i in range(count)]
            else:
                values = [round(start + i * step, 9) for i in range(count)]
            return Axis(path, tuple(Level(_label(v), v) for v in values))
        if not spec:
            raise ConfigError(f"{where}: empty table of levels")
        if RANGE_KEYS & set(spec):
            raise ConfigError(
                f"{where}: a range needs exactly the keys from, to, step (got {', '.join(spec)})"
            )
        return Axis(path, tuple(Level(str(name), value) for name, value in spec.items()))
    raise ConfigError(
        f"{where} = {spec!r}: expected a list of levels, a {{from, to, step}} range"
        " or a table of named levels"
    )


def product(axes: tuple[Axis, ...]) -> Iterator[tuple[Level, ...]]:
    """Every combination of levels, the first axis varying slowest."""
    return itertools.product(*(axis.levels for axis in axes))


def split_path(path: str) -> list[str | int]:
    """``scenario.goals[1].t`` -> ``["scenario", "goals", 1, "t"]``.

    Raises:
        ConfigError: the path is not dotted names with optional ``[index]`` suffixes.
    """
    parts: list[str | int] = []
    for chunk in path.split("."):
        match = _TOKEN.fullmatch(chunk)
        if match is None:
            raise ConfigError(
                f"grid path {path!r}: expected dotted names with optional [index], e.g. scenario.goals[1].t"
            )
        parts.append(match.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", match.group(2)))
    return parts


def set_path(data: dict[str, Any], path: str, value: Any) -> None:
    """Set ``value`` at ``path`` in nested tables and lists, creating missing tables.

    Raises:
        ConfigError: an index is out of range or a step goes through a non-container.
    """
    parts = split_path(path)
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        nxt = parts[i + 1]
        where = _where(parts[: i + 1])
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                size = len(node) if isinstance(node, list) else 0
                raise ConfigError(f"{path}: {where} out of range (the list has {size} items)")
            child = node[part]
        else:
            if not isinstance(node, dict):
                raise ConfigError(f"{path}: {where} is not a table")
            child = node.get(part)
            if child is None:
                child = [] if isinstance(nxt, int) else {}
                node[part] = child
        if isinstance(nxt, int) and not isinstance(child, list):
            raise ConfigError(f"{path}: {where} is not a list")
        if isinstance(nxt, str) and not isinstance(child, dict):
            raise ConfigError(f"{path}: {where} is not a table")
        node = child
    last = parts[-1]
    if isinstance(last, int):
        if last >= len(node):
            raise ConfigError(f"{path}: index {last} out of range (the list has {len(node)} items)")
        node[last] = value
    else:
        node[last] = value


def path_depth(path: str) -> int:
    """Number of steps in ``path`` (shallower paths are applied first)."""
    return len(split_path(path))


def _where(parts: list[str | int]) -> str:
    out = ""
    for part in parts:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else part)
    return out
