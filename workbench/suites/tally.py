"""Counts per stack and plant over result rows (for the bench summary and the report)."""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from workbench.suites.worker import FAILED_OUTCOMES


@dataclass(frozen=True)
class Tally:
    """Outcomes of the runs of one stack on one plant."""

    stack: str
    plant: str
    runs: int
    successes: int
    fell: int
    stalled: int
    failed: int  # error, invalid, timeout, diverged
    median_wall_s: float | None
    cp_error_max_m: float | None = None  # the largest capture-point error at touchdown

    @property
    def success_rate(self) -> float:
        """Fraction of runs that succeeded (suite's criterion)."""
        return self.successes / self.runs if self.runs else 0.0


def tally(rows: Iterable[Mapping[str, Any]]) -> list[Tally]:
    """One :class:`Tally` per (stack, plant), in first-seen order."""
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["stack"], row["plant"]), []).append(row)
    out = []
    for (stack, plant), group in groups.items():
        walls = [r["wall_time_s"] for r in group if isinstance(r.get("wall_time_s"), (int, float))]
        cps = [
            r["touchdown_cp_error_max_m"]
            for r in group
            if isinstance(r.get("touchdown_cp_error_max_m"), (int, float))
            and math.isfinite(r["touchdown_cp_error_max_m"])
        ]
        out.append(
            Tally(
                stack=stack,
                plant=plant,
                runs=len(group),
                successes=sum(bool(r["success"]) for r in group),
                fell=sum(r["outcome"] == "fell" for r in group),
                stalled=sum(r["outcome"] == "stalled" for r in group),
                failed=sum(r["outcome"] in FAILED_OUTCOMES for r in group),
                median_wall_s=statistics.median(walls) if walls else None,
                cp_error_max_m=max(cps) if cps else None,
            )
        )
    return out
