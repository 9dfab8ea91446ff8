"""Robot descriptions: parameters the controllers and plants share, and model files."""

from __future__ import annotations

from robots.description import GRAVITY, RobotDescription, RobotError, Sole
from robots.mighty import MIGHTY

ROBOTS: dict[str, RobotDescription] = {MIGHTY.name: MIGHTY}


def get_robot(name: str) -> RobotDescription:
    """Return the bundled robot called ``name``.

    Raises:
        RobotError: unknown name; the message lists the bundled robots.
    """
    try:
        return ROBOTS[name]
    except KeyError:
        valid = ", ".join(sorted(ROBOTS))
        raise RobotError(f"unknown robot {name!r}; valid: {valid}") from None


__all__ = ["GRAVITY", "ROBOTS", "RobotDescription", "RobotError", "Sole", "get_robot"]
