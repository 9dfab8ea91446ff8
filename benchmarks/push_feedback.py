"""How much each feedback scheme helps against pushes, on the ``pybullet`` plant.

For each feedback scheme of the ``zmp-stepping`` COM stage (``reference``, ``blend``,
``admittance``, ``measured``) and each situation (standing still; walking 0.4 m forward,
pushed in the middle of a single support), the robot is pushed on the trunk with impulses
of growing magnitude (spread over 0.1 s) until it falls; the table gives the largest
impulse survived (no fall until the end of the run) per scheme and situation. A scheme
that falls without any push scores 0 and is marked ``falls unpushed``.

Usage::

    python benchmarks/push_feedback.py                   # lateral pushes (+y), a few minutes
    python benchmarks/push_feedback.py --direction x     # forward pushes
    python benchmarks/push_feedback.py --schemes blend reference --impulses 0.5 1 2

A run that raises is a row with its error, never a crash of the benchmark.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass

from controllers.com.reference import FEEDBACK_SCHEMES
from workbench.config import load_config
from workbench.loop import simulate
from workbench.metrics import summarize

PUSH_DURATION = 0.1  # [s]
FEEDBACK_ORDER = ("reference", "blend", "admittance", "measured")


@dataclass(frozen=True)
class Situation:
    """A scenario to push: its goal, length and push time."""

    name: str
    goal: str  # TOML inline table of the single goal
    duration: float  # [s]
    push_time: float  # [s]


SITUATIONS = (
    Situation("standing", "{t=0,x=0,y=0,yaw=0}", 3.0, 1.0),
    # the second step's single support runs from about 1.05 s to 1.6 s
    Situation("walking", "{t=0,x=0.4,y=0,yaw=0}", 4.0, 1.3),
)


def run_once(scheme: str, situation: Situation, impulse: tuple[float, float]) -> dict:
    """One pushed run; returns fell / reason / zmp RMS, or the error it raised."""
    overrides = [
        "plant.kind=pybullet",
        f"locomotion.feedback={scheme}",
        f"scenario.duration={situation.duration}",
        f"scenario.goals=[{situation.goal}]",
    ]
    if impulse != (0.0, 0.0):
        overrides.append(
            f"scenario.pushes=[{{t={situation.push_time},impulse=[{impulse[0]},{impulse[1]}],"
            f"duration={PUSH_DURATION}}}]"
        )
    try:
        config = load_config(None, overrides)
        summary = summarize(simulate(config), config)
    except Exception as exc:  # noqa: BLE001 - a failing run is a row, not a crash
        return {"fell": True, "reason": f"error: {type(exc).__name__}: {exc}", "zmp_rms": math.nan}
    return {
        "fell": summary["fell"],
        "reason": summary["fall_reason"],
        "zmp_rms": summary["zmp_tracking_rms_m"],
    }


def largest_survived(
    scheme: str, situation: Situation, impulses: list[float], direction: str
) -> tuple[float, str, list[str]]:
    """Push with growing impulses until a fall; the largest impulse survived and a log."""
    log = []
    base = run_once(scheme, situation, (0.0, 0.0))
    log.append(f"    unpushed: fell={base['fell']} {base['reason']} zmp_rms={base['zmp_rms']:.4f} m")
    if base["fell"]:
        return 0.0, f"falls unpushed ({base['reason']})", log
    best, first_fall = 0.0, ""
    for magnitude in impulses:
        impulse = (magnitude, 0.0) if direction == "x" else (0.0, magnitude)
        out = run_once(scheme, situation, impulse)
        log.append(f"    {magnitude:5.2f} N s: fell={out['fell']} {out['reason']}")
        if out["fell"]:
            first_fall = f"falls at {magnitude:g} N s ({out['reason']})"
            break
        best = magnitude
    return best, first_fall or "survived all", log


def main() -> None:
    parser = argparse.ArgumentParser(description="Largest push survived per feedback scheme (pybullet).")
    parser.add_argument("--schemes", nargs="+", default=list(FEEDBACK_ORDER), choices=FEEDBACK_SCHEMES)
    parser.add_argument("--impulses", nargs="+", type=float, default=[0.5, 1.0, 1.5, 2.0, 3.0],
                        help="push magnitudes tried in order [N s]")  # fmt: skip
    parser.add_argument("--direction", choices=("x", "y"), default="y", help="push along world x or y")
    parser.add_argument("--situations", nargs="+", default=[s.name for s in SITUATIONS],
                        choices=[s.name for s in SITUATIONS])  # fmt: skip
    parser.add_argument("--verbose", action="store_true", help="print every run")
    args = parser.parse_args()
    situations = [s for s in SITUATIONS if s.name in args.situations]
    t0 = time.perf_counter()
    rows = []
    for scheme in args.schemes:
        for situation in situations:
            best, note, log = largest_survived(scheme, situation, sorted(args.impulses), args.direction)
            rows.append((scheme, situation.name, best, note))
            print(f"{scheme:10s} {situation.name:9s} largest survived {best:5.2f} N s  ({note})", flush=True)
            if args.verbose:
                print("\n".join(log), flush=True)
    print()
    stack = "pybullet + mighty + rail-zmp + placo"
    print(f"Largest {args.direction}-push survived [N s] over {PUSH_DURATION} s, {stack}")
    header = "| scheme | " + " | ".join(s.name for s in situations) + " |"
    print(header)
    print("|" + "---|" * (len(situations) + 1))
    for scheme in args.schemes:
        cells = [f"{best:g}" + ("" if "falls at" in note or note == "survived all" else f" ({note})")
                 for sch, _, best, note in rows if sch == scheme]  # fmt: skip
        print(f"| {scheme} | " + " | ".join(cells) + " |")
    print(f"\n{len(rows)} scheme x situation searches in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
