"""Parameter dataclasses: declaring fields with units and bounds, building them from data.

A stage's parameters are a frozen dataclass whose fields are declared with :func:`param`,
which records the unit, a one-line doc and the valid range. :func:`build_params` turns a
plain mapping (a TOML table) into an instance, with a one-line :class:`ParameterError`
naming the bad key and the valid choices for anything wrong.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar


class ControllerError(Exception):
    """Base of the errors raised by the controllers library."""


class ParameterError(ControllerError, ValueError):
    """A parameter is missing, unknown, of the wrong type or out of range."""


ANGLE_UNITS = ("deg", "deg/s", "deg/s^2")
"""Units of angle fields: given in degrees, held in radians (converted once, when built)."""


def to_radians(value: Any) -> Any:
    """Degrees to radians, element-wise through tuples; None stays None."""
    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, tuple):
        return tuple(to_radians(v) for v in value)
    return math.radians(value)


def to_degrees(value: Any) -> Any:
    """Radians to degrees, element-wise through tuples; None stays None."""
    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, tuple):
        return tuple(to_degrees(v) for v in value)
    return round(math.degrees(value), 9)


def param(
    default: Any,
    unit: str,
    doc: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    le: float | None = None,
    choices: tuple[str, ...] | None = None,
) -> Any:
    """Declare a parameter field with its unit ("-" when none), doc and valid range.

    A field whose unit is an angle (:data:`ANGLE_UNITS`) takes its default and bounds in
    degrees, as a user gives them, and holds radians: :func:`build_params` converts.
    """
    metadata = {"unit": unit, "doc": doc, "gt": gt, "ge": ge, "le": le, "choices": choices}
    if unit in ANGLE_UNITS:
        default = to_radians(default)
    return dataclasses.field(default=default, metadata=metadata)


T = TypeVar("T")


def _type_name(tp: Any) -> str:
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    return "a list" if typing.get_origin(tp) is tuple else str(tp)


def coerce(value: Any, tp: Any, where: str) -> Any:
    """Convert a TOML value to the annotated type ``tp``, or raise ParameterError."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return coerce(value, arg, where)
            except ParameterError as exc:
                errors.append(str(exc))
        raise ParameterError(errors[0] if errors else f"{where}: bad value {value!r}")
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{where} = {value!r}: expected a number")
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError(f"{where} = {value!r}: must be finite (no NaN or infinity)")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer() and math.isfinite(value):
                return int(value)
            raise ParameterError(f"{where} = {value!r}: expected an integer")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ParameterError(f"{where} = {value!r}: expected true or false")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ParameterError(f"{where} = {value!r}: expected a string")
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ParameterError(f"{where} = {value!r}: expected a list")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(coerce(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ParameterError(f"{where} = {value!r}: expected a list of {len(args)} items")
        return tuple(coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))
    raise ParameterError(f"{where}: unsupported parameter type {tp}")  # pragma: no cover


def check_range(value: Any, f: dataclasses.Field, where: str) -> None:
    """Check ``value`` against the bounds and choices declared on field ``f``."""
    meta = f.metadata
    if value is None:
        return
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise ParameterError(f"{where} = {value!r}: valid choices: {', '.join(choices)}")
    numbers = value if isinstance(value, tuple) else (value,)
    for number in numbers:
        if not isinstance(number, (int, float)) or isinstance(number, bool):
            continue
        unit = meta.get("unit", "")
        if meta.get("gt") is not None and not number > meta["gt"]:
            raise ParameterError(f"{where} = {value!r}: must be > {meta['gt']} [{unit}]")
        if meta.get("ge") is not None and not number >= meta["ge"]:
            raise ParameterError(f"{where} = {value!r}: must be >= {meta['ge']} [{unit}]")
        if meta.get("le") is not None and not number <= meta["le"]:
            raise ParameterError(f"{where} = {value!r}: must be <= {meta['le']} [{unit}]")


def param_fields(cls: type) -> dict[str, tuple[dataclasses.Field, Any]]:
    """Fields of a parameter dataclass with their resolved type annotations."""
    hints = typing.get_type_hints(cls)
    return {f.name: (f, hints[f.name]) for f in dataclasses.fields(cls)}


def build_params(
    cls: type[T], data: Mapping[str, Any], section: str, sections: Mapping[str, str] | None = None
) -> T:
    """Build parameter dataclass ``cls`` from ``data``; unknown keys and bad values raise.

    Args:
        cls: a dataclass whose fields were declared with :func:`param`.
        data: key -> value, as read from TOML.
        section: prefix for error messages (e.g. ``"locomotion"``).
        sections: the prefix of the keys read from another table (e.g. a kind's sub-table).
    """
    fields = param_fields(cls)
    prefix = sections or {}
    for key in data:
        if key not in fields:
            valid = ", ".join(sorted(fields)) or "(none)"
            raise ParameterError(f"{prefix.get(key, section)}.{key}: unknown key; valid keys: {valid}")
    values = {}
    for key, value in data.items():
        f, tp = fields[key]
        where = f"{prefix.get(key, section)}.{key}"
        value = coerce(value, tp, where)
        check_range(value, f, where)  # in the user's unit (degrees for an angle)
        values[key] = to_radians(value) if f.metadata.get("unit") in ANGLE_UNITS else value
    try:
        return cls(**values)
    except ParameterError as exc:
        raise ParameterError(f"{section}: {exc}") from None


def describe_params(cls: type) -> list[tuple[str, str, str, str]]:
    """(name, default, unit, doc) for each field of a parameter dataclass."""
    rows = []
    for name, (f, _tp) in param_fields(cls).items():
        default = f.default if f.default is not dataclasses.MISSING else "(required)"
        if f.metadata.get("unit") in ANGLE_UNITS and default != "(required)":
            default = to_degrees(default)
        rows.append((name, repr(default), f.metadata.get("unit", ""), f.metadata.get("doc", "")))
    return rows
