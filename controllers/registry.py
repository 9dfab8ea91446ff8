"""Registries of named implementations, so that a configuration file can swap them."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

from controllers.params import ControllerError

T = TypeVar("T")


class UnknownKindError(ControllerError, KeyError):
    """A name that no implementation is registered under."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class Registry(Generic[T]):
    """Maps kebab-case names to implementations of one stage kind."""

    def __init__(self, category: str) -> None:
        self.category = category
        self._entries: dict[str, T] = {}
        self._unavailable: dict[str, str] = {}

    def register(self, name: str) -> Callable[[T], T]:
        """Class decorator registering an implementation under ``name``."""

        def decorator(obj: T) -> T:
            self.add(name, obj)
            return obj

        return decorator

    def add(self, name: str, obj: T) -> None:
        """Register ``obj`` under ``name``."""
        if name in self._entries:
            raise ControllerError(f"{self.category} {name!r} registered twice")
        self._entries[name] = obj
        self._unavailable.pop(name, None)

    def add_unavailable(self, name: str, reason: str) -> None:
        """Record a known implementation whose optional dependency is missing."""
        if name not in self._entries:
            self._unavailable[name] = reason

    def get(self, name: str) -> T:
        """Return the implementation named ``name``.

        Raises:
            UnknownKindError: the message lists the registered names.
        """
        try:
            return self._entries[name]
        except KeyError:
            pass
        if name in self._unavailable:
            raise UnknownKindError(f"{self.category} {name!r} is unavailable: {self._unavailable[name]}")
        raise UnknownKindError(
            f"unknown {self.category} {name!r}; valid: {', '.join(self.names()) or '(none)'}"
        )

    def names(self) -> list[str]:
        """Registered names, in registration order."""
        return list(self._entries)

    def unavailable(self) -> dict[str, str]:
        """Known names whose dependency is missing, with the reason."""
        return dict(self._unavailable)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)


# The registries of the library; implementation modules add themselves on import.
FOOTSTEP_STAGES: Registry = Registry("footstep stage")
COM_STAGES: Registry = Registry("COM stage")
LOCOMOTION_STAGES: Registry = Registry("locomotion stage")
IK_STAGES: Registry = Registry("IK stage")
STABILIZERS: Registry = Registry("stabilizer")
