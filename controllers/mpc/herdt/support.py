"""What holds the ZMP at each sample of Herdt et al.'s MPC, and the footsteps it previews.

A :class:`SupportPlan` says, per sample, which sole (a known pose, or a footstep variable)
holds the ZMP, with which share in a transfer between two soles, or the hull of both soles;
its :attr:`~SupportPlan.pattern` (the structure without the poses) keys what
:mod:`~controllers.mpc.herdt.terms` caches. :class:`StepPreview` is one previewed footstep.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

from controllers.types import Foot, Pose2

Polygon = tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class FootRef:
    """A sole in the QP: a known pose, or previewed footstep ``index`` (position unknown)."""

    yaw: float  # [rad], fixed before the QP
    pose: Pose2 | None = None  # known pose, or None for a decision variable
    index: int = 0  # footstep number (1 = the current swing's landing) when unknown


@dataclass(frozen=True)
class SampleSupport:
    """What holds the ZMP at one sample: one sole, the hull of two known soles, or a transfer.

    A *transfer* sample (``previous`` set, ``double_support = "transfer"``) lies inside a
    previewed double support: the ZMP is held by the sole interpolated between ``previous``
    (share ``1 - share``) and ``foot`` (share ``share``), the set of the points
    ``(1 - s) (p_prev + R_prev u) + s (p_foot + R_foot u)`` for ``u`` in the shrunk sole, a
    subset of the hull of both soles that is linear in both positions; its centre is the ZMP
    reference (module docstring).
    """

    foot: FootRef  # the sole (or, with a hull, the sole whose centre the ZMP is drawn to)
    hull: Polygon | None = None  # world polygon, CCW, when both known
    centre: tuple[float, float] | None = None  # ZMP reference override (standing: mid-soles)
    previous: FootRef | None = None  # a transfer: the sole the ZMP leaves
    share: float = 1.0  # [-] a transfer: how far it has moved from ``previous`` to ``foot``


@dataclass(frozen=True, eq=False)
class SupportPlan:
    """What holds the ZMP at each of the N samples, one tuple entry per sample.

    The same description as one :class:`SampleSupport` per sample (:meth:`samples`,
    :meth:`from_samples`), in the form the build uses: sample ``j`` is held by sole
    ``feet[foot[j]]``; a transfer leaves ``feet[previous[j]]`` (-1: no transfer) with
    ``share[j]`` (1 without a transfer); ``hull[j]`` indexes ``hulls`` (-1: no hull);
    ``centre[j]``, when not None, overrides the ZMP reference. ``variables`` (the footstep
    numbers of the unknown soles that hold a sample, in order: the QP's footsteps),
    ``columns`` (each sole's variable column, -1 for a known or unused one) and ``pattern``
    (what the cached pattern terms depend on) follow.
    """

    feet: tuple[FootRef, ...]
    foot: tuple[int, ...]
    previous: tuple[int, ...]
    share: tuple[float, ...]
    hull: tuple[int, ...]
    hulls: tuple[Polygon, ...]
    centre: tuple[tuple[float, float] | None, ...]
    variables: tuple[int, ...] = field(init=False)
    columns: tuple[int, ...] = field(init=False)
    pattern: SupportPattern = field(init=False)

    def __post_init__(self) -> None:
        numbers = tuple(-1 if f.pose is not None else f.index for f in self.feet)
        variables, columns = _plan_columns(self.foot, self.previous, numbers)
        object.__setattr__(self, "variables", variables)
        object.__setattr__(self, "columns", columns)
        object.__setattr__(self, "pattern", SupportPattern(self))

    @classmethod
    def from_samples(cls, supports: Sequence[SampleSupport]) -> SupportPlan:
        """The plan of one :class:`SampleSupport` per sample."""
        feet: dict[FootRef, int] = {}
        hulls: dict[Polygon, int] = {}
        foot, previous, share, hull = [], [], [], []
        for s in supports:
            foot.append(feet.setdefault(s.foot, len(feet)))
            transfer = s.previous is not None
            previous.append(feet.setdefault(s.previous, len(feet)) if transfer else -1)
            share.append(float(s.share) if transfer else 1.0)
            hull.append(hulls.setdefault(s.hull, len(hulls)) if s.hull is not None else -1)
        centre = tuple(
            None if s.centre is None else (float(s.centre[0]), float(s.centre[1])) for s in supports
        )
        return cls(tuple(feet), tuple(foot), tuple(previous), tuple(share), tuple(hull), tuple(hulls), centre)

    def samples(self) -> tuple[SampleSupport, ...]:
        """One :class:`SampleSupport` per sample."""
        feet = self.feet
        return tuple(
            SampleSupport(
                feet[foot],
                hull=self.hulls[hull] if hull >= 0 else None,
                centre=centre,
                previous=feet[previous] if previous >= 0 else None,
                share=share if previous >= 0 else 1.0,
            )
            for foot, previous, share, hull, centre in zip(
                self.foot, self.previous, self.share, self.hull, self.centre, strict=True
            )
        )


@lru_cache(maxsize=4096)
def _plan_columns(
    foot: tuple[int, ...], previous: tuple[int, ...], numbers: tuple[int, ...]
) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """A plan's ``variables`` and ``columns`` from its soles' footstep numbers (-1: known) (cached)."""
    used = set(foot) | set(previous)
    variables = tuple(sorted({numbers[i] for i in used if i >= 0 and numbers[i] >= 0}))
    col = {number: i for i, number in enumerate(variables)}
    return variables, tuple(col.get(number, -1) if number >= 0 else -1 for number in numbers)


class SupportPattern:
    """The support pattern of a plan, hashable: equal patterns have equal pattern terms.

    It refers to its plan weakly: a plan holds its pattern, and a strong reference back
    would make every plan a reference cycle, garbage only the cyclic collector frees.
    """

    __slots__ = ("_hash", "_plan", "key")

    def __init__(self, plan: SupportPlan) -> None:
        self._plan = weakref.ref(plan)
        centre = plan.centre
        centred = ()  # the samples whose reference is overridden
        if centre.count(None) != len(centre):
            centred = tuple(j for j, c in enumerate(centre) if c is not None)
        self.key = (
            plan.columns,
            plan.foot,
            plan.previous,
            plan.share,
            plan.hull,
            tuple(map(len, plan.hulls)),
            centred,
        )
        self._hash = hash(self.key)

    @property
    def plan(self) -> SupportPlan:
        """The plan this pattern was made from (what its terms are computed from, while it lives)."""
        plan = self._plan()
        if plan is None:
            raise ReferenceError("the plan of this support pattern no longer exists")
        return plan

    def __hash__(self) -> int:
        return self._hash

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SupportPattern) and self.key == other.key


@dataclass(frozen=True)
class StepPreview:
    """A previewed footstep: its number, landing foot, yaw and the foot it is relative to."""

    index: int
    foot: Foot
    yaw: float
    known: Pose2 | None  # frozen landing pose, or None for a decision variable
