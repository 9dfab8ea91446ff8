"""What a solve of Herdt et al.'s MPC computes once: the terms of the grid and of the support pattern.

A real-time implementation computes once what depends only on the timing, the parameters
and the support pattern (:mod:`~controllers.mpc.herdt.problem` gives the formulation and
which terms are which), and per solve only what depends on the state and the previewed yaws.
The terms are cached on their inputs and read-only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from controllers.mpc.herdt.support import SupportPattern, SupportPlan
from controllers.mpc.prediction import prediction


@lru_cache(maxsize=512)
def intervals_array(intervals: tuple[float, ...]) -> np.ndarray:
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
class WindowTerms:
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
def window_terms(intervals: tuple[float, ...], zeta: float, window: float) -> WindowTerms:
    """The window terms of ``intervals`` [s] and ``window`` [s] (cached; :func:`mean_velocity_map`)."""
    pr = prediction(intervals, zeta)
    i, u, past, t_past = _window_starts(intervals, window)
    # the COM position X(t_i) = rows[i] U + S[i] c at t = 0 and at the samples
    rows = np.vstack((np.zeros(len(intervals)), pr.Ppu))
    S = np.vstack(((1.0, 0.0, 0.0), pr.Pps))
    terms = WindowTerms(
        window=window,
        A=(pr.Ppu - _interpolated(rows, i, u, past)) / window,
        B=(S[1:] - _interpolated(S, i, u, past)) / window,
        t_past=t_past,
    )
    terms.A.flags.writeable = False
    terms.B.flags.writeable = False
    return terms


@lru_cache(maxsize=512)
def reference_window(intervals: tuple[float, ...], window: float) -> tuple[np.ndarray, np.ndarray]:
    """``(R, t_past)``: the previewed reference velocity to its own window mean, the past left
    out, (N, N), and where the first samples' windows start before now (cached)."""
    i, u, past, t_past = _window_starts(intervals, window)
    # the reference's displacement from now at t = 0 and at the samples: L (N + 1, N) on v_ref
    L = np.tril(np.ones((len(intervals) + 1, len(intervals))), -1) * np.asarray(intervals)
    R = (L[1:] - _interpolated(L, i, u, past)) / window
    R.flags.writeable = False
    return R, t_past


@dataclass(frozen=True, eq=False)
class GridTerms:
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
    window: WindowTerms | None
    Q: np.ndarray  # (N, 2 N + 1) [QV, QZ, qj]
    Zu_c: np.ndarray  # (N + 1, N) [Zu; Cu]: the ZMP rows' and the capture point's on E
    residual_map: np.ndarray  # (2 N + 1, 4) [Vs; Zc without its last row; e3'], the residuals' part in C
    H_EE_diag_max: float  # the largest diagonal entry of H_EE
    H_EE_inverse_factor: np.ndarray | None  # L^-1 with H_EE = L L' (None: not positive definite)


@lru_cache(maxsize=512)
def grid_terms(
    intervals: tuple[float, ...],
    zeta: float,
    sampling_period: float,
    weights: tuple[float, float, float],
    window: float | None,
) -> GridTerms:
    """The grid terms (cached); ``window`` [s] for the mean velocity, None for the instantaneous one."""
    alpha, beta, gamma = weights
    pr = prediction(intervals, zeta)
    T, t = offset_map(intervals, zeta)
    w = np.asarray(intervals) / sampling_period
    e3 = np.array([0.0, 0.0, 1.0])
    # in the offsets E: U = T E + t xdd_0, so M U + M_s c becomes (M T) E + (M_s + (M t) e3') c
    Zu = pr.Pzu @ T
    Zs = pr.Pzs + np.outer(pr.Pzu @ t, e3)
    wt = None if window is None else window_terms(intervals, zeta, window)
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
    terms = GridTerms(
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
    grid_terms(intervals, zeta, sampling_period, weights, velocity_window)
    if velocity_window is not None:
        reference_window(intervals, velocity_window)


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
    grid = grid_terms(intervals, zeta, sampling_period, weights, velocity_window)
    pattern_terms(grid, plan.pattern, terminal_capture)


OBJECTIVE_SCALE = 1.0
"""Largest diagonal entry of the solver's Hessian after the objective is scaled (module doc)."""


# ---------------------------------------------------------------------------------------
# What depends on the support pattern too (cached)


@dataclass(frozen=True, eq=False)
class PatternTerms:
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
def pattern_terms(grid: GridTerms, pattern: SupportPattern, terminal: bool) -> PatternTerms:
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
    terms = PatternTerms(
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
    grid: GridTerms, H_EF: np.ndarray, H_FF: np.ndarray, scale: float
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
