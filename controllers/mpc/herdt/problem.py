"""The QP of one solve of Herdt et al.'s MPC: supports, footsteps, the conditioned variables, the
velocity term, and how it is built in real time.

The problem (``controllers.mpc.herdt`` and ``docs/design/herdt-mpc.md`` give the model):
variables ``y = [E_x, F_x, E_y, F_y]``, the COM-ZMP offsets ``e_j = xdd_j / zeta^2`` at the
N samples and the ``m`` footstep positions per axis; jerks ``U = T E + t xdd_0``
(:func:`offset_map`). Per axis, with ``W = diag(w)``, ``w_j = d_j / T_s``::

    Z = Zu E + Zs c + o                 ZMP (the CoP: ``o`` the legs' offset)
    V = Vu E + Vs c (- past term)       tracked velocity: instantaneous, or the mean over the
                                        window before each sample (:func:`mean_velocity_map`)
    r = S F + r0                        ZMP reference: ``S`` (N, m) the share of each footstep
                                        variable in the sole holding a sample, ``r0`` the rest
    cost  alpha/2 |V - v_ref|_W^2 + beta/2 |Z - r|_W^2 + gamma/2 |U|_W^2

so that the Hessian's blocks are the same for x and y::

    H_EE = alpha Vu' W Vu + beta Zu' W Zu + gamma T' W T,  H_EF = -beta Zu' W S,
    H_FF = beta S' W S

and the objective is scaled so that ``max diag P = OBJECTIVE_SCALE``. A ZMP constraint row
``n' z <= b`` of sample ``j`` (a sole normal rotated by its yaw, a hull edge, or a transfer
row) is ``[n_x K_j, n_y K_j] y <= b - n' (Zs_j c + o)`` with ``K_j = [Zu_j, -S'_j]``
(``S'`` the shares in the constraint: zero for a hull sample, whose soles are both known);
the terminal capture point uses ``K = [Cu, -S'_N]`` with the last sample's rows. Footstep
``i`` inside the region relative to the previous foot: ``A R(yaw_prev) (p_i - p_prev) <= b``
with the region's rows mirrored for a right foot.

Build (what a real-time implementation computes once, and what per solve):

- *grid terms* (:func:`_grid_terms`, cached on the intervals, ``zeta``, the sampling period,
  the weights and the velocity window; the grid differs from one cycle to the next only by
  its first interval, so the stage computes them for every first interval when it is built,
  :func:`prepare_grid`): ``T, t``, ``Zu, Zs``, ``Vu, Vs``, the capture-point rows, ``H_EE``
  and the inverse of its Cholesky factor, the map from the augmented state to the residuals
  and the maps from residuals to the gradient; with ``mean`` the window's interpolation
  between sample times and which samples' windows start before now;
- *pattern terms* (:func:`_pattern_terms`, cached on the grid terms and the support pattern
  of a :class:`SupportPlan`: which sole holds which sample with which share, which samples a
  hull or a transfer holds, which have a reference override): ``S``, ``S'``, the whole
  scaled ``P``, its scale and the inverse ``L^-1`` of its Cholesky factor (from ``H_EE``'s
  and the footstep block's Schur complement, :func:`_block_inverse_factor`: what the DAQP
  back-end works with), the gradient maps, the ZMP rows' layout and their rows ``K_j`` on
  the variables (twice, one copy per axis); the stage computes those of the solves at every
  sampling period of a step when it is built (:func:`prepare_pattern`), the others are
  computed at their first solve;
- per solve: the residuals ``[V0 - v_ref; Z0 - r; xdd_0]`` (one product with the augmented
  state, the past COM positions in the window, the reference ``r0``), the gradient ``q``,
  the sole normals rotated by the previewed yaws (one table row per sole, gathered for every
  single-sole sample; a transfer sample's rows one by one), ``G`` as the normals times
  ``[K_j, K_j]``, the right-hand side ``h`` and the footstep-region rows.

The pre-optimisation build (one loop over the samples, everything rebuilt per solve) is
kept as ``tests/controllers/mpc/reference_qp.py``; the tests pin this one against it.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from controllers.geometry import halfplanes
from controllers.mpc.prediction import prediction
from controllers.types import Foot, Pose2
from robots import Sole

Polygon = tuple[tuple[float, float], ...]

# ---------------------------------------------------------------------------------------
# The QP of one solve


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
    pattern: _Pattern = field(init=False)

    def __post_init__(self) -> None:
        numbers = tuple(-1 if f.pose is not None else f.index for f in self.feet)
        variables, columns = _plan_columns(self.foot, self.previous, numbers)
        object.__setattr__(self, "variables", variables)
        object.__setattr__(self, "columns", columns)
        object.__setattr__(self, "pattern", _Pattern(self))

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


class _Pattern:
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
        return isinstance(other, _Pattern) and self.key == other.key


@dataclass(frozen=True)
class StepPreview:
    """A previewed footstep: its number, landing foot, yaw and the foot it is relative to."""

    index: int
    foot: Foot
    yaw: float
    known: Pose2 | None  # frozen landing pose, or None for a decision variable


@dataclass
class HerdtQp:
    """The matrices of one solve and what is needed to read and check its solution.

    The solver's variables ``y = [E_x, F_x, E_y, F_y]`` are the COM-ZMP offsets
    ``e_j = xdd_j / zeta^2`` at the samples and the footstep positions, all in metres
    (module docstring, "Conditioning"); the jerks are ``U = T_e E + t`` per axis.
    ``P_key`` stands for ``P``'s contents (equal keys, equal ``P``): a back-end may keep
    what it derives from ``P`` under it.
    """

    P: np.ndarray
    q: np.ndarray
    G: np.ndarray
    h: np.ndarray
    intervals: tuple[float, ...]  # [s]
    c_x: tuple[float, float, float]
    c_y: tuple[float, float, float]
    plan: SupportPlan
    steps: tuple[StepPreview, ...]  # previewed footsteps in order (known ones included)
    variables: tuple[int, ...]  # footstep numbers that are decision variables, in order
    support_pose: Pose2 | None  # stance foot the first footstep is relative to
    v_ref: np.ndarray  # (N, 2) [m/s], the tracked reference (the window mean with 'mean')
    zeta: float
    x0: np.ndarray | None = None  # warm start
    v_preview: np.ndarray | None = None  # (N, 2) [m/s], the previewed reference over the intervals
    P_key: object = None
    P_factor: np.ndarray | None = None  # L^-1 with P = L L', when known

    @property
    def supports(self) -> tuple[SampleSupport, ...]:
        """What holds the ZMP at each sample, one :class:`SampleSupport` each."""
        return self.plan.samples()

    @property
    def n_jerk(self) -> int:
        """Number of samples N."""
        return len(self.intervals)

    def jerks(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Jerks along x and y [m/s^3] over the N intervals, from the solver variables ``x``."""
        u = self.jerk_array(x)
        return u[0], u[1]

    def jerk_array(self, x: np.ndarray) -> np.ndarray:
        """Jerks (2, N) [m/s^3] along x and y over the N intervals, from the solver variables ``x``."""
        n = self.n_jerk
        z2 = self.zeta * self.zeta
        e = np.asarray(x).reshape(2, -1)  # the offsets along x and y, then the footsteps
        u = np.empty((2, n))
        np.subtract(e[:, 1:n], e[:, : n - 1], out=u[:, 1:])
        u[0, 0] = e[0, 0] - self.c_x[2] / z2
        u[1, 0] = e[1, 0] - self.c_y[2] / z2
        u *= z2
        u /= _intervals_array(self.intervals)
        return u

    def variables_from(self, ux: np.ndarray, uy: np.ndarray, fx: np.ndarray, fy: np.ndarray) -> np.ndarray:
        """Solver variables of jerks ``ux, uy`` and footstep positions ``fx, fy`` (:meth:`jerks` inverted)."""
        return self.variables_from_array(np.array((ux, uy)), fx, fy)

    def variables_from_array(self, u: np.ndarray, fx: Sequence[float], fy: Sequence[float]) -> np.ndarray:
        """Solver variables of jerks ``u`` (2, N) and footstep positions ``fx, fy`` (:meth:`jerk_array`)."""
        z2 = self.zeta * self.zeta
        n, m = self.n_jerk, len(fx)
        y = np.empty((2, n + m))
        e = y[:, :n]
        np.multiply(u, _intervals_array(self.intervals), out=e)
        e.cumsum(axis=1, out=e)
        e /= z2
        e[0] += self.c_x[2] / z2
        e[1] += self.c_y[2] / z2
        y[0, n:] = fx
        y[1, n:] = fy
        return y.ravel()

    def shifted(self, x: np.ndarray, u0: Sequence[float]) -> np.ndarray:
        """The solver variables of a solution ``x`` on the same samples whose first jerks were ``u0`` (2,).

        The same jerks and footsteps from this problem's initial state and first interval:
        :meth:`variables_from_array` of ``x``'s jerks, as a shift of its offsets.
        """
        z2 = self.zeta * self.zeta
        n = len(self.intervals)
        half = len(x) // 2  # where the y axis starts
        d0 = self.intervals[0]
        y = x.copy()
        y[:n] += (self.c_x[2] + d0 * float(u0[0])) / z2 - x[0]
        y[half : half + n] += (self.c_y[2] + d0 * float(u0[1])) / z2 - x[half]
        return y

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[int, Pose2]]:
        """Jerks along x and y [m/s^3] and every previewed footstep pose by number."""
        u = self.jerk_array(x)
        return u[0], u[1], self.footsteps(x)

    def footsteps(self, x: np.ndarray) -> dict[int, Pose2]:
        """Every previewed footstep pose by number, from the solver variables ``x``."""
        n, m = self.n_jerk, len(self.variables)
        fx, fy = x[n : n + m].tolist(), x[2 * n + m :].tolist()
        poses = {}
        col = {index: i for i, index in enumerate(self.variables)}
        for step in self.steps:
            if step.known is not None:
                poses[step.index] = step.known
            elif step.index in col:
                i = col[step.index]
                poses[step.index] = Pose2(fx[i], fy[i], step.yaw)
        return poses

    def zmp(self, x: np.ndarray) -> np.ndarray:
        """ZMP at the samples, (N, 2) [m]."""
        pr = prediction(self.intervals, self.zeta)
        ux, uy, _ = self.unpack(x)
        return np.column_stack((pr.Pzs @ self.c_x + pr.Pzu @ ux, pr.Pzs @ self.c_y + pr.Pzu @ uy))


