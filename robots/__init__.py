"""Robot descriptions: parameters the controllers and plants share, and model files.

``ROBOTS`` holds the bundled *mighty* and, when the optional ``example-robot-data`` package
is installed (``pip install -e ".[robots]"``), the Unitree G1 (``g1``); otherwise ``g1`` is
listed in ``UNAVAILABLE_ROBOTS`` with the install hint, which :func:`get_robot` reports.
"""

from __future__ import annotations

from robots.description import GRAVITY, RobotDescription, RobotError, Sole
from robots.mighty import MIGHTY

ROBOTS: dict[str, RobotDescription] = {MIGHTY.name: MIGHTY}
# known robots whose optional model package is missing: name -> reason with the install hint
UNAVAILABLE_ROBOTS: dict[str, str] = {}


def _register_optional() -> None:
    from robots.g1 import load_g1

    for name, load in (("g1", load_g1),):
        try:
            robot = load()
        except RobotError as exc:
            UNAVAILABLE_ROBOTS[name] = str(exc)
        except OSError as exc:  # e.g. a read-only cache folder
            UNAVAILABLE_ROBOTS[name] = f"robot {name!r}: cannot write its derived URDF: {exc}"
        else:
            ROBOTS[robot.name] = robot


_register_optional()


def get_robot(name: str) -> RobotDescription:
    """Return the bundled robot called ``name``.

    Raises:
        RobotError: unknown name (the message lists the bundled robots), or a known robot
            whose model package is missing (the message names the install command).
    """
    try:
        return ROBOTS[name]
    except KeyError:
        pass
    if name in UNAVAILABLE_ROBOTS:
        raise RobotError(f"robot {name!r} is unavailable: {UNAVAILABLE_ROBOTS[name]}")
    valid = ", ".join(sorted(ROBOTS))
    raise RobotError(f"unknown robot {name!r}; valid: {valid}") from None


__all__ = ["GRAVITY", "ROBOTS", "UNAVAILABLE_ROBOTS", "RobotDescription", "RobotError", "Sole", "get_robot"]
