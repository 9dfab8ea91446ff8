"""Scenarios: a goal schedule, a duration and optional pushes."""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from controllers.types import Pose2
from workbench.errors import ConfigError


@dataclass(frozen=True)
class Goal:
    """Goal body configuration from time ``t`` on."""

    t: float  # [s]
    pose: Pose2  # [m, m, rad]


@dataclass(frozen=True)
class Push:
    """An impulse on the trunk (the COM on reduced models)."""

    t: float  # [s] start
    impulse: tuple[float, float]  # [N s] horizontal, world frame
    duration: float = 0.1  # [s] over which force-based plants spread it


@dataclass(frozen=True)
class Scenario:
    """What the robot is asked to do, and what disturbs it."""

    name: str
    duration: float  # [s]
    goals: tuple[Goal, ...]
    pushes: tuple[Push, ...] = ()
    description: str = ""
    stop_when_settled: float = 0.0  # [s] end once stood still at the last goal this long; 0: never
    stall_time: float = (
        3.0  # [s] end as stalled after this long without a touchdown away from the goal; 0: never
    )

    def __post_init__(self) -> None:
        object.__setattr__(self, "_times", [g.t for g in self.goals])

    def goal_at(self, t: float) -> Pose2 | None:
        """Goal in force at time ``t``; None before the first one (stand still)."""
        i = bisect.bisect_right(self._times, t) - 1
        return self.goals[i].pose if i >= 0 else None

    @property
    def last_event_time(self) -> float:
        """When the last goal change or push is over [s]."""
        ends = [self.goals[-1].t] + [p.t + p.duration for p in self.pushes]
        return max(ends)

    @property
    def last_goal(self) -> Goal:
        """The final goal of the schedule."""
        return self.goals[-1]


SCENARIO_KEYS = ("name", "description", "duration", "goals", "pushes", "stop_when_settled", "stall_time")
GOAL_KEYS = ("t", "x", "y", "yaw")
PUSH_KEYS = ("t", "impulse", "duration")


def _number(value: Any, where: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where} = {value!r}: expected a number")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{where} = {value!r}: must be finite (no NaN or infinity)")
    if positive and value <= 0.0:
        raise ConfigError(f"{where} = {value!r}: must be > 0")
    if nonnegative and value < 0.0:
        raise ConfigError(f"{where} = {value!r}: must be >= 0")
    return value


def _table(value: Any, where: str, keys: tuple[str, ...]) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where} = {value!r}: expected a table {{{', '.join(keys)}}}")
    for key in value:
        if key not in keys:
            raise ConfigError(f"{where}.{key}: unknown key; valid keys: {', '.join(keys)}")
    return value


def parse_scenario(data: Mapping[str, Any]) -> Scenario:
    """Build a :class:`Scenario` from a ``[scenario]`` table (yaw in degrees).

    Raises:
        ConfigError: a missing, unknown or invalid item, named in the message.
    """
    _table(data, "scenario", SCENARIO_KEYS)
    name = data.get("name", "scenario")
    if not isinstance(name, str):
        raise ConfigError(f"scenario.name = {name!r}: expected a string")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"scenario.description = {description!r}: expected a string")
    if "duration" not in data:
        raise ConfigError("scenario.duration: missing (the simulated time [s])")
    duration = _number(data["duration"], "scenario.duration", positive=True)
    if "goals" not in data:
        raise ConfigError("scenario.goals: missing (a list of {t, x, y, yaw} tables)")
    raw_goals = data["goals"]
    if not isinstance(raw_goals, list) or not raw_goals:
        raise ConfigError(f"scenario.goals = {raw_goals!r}: expected a non-empty list of {{t, x, y, yaw}}")
    goals = []
    for i, g in enumerate(raw_goals):
        where = f"scenario.goals[{i}]"
        g = _table(g, where, GOAL_KEYS)
        for key in ("t", "x", "y"):
            if key not in g:
                raise ConfigError(f"{where}.{key}: missing")
        t = _number(g["t"], f"{where}.t", nonnegative=True)
        x = _number(g["x"], f"{where}.x")
        y = _number(g["y"], f"{where}.y")
        yaw = _number(g.get("yaw", 0.0), f"{where}.yaw")
        if goals and t <= goals[-1].t:
            raise ConfigError(f"{where}.t = {t!r}: goal times must increase (previous {goals[-1].t!r})")
        goals.append(Goal(t, Pose2(x, y, math.radians(yaw))))
    raw_pushes = data.get("pushes", [])
    if not isinstance(raw_pushes, list):
        raise ConfigError(f"scenario.pushes = {raw_pushes!r}: expected a list of {{t, impulse, duration}}")
    pushes = []
    for i, p in enumerate(raw_pushes):
        where = f"scenario.pushes[{i}]"
        p = _table(p, where, PUSH_KEYS)
        for key in ("t", "impulse"):
            if key not in p:
                raise ConfigError(f"{where}.{key}: missing")
        t = _number(p["t"], f"{where}.t", nonnegative=True)
        impulse = p["impulse"]
        if not isinstance(impulse, list) or len(impulse) != 2:
            raise ConfigError(f"{where}.impulse = {impulse!r}: expected [x, y] in N s")
        jx = _number(impulse[0], f"{where}.impulse[0]")
        jy = _number(impulse[1], f"{where}.impulse[1]")
        push_duration = _number(p.get("duration", 0.1), f"{where}.duration", positive=True)
        pushes.append(Push(t, (jx, jy), push_duration))
    pushes.sort(key=lambda p: p.t)
    settle = _number(data.get("stop_when_settled", 0.0), "scenario.stop_when_settled", nonnegative=True)
    stall = _number(data.get("stall_time", 3.0), "scenario.stall_time", nonnegative=True)
    return Scenario(name, duration, tuple(goals), tuple(pushes), description, settle, stall)


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The ``[scenario]`` table that :func:`parse_scenario` reads back (yaw in degrees)."""
    return {
        "name": scenario.name,
        "description": scenario.description,
        "duration": scenario.duration,
        "goals": [
            {"t": g.t, "x": g.pose.x, "y": g.pose.y, "yaw": math.degrees(g.pose.yaw)} for g in scenario.goals
        ],
        "pushes": [{"t": p.t, "impulse": list(p.impulse), "duration": p.duration} for p in scenario.pushes],
        "stop_when_settled": scenario.stop_when_settled,
        "stall_time": scenario.stall_time,
    }