# ---------------------------------------------------------------------------------------
# What depends on the grid only (cached)


@lru_cache(maxsize=512)
def _intervals_array(intervals: tuple[float, ...]) -> np.ndarray:
    """The intervals as a read-only array (cached)."""
    d = np.array(intervals)
    d.flags.writeable = False
    return d


@lru_cache(maxsize=256)
def offset_map(intervals: tuple[float, ...], zeta: float) -> tuple[np.ndarray, np.ndarray]:
    """Jerks from COM-ZMP offsets: ``U = T E + t xdd_0`` per axis (cached on the grid).

    ``u_j = zeta^2 (e_j - e_{j-1}) / d_j`` with ``e_0 = xdd_0 / zeta^2`` the current offset.

    Returns:
        ``(T, t)``: the (N, N) lower-bidiagonal map and the (N,) column of ``xdd_0``.
    """
    d = np.asarray(intervals)
    z2 = zeta * zeta
    T = np.diag(z2 / d) - np.diag(z2 / d[1:], -1)
    t = np.zeros(len(d))
    t[0] = -1.0 / d[0]
    T.flags.writeable = False
    t.flags.writeable = False
    return T, t


@lru_cache(maxsize=512)
def _window_starts(
    intervals: tuple[float, ...], window: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where the window before each sample starts: ``(i, u, past, t_past)`` (cached).

    For a sample whose window starts after now, the start lies between the sample times
    ``times[i - 1]`` and ``times[i]`` (``times`` are 0 and the sample times) at fraction ``u``;
    ``past`` marks the others (the first ones: the starts grow with the sample times) and
    ``t_past`` [s] <= 0 are their starts.
    """
    times = np.concatenate(([0.0], np.cumsum(intervals)))
    t_back = times[1:] - window
    past = t_back <= 1e-9
    i = np.clip(np.searchsorted(times, t_back - 1e-9), 1, len(intervals))
    u = np.clip((t_back - times[i - 1]) / (times[i] - times[i - 1]), 0.0, 1.0)
    out = (i, u, past, t_back[past])
    for array in out:
        array.flags.writeable = False
    return out


def _interpolated(rows: np.ndarray, i: np.ndarray, u: np.ndarray, past: np.ndarray) -> np.ndarray:
    """``rows`` (N + 1, K) at the window starts: linear between sample times, zero before now."""
    out = (1.0 - u)[:, None] * rows[i - 1] + u[:, None] * rows[i]
    out[past] = 0.0
    return out


@dataclass(frozen=True, eq=False)
class _WindowTerms:
    """The grid part of the COM's mean velocity over a window before each sample (cached).

    ``V = A U + B c`` (per axis), except that the first ``len(t_past)`` samples, whose
    windows start before now, at ``t_past``, take the COM position there from the past:
    ``- x(t_past) / window`` more.
    """

    window: float
    A: np.ndarray  # (N, N)
    B: np.ndarray  # (N, 3)
    t_past: np.ndarray  # (K,) [s] <= 0, where the windows of the first K samples start


@lru_cache(maxsize=512)
def _window_terms(intervals: tuple[float, ...], zeta: float, window: float) -> _WindowTerms:
    """The window terms of ``intervals`` [s] and ``window`` [s] (cached; :func:`mean_velocity_map`)."""
    pr = prediction(intervals, zeta)
    i, u, past, t_past = _window_starts(intervals, window)
    # the COM position X(t_i) = rows[i] U + S[i] c at t = 0 and at the samples
    rows = np.vstack((np.zeros(len(intervals)), pr.Ppu))
    S = np.vstack(((1.0, 0.0, 0.0), pr.Pps))
    terms = _WindowTerms(
        window=window,
        A=(pr.Ppu - _interpolated(rows, i, u, past)) / window,
        B=(S[1:] - _interpolated(S, i, u, past)) / window,
        t_past=t_past,
    )
    terms.A.flags.writeable = False
    terms.B.flags.writeable = False
    return terms


@lru_cache(maxsize=512)
def _reference_window(intervals: tuple[float, ...], window: float) -> tuple[np.ndarray, np.ndarray]:
    """``(R, t_past)``: the previewed reference velocity to its own window mean, the past left
    out, (N, N), and where the first samples' windows start before now (cached)."""
    i, u, past, t_past = _window_starts(intervals, window)
    # the reference's displacement from now at t = 0 and at the samples: L (N + 1, N) on v_ref
    L = np.tril(np.ones((len(intervals) + 1, len(intervals))), -1) * np.asarray(intervals)
    R = (L[1:] - _interpolated(L, i, u, past)) / window
    R.flags.writeable = False
    return R, t_past


@dataclass(frozen=True, eq=False)
class _GridTerms:
    """Everything of the QP fixed by the grid, ``zeta``, the period, the weights, the window.

    Both axes at once, on the augmented states ``C`` (4, 2), one column ``(x, xd, xdd, o)``
    per axis with ``o`` the CoP offset: ``Zc @ C`` are the constant terms of the CoP at the
    samples and of the capture point at the last one (its last row, without the offset),
    ``Vs @ C`` the velocity's (less the past term with a window). The gradient's offset part
    per axis is ``QV (V0 - v_ref) + QZ (Z0 - r) + qj xdd_0`` (unscaled).
    """

    n: int
    w: np.ndarray  # (N,) sample weights d / T_s
    T: np.ndarray
    t: np.ndarray
    Zu: np.ndarray  # (N, N) ZMP on E
    Zc: np.ndarray  # (N + 1, 4) CoP and last capture point on the augmented state
    Vs: np.ndarray  # (N, 4) tracked velocity on the augmented state
    Cu: np.ndarray  # (N,) capture point at the last sample, on E
    H_EE: np.ndarray  # (N, N) unscaled
    QV: np.ndarray  # (N, N) alpha Vu' W
    QZ: np.ndarray  # (N, N) beta Zu' W
    qj: np.ndarray  # (N,) gamma T' W t
    beta: float
    window: _WindowTerms | None
    Q: np.ndarray  # (N, 2 N + 1) [QV, QZ, qj]
    Zu_c: np.ndarray  # (N + 1, N) [Zu; Cu]: the ZMP rows' and the capture point's on E
    residual_map: np.ndarray  # (2 N + 1, 4) [Vs; Zc without its last row; e3'], the residuals' part in C
    H_EE_diag_max: float  # the largest diagonal entry of H_EE
    H_EE_inverse_factor: np.ndarray | None  # L^-1 with H_EE = L L' (None: not positive definite)


@lru_cache(maxsize=512)
def _grid_terms(
    intervals: tuple[float, ...],
    zeta: float,
    sampling_period: float,
    weights: tuple[float, float, float],
    window: float | None,
) -> _GridTerms:
    """The grid terms (cached); ``window`` [s] for the mean velocity, None for the instantaneous one."""
    alpha, beta, gamma = weights
    pr = prediction(intervals, zeta)
    T, t = offset_map(intervals, zeta)
    w = np.asarray(intervals) / sampling_period
    e3 = np.array([0.0, 0.0, 1.0])
    # in the offsets E: U = T E + t xdd_0, so M U + M_s c becomes (M T) E + (M_s + (M t) e3') c
    Zu = pr.Pzu @ T
    Zs = pr.Pzs + np.outer(pr.Pzu @ t, e3)
    wt = None if window is None else _window_terms(intervals, zeta, window)
    if wt is None:
        Vu = pr.Pvu @ T
        Vs = pr.Pvs + np.outer(pr.Pvu @ t, e3)
    else:
        Vu = wt.A @ T
        Vs = wt.B + np.outer(wt.A @ t, e3)
    cu = pr.Ppu[-1] + pr.Pvu[-1] / zeta
    Cs = pr.Pps[-1] + pr.Pvs[-1] / zeta + float(cu @ t) * e3
    H_jerk = T.T @ (w[:, None] * T)
    n = len(intervals)
    offset = np.append(np.ones(n), 0.0)[:, None]  # the CoP offset enters the ZMP, not the capture point
    Zc = np.hstack((np.vstack((Zs, Cs)), offset))
    H_EE = alpha * Vu.T @ (w[:, None] * Vu) + beta * Zu.T @ (w[:, None] * Zu) + gamma * H_jerk
    QV, QZ, qj = alpha * Vu.T * w, beta * Zu.T * w, gamma * T.T @ (w * t)
    Cu = cu @ T
    Vs_c = np.hstack((Vs, np.zeros((n, 1))))  # the offset does not enter the velocity
    terms = _GridTerms(
        n=n, w=w, T=T, t=t, Zu=Zu, Zc=Zc, Vs=Vs_c, Cu=Cu, H_EE=H_EE,
        QV=QV, QZ=QZ, qj=qj, beta=beta, window=wt, Q=np.hstack((QV, QZ, qj[:, None])),
        Zu_c=np.vstack((Zu, Cu)), residual_map=np.vstack((Vs_c, Zc[:n], (0.0, 0.0, 1.0, 0.0))),
        H_EE_diag_max=float(np.max(np.diag(H_EE))),
        H_EE_inverse_factor=_inverse_factor(H_EE),
    )  # fmt: skip
    for name in ("w", "Zu", "Zc", "Vs", "Cu", "H_EE", "QV", "QZ", "qj", "Q", "Zu_c", "residual_map"):
        getattr(terms, name).flags.writeable = False
    return terms


def _inverse_factor(A: np.ndarray) -> np.ndarray | None:
    """``L^-1`` with ``A = L L'`` (Cholesky), or None when ``A`` is not positive definite."""
    try:
        return np.linalg.inv(np.linalg.cholesky(A))
    except np.linalg.LinAlgError:
        return None


def prepare_grid(
    intervals: tuple[float, ...],
    zeta: float,
    sampling_period: float,
    weights: tuple[float, float, float],
    velocity_window: float | None,
) -> None:
    """Compute and cache what a solve on this grid reads of it alone (:func:`build_qp`'s arguments)."""
    _grid_terms(intervals, zeta, sampling_period, weights, velocity_window)
    if velocity_window is not None:
        _reference_window(intervals, velocity_window)


def prepare_pattern(
    plan: SupportPlan,
    intervals: tuple[float, ...],
    zeta: float,
    sampling_period: float,
    weights: tuple[float, float, float],
    velocity_window: float | None,
    terminal_capture: bool,
) -> None:
    """Compute and cache what a solve on this grid reads of ``plan``'s support pattern (its
    structure only: any plan of the same pattern will do; :func:`build_qp`'s arguments)."""
    grid = _grid_terms(intervals, zeta, sampling_period, weights, velocity_window)
    _pattern_terms(grid, plan.pattern, terminal_capture)


OBJECTIVE_SCALE = 1.0
"""Largest diagonal entry of the solver's Hessian after the objective is scaled (module doc)."""


# ---------------------------------------------------------------------------------------
# What depends on the support pattern too (cached)


@dataclass(frozen=True, eq=False)
class _PatternTerms:
    """The QP's parts fixed by the grid terms and the support pattern (module docstring).

    ZMP rows: ``R`` rows, row ``i`` of sample ``rows_sample[i]`` (N: the terminal capture
    point), its normal and bound taken from row ``rows_source[i]`` of the per-solve table
    ``[sole rows of each foot (4 each); transfer rows (4 per transfer sample); hull rows]``,
    its variables' row ``K[i]``.
    """

    m: int
    P: np.ndarray  # (2 (N + m), 2 (N + m)) scaled
    Q: np.ndarray  # (N + m, 2 N + 1) scaled gradient map on [V0 - v_ref; Z0 - r; xdd_0]
    r_foot: np.ndarray  # (N, F) the ZMP reference from the soles' reference points
    centred: tuple[int, ...]  # the samples whose reference is overridden
    rows_sample: np.ndarray  # (R,) int
    rows_source: np.ndarray  # (R,) int
    # (2 N + 1 + R, 4) all that is read of ``C``: the grid's residual map, then the CoP (or
    # capture point) of each ZMP row's sample
    state_map: np.ndarray
    KK: np.ndarray  # (R, 2 (N + m)), [K, K]
    transfers: tuple[int, ...]  # the transfer samples in order
    inverse_factor: np.ndarray | None  # L^-1 with P = L L', None when P is not positive definite


@lru_cache(maxsize=2048)
def _pattern_terms(grid: _GridTerms, pattern: _Pattern, terminal: bool) -> _PatternTerms:
    """The pattern terms of ``pattern`` on ``grid`` (cached); ``terminal``: the capture-point rows."""
    plan = pattern.plan
    n = grid.n
    m = len(plan.variables)
    nf = len(plan.feet)
    half = n + m
    columns = plan.columns
    # per sample: each sole's share (the foot's, and the sole a transfer leaves), as the
    # reference (none when overridden) and as the constraints (none in a hull) see them
    r_foot = np.zeros((n, nf))
    S = np.zeros((n, m))
    S_con = np.zeros((n + 1, m))  # and the terminal row: the last sample's
    transfers = []
    for j, (foot, previous, share, hull, centre) in enumerate(
        zip(plan.foot, plan.previous, plan.share, plan.hull, plan.centre, strict=True)
    ):
        held = ((foot, share), (previous, 1.0 - share)) if previous >= 0 else ((foot, 1.0),)
        if previous >= 0 and hull < 0:
            transfers.append(j)
        for sole, amount in held:
            if centre is None:
                r_foot[j, sole] += amount
            column = columns[sole]
            if column >= 0:
                if centre is None:
                    S[j, column] += amount
                if hull < 0:
                    S_con[j, column] += amount
    S_con[n] = S_con[n - 1]
    # Hessian: the same blocks for x and y, then scaled
    w = grid.w
    H_EF = -grid.QZ @ S
    H_FF = grid.beta * S.T @ (w[:, None] * S)
    diag_max = max(grid.H_EE_diag_max, float(np.max(np.diag(H_FF)))) if m else grid.H_EE_diag_max
    scale = OBJECTIVE_SCALE / max(diag_max, 1e-300)
    block = np.empty((half, half))
    block[:n, :n] = grid.H_EE
    block[:n, n:] = H_EF
    block[n:, :n] = H_EF.T
    block[n:, n:] = H_FF
    block *= scale
    P = np.zeros((2 * half, 2 * half))
    P[:half, :half] = block
    P[half:, half:] = block
    Q = np.zeros((half, 2 * n + 1))
    Q[:n] = grid.Q
    Q[n:, n : 2 * n] = -grid.beta * (w[:, None] * S).T
    Q *= scale
    # ZMP rows: per sample, 4 sole rows (single or transfer) or the hull's rows, from the
    # table [sole rows of each foot; transfer rows; hull rows]
    hull_first = [4 * (nf + len(transfers))]
    for polygon in plan.hulls:
        hull_first.append(hull_first[-1] + len(polygon))
    rows_sample: list[int] = []
    rows_source: list[int] = []
    for j, (foot, hull) in enumerate(zip(plan.foot, plan.hull, strict=True)):
        if hull >= 0:
            first, count = hull_first[hull], len(plan.hulls[hull])
        elif j in transfers:
            first, count = 4 * (nf + transfers.index(j)), 4
        else:
            first, count = 4 * foot, 4
        rows_sample += [j] * count
        rows_source += range(first, first + count)
    if terminal:
        last = [source for j, source in zip(rows_sample, rows_source, strict=True) if j == n - 1]
        rows_sample += [n] * len(last)
        rows_source += last
    rows_sample_array = np.array(rows_sample, dtype=np.intp)
    KK = np.empty((len(rows_sample), 2 * half))
    KK[:, :n] = grid.Zu_c[rows_sample_array]
    np.negative(S_con[rows_sample_array], out=KK[:, n:half])
    KK[:, half:] = KK[:, :half]
    terms = _PatternTerms(
        m=m, P=P, Q=Q, r_foot=r_foot, centred=tuple(j for j, c in enumerate(plan.centre) if c is not None),
        rows_sample=rows_sample_array, rows_source=np.array(rows_source, dtype=np.intp),
        state_map=np.vstack((grid.residual_map, grid.Zc[rows_sample_array])), KK=KK,
        transfers=tuple(transfers),
        inverse_factor=_block_inverse_factor(grid, H_EF, H_FF, scale),
    )  # fmt: skip
    for array in (P, Q, r_foot, terms.rows_sample, terms.rows_source, terms.state_map, KK):
        array.flags.writeable = False
    return terms


def _block_inverse_factor(
    grid: _GridTerms, H_EF: np.ndarray, H_FF: np.ndarray, scale: float
) -> np.ndarray | None:
    """``L^-1`` with ``P = L L'`` for the pattern's ``P`` (block diagonal, one block per axis).

    From the grid's factor of ``H_EE`` and the Schur complement of the footstep block:
    ``L = [[L_E, 0], [C', L_S]]`` with ``C = L_E^-1 H_EF`` and ``L_S L_S' = H_FF - C' C``.
    None when a factor does not exist (``P`` not positive definite).
    """
    inverse_E = grid.H_EE_inverse_factor
    if inverse_E is None:
        return None
    n, m = H_EF.shape
    half = n + m
    block = np.zeros((half, half))
    block[:n, :n] = inverse_E
    if m:
        C = inverse_E @ H_EF
        inverse_S = _inverse_factor(H_FF - C.T @ C)
        if inverse_S is None:
            return None
        block[n:, n:] = inverse_S
        block[n:, :n] = -(inverse_S @ C.T) @ inverse_E
    block /= math.sqrt(scale)
    out = np.zeros((2 * half, 2 * half))
    out[:half, :half] = block
    out[half:, half:] = block
    out.flags.writeable = False
    return out


@lru_cache(maxsize=256)
def _halfplane_table(polygon: Polygon, margin: float) -> np.ndarray:
    """Rows ``(n_x, n_y, b - margin)`` of a CCW convex polygon, (K, 3) (cached)."""
    table = np.array(halfplanes(polygon))
    table[:, 2] -= margin
    table.flags.writeable = False
    return table


_SideRows = tuple[tuple[float, float, float], ...]


@lru_cache(maxsize=64)
def _halfplane_rows(polygon: Polygon) -> tuple[_SideRows, _SideRows]:
    """Rows ``(n_x, n_y, b)`` of a CCW convex polygon as floats, for a left and a right foot: ``n_y``
    times the foot's side (+1 left, -1 right) (cached)."""
    rows = [(float(a), float(b), float(c)) for a, b, c in halfplanes(polygon)]
    return tuple(rows), tuple((a, -b, c) for a, b, c in rows)


# ---------------------------------------------------------------------------------------
# One solve


def build_qp(
    *,
    intervals: tuple[float, ...],
    sampling_period: float,
    zeta: float,
    c_x: tuple[float, float, float],
    c_y: tuple[float, float, float],
    supports: SupportPlan | Sequence[SampleSupport],
    steps: tuple[StepPreview, ...],
    support_pose: Pose2 | None,
    v_ref: np.ndarray,
    sole: Sole,
    sole_centre: tuple[float, float],
    region: tuple[tuple[float, float], ...],
    margin: float,
    weights: tuple[float, float, float],
    sole_margin: float | None = None,
    velocity_window: float | None = None,
    past_com: Callable[[np.ndarray], np.ndarray] | None = None,
    terminal_capture: bool = False,
    zmp_offset: tuple[float, float] = (0.0, 0.0),
) -> HerdtQp:
    """Assemble the QP of one solve (see the module docstring for the formulation and the build).

    Args:
        intervals: the N sample intervals [s].
        sampling_period: T [s], the unit of the per-sample weights.
        zeta: LIPM natural frequency [1/s].
        c_x: initial (x, xd, xdd) along x; ``c_y`` along y.
        supports: what holds the ZMP at each sample (a plan, or one support per sample).
        steps: the previewed footsteps, in order.
        support_pose: the stance foot the first footstep is relative to (None: no step).
        v_ref: (N, 2) velocity reference at the samples [m/s] (with a window, the
            reference's own window mean: :func:`window_reference`).
        sole: sole rectangle in the foot frame; ``sole_centre`` its centre there.
        region: footstep polygon (left foot in the right foot's frame).
        margin: ZMP margin [m].
        sole_margin: ZMP margin in a single supporting sole (a sample without a hull or a
            transfer) [m]; None: ``margin``.
        weights: (alpha, beta, gamma).
        velocity_window: track the COM's mean velocity over this window [s] before each
            sample (:func:`mean_velocity_map`); None tracks the instantaneous velocity.
        past_com: with a window reaching before now, ``past_com(t) -> (K, 2)``, the COM
            positions at the times ``t <= 0`` s from now (an array).
        terminal_capture: also keep the capture point ``x + xd / zeta`` at the last sample
            inside that sample's support (sole or hull), shrunk by ``margin``.
        zmp_offset: the CoP minus the model's ZMP [m] (the legs' angular momentum, held over
            the horizon): the constraints and the centring term apply to the CoP.
    """
    plan = supports if isinstance(supports, SupportPlan) else SupportPlan.from_samples(supports)
    grid = _grid_terms(intervals, zeta, sampling_period, weights, velocity_window)
    pt = _pattern_terms(grid, plan.pattern, terminal_capture)
    n = grid.n
    variables = plan.variables
    C = np.array(((c_x[0], c_y[0]), (c_x[1], c_y[1]), (c_x[2], c_y[2]), zmp_offset))  # (4, 2)
    # the residuals the gradient maps: [V0 - v_ref; Z0 - r; xdd_0], (2 N + 1, 2); the
    # differences taken first, as small as the tracking errors
    state = pt.state_map @ C  # the residuals' and the ZMP rows' parts in C, at once
    residuals = state[: 2 * n + 1]
    v0 = residuals[:n]
    if grid.window is not None and (k := len(grid.window.t_past)):
        v0[:k] -= past_com(grid.window.t_past) / grid.window.window
    v0 -= v_ref
    # the soles: reference points (rotated sole centre, plus the pose when known), table rows
    scx, scy = sole_centre
    single_margin = margin if sole_margin is None else sole_margin
    b0, b1 = sole.x_max - single_margin, -sole.x_min - single_margin
    b2, b3 = sole.y_max - single_margin, -sole.y_min - single_margin
    ref_points = []
    table = []  # flat: (n_x, n_y, b) per row
    for f in plan.feet:
        c, s = math.cos(f.yaw), math.sin(f.yaw)
        pose = f.pose
        if pose is None:
            ref_points.append((c * scx - s * scy, s * scx + c * scy))
            table += (c, s, b0, -c, -s, b1, -s, c, b2, s, -c, b3)
        else:
            px, py = pose.x, pose.y
            ref_points.append((c * scx - s * scy + px, s * scx + c * scy + py))
            cx, sy, sx, cy = c * px, s * py, s * px, c * py
            table += (c, s, b0 + (cx + sy), -c, -s, b1 + (-cx - sy))
            table += (-s, c, b2 + (-sx + cy), s, -c, b3 + (sx - cy))
    for j in pt.transfers:
        table += _transfer_rows(plan, j, sole, margin)
    r = pt.r_foot @ ref_points
    if pt.centred:
        r[pt.centred,] += [plan.centre[j] for j in pt.centred]
    residuals[n : 2 * n] -= r
    q = (pt.Q @ residuals).T.ravel()
    rows = np.array(table).reshape(-1, 3)
    if plan.hulls:
        rows = np.concatenate((rows, *(_halfplane_table(h, margin) for h in plan.hulls)))
    rows = rows.take(pt.rows_source, axis=0)
    normals = rows[:, :2]
    # ZMP constraints [n_x K_j, n_y K_j] y <= b - n' p_j, then the footstep-region rows
    region_index, region_values, region_h = _region_rows(steps, variables, support_pose, region, n)
    count = len(rows)
    G = np.zeros((count + len(region_h), 2 * (n + pt.m)))
    np.multiply(normals.repeat(n + pt.m, axis=1), pt.KK, out=G[:count])
    h = np.empty(count + len(region_h))
    offsets = state[2 * n + 1 :]
    offsets *= normals
    np.add(offsets[:, 0], offsets[:, 1], out=h[:count])  # n' p_j
    np.subtract(rows[:, 2], h[:count], out=h[:count])
    if region_h:
        np.put(G[count:], region_index, region_values)
        h[count:] = region_h
    return HerdtQp(
        P=pt.P.copy(), q=q, G=G, h=h, intervals=intervals, c_x=c_x, c_y=c_y, plan=plan, steps=steps,
        variables=variables, support_pose=support_pose, v_ref=v_ref, zeta=zeta, P_key=pt,
        P_factor=pt.inverse_factor,
    )  # fmt: skip


def _transfer_rows(plan: SupportPlan, j: int, sole: Sole, margin: float) -> list[float]:
    """The four table rows ``(n_x, n_y, b)`` of transfer sample ``j``, flat (the SampleSupport docstring).

    ``z = (1 - s) p_prev + s p_foot + M u`` with ``M = (1 - s) R_prev + s R_foot`` and ``u``
    in the sole: the sole's local normals ``N`` give ``N M^-1 (z - (1 - s) p_prev - s p_foot) <= b``
    (``M`` is a scaled rotation, ``M^-1 = M' / det M``); a known sole's position moves into ``b``.
    """
    prev, foot = plan.feet[plan.previous[j]], plan.feet[plan.foot[j]]
    s1 = plan.share[j]
    s2 = 1.0 - s1
    mc = s2 * math.cos(prev.yaw) + s1 * math.cos(foot.yaw)
    ms = s2 * math.sin(prev.yaw) + s1 * math.sin(foot.yaw)
    det = mc * mc + ms * ms
    a, b = mc / det, ms / det
    bounds = (sole.x_max - margin, -(sole.x_min + margin), sole.y_max - margin, -(sole.y_min + margin))
    out = []
    for (nx, ny), bound in zip(((a, b), (-a, -b), (-b, a), (b, -a)), bounds, strict=True):
        for sole_ref, share in ((prev, s2), (foot, s1)):
            if sole_ref.pose is not None:
                bound += share * (nx * sole_ref.pose.x + ny * sole_ref.pose.y)
        out += (nx, ny, bound)
    return out


@lru_cache(maxsize=256)
def _region_index(layout: tuple[tuple[int, int], ...], n: int, m: int, rows: int) -> np.ndarray:
    """Flat indices in the region block of the entries :func:`_region_rows` gives, in its order (cached).

    ``layout``: per constrained footstep, its column and the previous foot's (-1: known);
    ``rows``: the region's rows per footstep.
    """
    nv = 2 * (n + m)
    index = []
    for k, (col, prev) in enumerate(layout):
        for i in range(rows):
            row = (k * rows + i) * nv
            index += (row + n + col, row + 2 * n + m + col)
            if prev >= 0:
                index += (row + n + prev, row + 2 * n + m + prev)
    return np.array(index, dtype=np.intp)


def _region_rows(
    steps: tuple[StepPreview, ...],
    variables: tuple[int, ...],
    support_pose: Pose2 | None,
    region: tuple[tuple[float, float], ...],
    n: int,
) -> tuple[np.ndarray, list[float], list[float]]:
    """Footstep ``i`` inside the region relative to the foot before it (module docstring).

    Returns:
        ``(index, values, h)``: the rows' nonzero entries as flat indices in the region's
        block of ``G`` and their values, and the rows' right-hand sides.
    """
    col = {index: i for i, index in enumerate(variables)}
    if not (isinstance(region, tuple) and isinstance(region[0], tuple)):
        region = tuple(tuple(v) for v in region)
    left, right = _halfplane_rows(region)
    layout = []
    values: list[float] = []
    h: list[float] = []
    prev_pose, prev_yaw, prev_index = support_pose, None if support_pose is None else support_pose.yaw, 0
    for step in steps:
        if step.index not in col and step.known is None:
            break
        if step.known is None:
            hp = left if step.foot is Foot.LEFT else right
            c, s = math.cos(prev_yaw), math.sin(prev_yaw)
            if prev_pose is None:  # the previous foot is a variable too
                layout.append((col[step.index], col[prev_index]))
                for a, b, bound in hp:
                    cdx, cdy = a * c - b * s, a * s + b * c
                    values += (cdx, cdy, -cdx, -cdy)
                    h.append(bound)
            else:
                layout.append((col[step.index], -1))
                px, py = prev_pose.x, prev_pose.y
                for a, b, bound in hp:
                    cdx, cdy = a * c - b * s, a * s + b * c
                    values += (cdx, cdy)
                    h.append(bound + (cdx * px + cdy * py))
        prev_pose, prev_yaw, prev_index = step.known, step.yaw, step.index
    return _region_index(tuple(layout), n, len(variables), len(left)), values, h


# ---------------------------------------------------------------------------------------
# The mean velocity


def mean_velocity_map(
    intervals: tuple[float, ...],
    zeta: float,
    c_x: tuple[float, float, float],
    c_y: tuple[float, float, float],
    window: float,
    past: Callable[[np.ndarray], np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The COM's mean velocity over the ``window`` [s] before each sample, ``V = A U + b``.

    The COM position is the prediction at the sample times, linear in between, and the past
    one (``past``) before now; the grid part ``A`` is cached (read-only).

    Args:
        intervals: the N sample intervals [s].
        zeta: LIPM natural frequency [1/s].
        c_x: initial state along x; ``c_y`` along y.
        window: averaging window, one step period [s].
        past: callable ``past(t) -> (K, 2)``, the COM positions at the times ``t <= 0`` s
            from now (an array).

    Returns:
        ``(A, b_x, b_y)``: the mean velocity at sample j is ``A[j] U + b[j]`` per axis.
    """
    wt = _window_terms(intervals, zeta, window)
    b = wt.B @ np.array((c_x, c_y)).T
    if k := len(wt.t_past):
        b[:k] -= past(wt.t_past) / window
    return wt.A, b[:, 0], b[:, 1]


def window_reference(
    intervals: tuple[float, ...], v_ref: np.ndarray, window: float, past: Callable[[np.ndarray], np.ndarray]
) -> np.ndarray:
    """The reference's own mean velocity over the ``window`` [s] before each sample, (N, 2).

    What the ``mean`` term compares the COM's window mean with: the previewed reference
    ahead (constant over each interval) and, before now, the reference the stage followed
    (zero while standing), so that a start or a turn of the reference is not a velocity
    error the COM would have to make up for (module docstring).

    Args:
        intervals: the N sample intervals [s].
        v_ref: (N, 2) previewed reference over the intervals [m/s].
        window: averaging window [s].
        past: callable ``past(t) -> (K, 2)``, the reference displacement from each ``t <= 0``
            s to now [m] (an array).
    """
    R, t_past = _reference_window(intervals, window)
    out = R @ v_ref
    if k := len(t_past):
        out[:k] += past(t_past) / window
    return out
