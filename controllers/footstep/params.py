"""The parameters of the ``virtual-rail`` footstep stage (:mod:`controllers.footstep.virtual_rail`).

In a module of their own: the stage's module may be compiled (``workbench compile``), and the
configuration reads these fields' annotated types, which a compiled dataclass does not keep.
"""

from __future__ import annotations

from dataclasses import dataclass

from controllers.params import param


@dataclass(frozen=True)
class VirtualRailParams:
    """Parameters of the virtual-rail footstep stage."""

    rail_half_width: float | None = param(
        None, "m", "half stance width w of the rails (3)-(6); default: the robot's", gt=0.0
    )
    region: tuple[tuple[float, float], ...] | None = param(
        None,
        "m",
        "allowable positions of the left foot in the right foot's frame, a convex polygon "
        "[[x, y], ...] counter-clockwise (mirrored for the right foot); default: the robot's",
    )
    region_yaw: tuple[float, float] | None = param(
        None,
        "deg",
        "allowable yaw [min, max] of the left foot relative to the right foot "
        "(mirrored for the right foot); default: the robot's",
    )
    goal_tolerance: float = param(
        0.002, "m", "a foot this close to its rail end (and within goal_tolerance_yaw) has arrived", gt=0.0
    )
    goal_tolerance_yaw: float = param(1.0, "deg", "yaw tolerance of arrival", gt=0.0)
    samples: int = param(48, "-", "rail samples tested at once in the search for the largest s", ge=2)
    refine: int = param(8, "-", "bisection steps refining s after the sampled search", ge=0)
    stance_deadband: float = param(
        0.001, "m", "a foot on the ground re-anchors the rails after moving this far", ge=0.0
    )
    stance_deadband_yaw: float = param(0.5, "deg", "yaw dead band of re-anchoring", ge=0.0)
    time_aware: bool = param(
        False, "-", "shrink the region to the targets the capture point can still reach by touchdown"
    )
    reach_margin: float = param(
        0.005, "m", "time-aware region: the ZMP is assumed this far inside the support sole", ge=0.0
    )
    swing_max_acceleration: float = param(
        10.0,
        "m/s^2",
        "time-aware region: the swing foot's acceleration bound per horizontal axis",
        gt=0.0,
    )
    swing_max_yaw_acceleration: float = param(
        1500.0, "deg/s^2", "time-aware region: the swing foot's yaw-acceleration bound", gt=0.0
    )
    freeze_time: float = param(
        0.0,
        "s",
        "the swing target stops moving this long before touchdown (0: re-evaluated to the end)",
        ge=0.0,
    )
    capture_step: bool = param(
        False,
        "-",
        "standing, step when the capture point leaves the soles' hull (a push), to where it goes",
    )
    capture_step_time: float = param(0.35, "s", "a capture step's time from its start to touchdown", gt=0.0)
    capture_margin: float = param(
        0.01,
        "m",
        "a capture step is due once the capture point leaves both soles' hull shrunk by this",
        ge=0.0,
    )
