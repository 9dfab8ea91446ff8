"""The QP of one solve of Herdt et al.'s MPC: supports, footsteps, the conditioned variables, the
velocity term."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from controllers.geometry import halfplanes
from controllers.mpc.prediction import prediction
from controllers.types import Foot, Pose2
from robots import Sole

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
    hull: tuple[tuple[float, float], ...] | None = None  # world polygon, CCW, when both known
    centre: tuple[float, float] | None = None  # ZMP reference override (standing: mid-soles)
    previous: FootRef | None = None  # a transfer: the sole the ZMP leaves
    share: float = 1.0  # [-] a transfer: how far it has moved from ``previous`` to ``foot``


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
    """

    P: np.ndarray
    q: np.ndarray
    G: np.ndarray
    h: np.ndarray
    intervals: tuple[float, ...]  # [s]
    c_x: tuple[float, float, float]
    c_y: tuple[float, float, float]
    supports: tuple[SampleSupport, ...]
    steps: tuple[StepPreview, ...]  # previewed footsteps in order (known ones included)
    variables: tuple[int, ...]  # footstep numbers that are decision variables, in order
    support_pose: Pose2 | None  # stance foot the first footstep is relative to
    v_ref: np.ndarray  # (N, 2) [m/s], the tracked reference (the window mean with 'mean')
    zeta: float
    x0: np.ndarray | None = None  # warm start
    v_preview: np.ndarray | None = None  # (N, 2) [m/s], the previewed reference over the intervals

    @property
    def n_jerk(self) -> int:
        """Number of samples N."""
        return len(self.intervals)

    def jerks(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Jerks along x and y [m/s^3] over the N intervals, from the solver variables ``x``."""
        n, m = self.n_jerk, len(self.variables)
        z2 = self.zeta * self.zeta
        d = np.asarray(self.intervals)
        out = []
        for c, e in ((self.c_x, x[:n]), (self.c_y, x[n + m : 2 * n + m])):
            previous = np.concatenate(([c[2] / z2], e[:-1]))
            out.append(z2 * (e - previous) / d)
        return out[0], out[1]

    def variables_from(self, ux: np.ndarray, uy: np.ndarray, fx: np.ndarray, fy: np.ndarray) -> np.ndarray:
        """Solver variables of jerks ``ux, uy`` and footstep positions ``fx, fy`` (:meth:`jerks` inverted)."""
        z2 = self.zeta * self.zeta
        d = np.asarray(self.intervals)
        ex = self.c_x[2] / z2 + np.cumsum(d * ux) / z2
        ey = self.c_y[2] / z2 + np.cumsum(d * uy) / z2
        return np.concatenate((ex, fx, ey, fy))

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[int, Pose2]]:
        """Jerks along x and y [m/s^3] and every previewed footstep pose by number."""
        n, m = self.n_jerk, len(self.variables)
        ux, uy = self.jerks(x)
        fx, fy = x[n : n + m], x[2 * n + m :]
        poses = {}
        col = {index: i for i, index in enumerate(self.variables)}
        for step in self.steps:
            if step.known is not None:
                poses[step.index] = step.known
            elif step.index in col:
                i = col[step.index]
                poses[step.index] = Pose2(float(fx[i]), float(fy[i]), step.yaw)
        return ux, uy, poses

    def zmp(self, x: np.ndarray) -> np.ndarray:
        """ZMP at the samples, (N, 2) [m]."""
        pr = prediction(self.intervals, self.zeta)
        ux, uy, _ = self.unpack(x)
        return np.column_stack((pr.Pzs @ self.c_x + pr.Pzu @ ux, pr.Pzs @ self.c_y + pr.Pzu @ uy))


def _sole_rows(yaw: float, sole: Sole, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (4, 2) and bounds of the shrunk sole rectangle, in the world orientation."""
    c, s = math.cos(yaw), math.sin(yaw)
    normals = np.array([[c, s], [-c, -s], [-s, c], [s, -c]])
    bounds = np.array(
        [sole.x_max - margin, -(sole.x_min + margin), sole.y_max - margin, -(sole.y_min + margin)]
    )
    return normals, bounds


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


@dataclass(frozen=True)
class _OffsetPrediction:
    """Grid-only products of the offset formulation (cached): ``M U = (M T) E + (M t) xdd_0``."""

    T: np.ndarray  # (N, N) jerks from offsets
    t: np.ndarray  # (N,) jerks from xdd_0
    Zu: np.ndarray  # ZMP rows on E
    zt: np.ndarray  # ZMP column of xdd_0
    Vu: np.ndarray  # instantaneous velocity rows on E
    vt: np.ndarray
    Cu: np.ndarray  # (N,) capture point at the last sample, on E
    ct: float
    Cs: np.ndarray  # (3,) capture point at the last sample, on the initial state
    H_jerk: np.ndarray  # T' W T, W = diag(d / T_s)
    w: np.ndarray  # (N,) sample weights d / T_s


@lru_cache(maxsize=256)
def _offset_prediction(
    intervals: tuple[float, ...], zeta: float, sampling_period: float
) -> _OffsetPrediction:
    """The grid-only products of the offset formulation for ``intervals`` [s] (cached)."""
    pr = prediction(intervals, zeta)
    T, t = offset_map(intervals, zeta)
    w = np.asarray(intervals) / sampling_period
    cu = pr.Ppu[-1] + pr.Pvu[-1] / zeta
    return _OffsetPrediction(
        T=T, t=t, Zu=pr.Pzu @ T, zt=pr.Pzu @ t, Vu=pr.Pvu @ T, vt=pr.Pvu @ t,
        Cu=cu @ T, ct=float(cu @ t), Cs=pr.Pps[-1] + pr.Pvs[-1] / zeta, H_jerk=T.T @ (w[:, None] * T), w=w,
    )  # fmt: skip


OBJECTIVE_SCALE = 1.0
"""Largest diagonal entry of the solver's Hessian after the objective is scaled (module doc)."""


def build_qp(
    *,
    intervals: tuple[float, ...],
    sampling_period: float,
    zeta: float,
    c_x: tuple[float, float, float],
    c_y: tuple[float, float, float],
    supports: tuple[SampleSupport, ...],
    steps: tuple[StepPreview, ...],
    support_pose: Pose2 | None,
    v_ref: np.ndarray,
    sole: Sole,
    sole_centre: tuple[float, float],
    region: tuple[tuple[float, float], ...],
    margin: float,
    weights: tuple[float, float, float],
    sole_margin: float | None = None,
    velocity_map: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    terminal_capture: bool = False,
    zmp_offset: tuple[float, float] = (0.0, 0.0),
) -> HerdtQp:
    """Assemble the QP of one solve (see the module docstring for the formulation).

    Args:
        intervals: the N sample intervals [s].
        sampling_period: T [s], the unit of the per-sample weights.
        zeta: LIPM natural frequency [1/s].
        c_x: initial (x, xd, xdd) along x; ``c_y`` along y.
        supports: what holds the ZMP at each sample.
        steps: the previewed footsteps, in order.
        support_pose: the stance foot the first footstep is relative to (None: no step).
        v_ref: (N, 2) velocity reference at the samples [m/s].
        sole: sole rectangle in the foot frame; ``sole_centre`` its centre there.
        region: footstep polygon (left foot in the right foot's frame).
        margin: ZMP margin [m].
        sole_margin: ZMP margin in a single supporting sole (a sample without a hull) [m];
            None: ``margin``.
        weights: (alpha, beta, gamma).
        velocity_map: ``(A, b_x, b_y)`` with the tracked velocity ``V = A U + b`` per axis
            (see :func:`mean_velocity_map`); None tracks the instantaneous velocity.
        terminal_capture: also keep the capture point ``x + xd / zeta`` at the last sample
            inside that sample's support (sole or hull), shrunk by ``margin``.
        zmp_offset: the CoP minus the model's ZMP [m] (the legs' angular momentum, held over
            the horizon): the constraints and the centring term apply to the CoP.
    """
    alpha, beta, gamma = weights
    n = len(intervals)
    pr = prediction(intervals, zeta)
    op = _offset_prediction(intervals, zeta, sampling_period)
    T, t, w = op.T, op.t, op.w
    used = sorted(
        {f.index for s in supports for f in (s.foot, s.previous) if f is not None and f.pose is None}
    )
    variables = tuple(used)
    m = len(variables)
    col = {index: i for i, index in enumerate(variables)}
    nv = 2 * n + 2 * m
    ox, oy = 0, n + m  # column offsets of E_x and E_y; F_x at n, F_y at 2n + m
    cx, cy = np.asarray(c_x), np.asarray(c_y)

    # in the offsets E: U = T E + t xdd_0, so every map M U + M_s c becomes (M T) E + (M_s c + M t xdd_0)
    Zu = op.Zu
    zs_x = pr.Pzs @ cx + op.zt * cx[2] + zmp_offset[0]
    zs_y = pr.Pzs @ cy + op.zt * cy[2] + zmp_offset[1]
    if velocity_map is None:
        Vu, At = op.Vu, op.vt
        bvx, bvy = pr.Pvs @ cx, pr.Pvs @ cy
    else:
        Av, bvx, bvy = velocity_map
        Vu, At = Av @ T, Av @ t
    bvx, bvy = bvx + At * cx[2], bvy + At * cy[2]
    jx, jy = t * cx[2], t * cy[2]  # jerk offsets

    # ZMP reference: known part r and selection E of the footstep variables
    yaws = np.array([s.foot.yaw for s in supports])
    cos, sin = np.cos(yaws), np.sin(yaws)
    r = np.zeros((n, 2))
    E = np.zeros((n, m))
    for j, s in enumerate(supports):
        if s.centre is not None:
            r[j] = s.centre
            continue
        shares = ((s.foot, 1.0),) if s.previous is None else ((s.previous, 1.0 - s.share), (s.foot, s.share))
        for foot, share in shares:
            c, sn = math.cos(foot.yaw), math.sin(foot.yaw)
            r[j, 0] += share * (c * sole_centre[0] - sn * sole_centre[1])
            r[j, 1] += share * (sn * sole_centre[0] + c * sole_centre[1])
            if foot.pose is not None:
                r[j, 0] += share * foot.pose.x
                r[j, 1] += share * foot.pose.y
            else:
                E[j, col[foot.index]] += share

    # cost: identical Hessian blocks for x and y
    Wv = w[:, None]
    WZu = Wv * Zu
    H_uu = alpha * Vu.T @ (Wv * Vu) + beta * Zu.T @ WZu + gamma * op.H_jerk
    H_uf = -beta * WZu.T @ E
    H_ff = beta * E.T @ (Wv * E)
    P = np.zeros((nv, nv))
    for o in (ox, oy):  # identical blocks for x and y
        P[o : o + n, o : o + n] = H_uu
        P[o : o + n, o + n : o + n + m] = H_uf
        P[o + n : o + n + m, o : o + n] = H_uf.T
        P[o + n : o + n + m, o + n : o + n + m] = H_ff
    q = np.zeros(nv)
    for axis, off, bv, zs, jo in ((0, ox, bvx, zs_x, jx), (1, oy, bvy, zs_y, jy)):
        wdv = w * (bv - v_ref[:, axis])
        wdz = w * (zs - r[:, axis])
        q[off : off + n] = alpha * Vu.T @ wdv + beta * Zu.T @ wdz + gamma * T.T @ (w * jo)
        q[off + n : off + n + m] = -beta * E.T @ wdz
    scale = OBJECTIVE_SCALE / max(float(np.max(np.diag(P))), 1e-300)
    P *= scale
    q *= scale

    # ZMP constraints, stacked: normals (R, 2), bounds (R,), sample (R,), footstep column (R,)
    normals_list: list[np.ndarray] = []
    bounds_list: list[np.ndarray] = []
    sample: list[int] = []
    foot_col: list[int] = []
    foot_share: list[float] = []
    # a transfer's second footstep variable (the sole it leaves): column and share per row
    foot_col2: list[int] = []
    foot_share2: list[float] = []
    hulls: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    sole_bounds = _sole_rows(0.0, sole, margin if sole_margin is None else sole_margin)[1]
    local_normals, transfer_bounds = _sole_rows(0.0, sole, margin)
    for j, s in enumerate(supports):
        fc2, w1, w2 = -1, 1.0, 0.0
        if s.hull is not None:
            key = id(s.hull)
            if key not in hulls:
                hp = np.array(halfplanes(s.hull))
                hulls[key] = (hp[:, :2], hp[:, 2] - margin)
            normals, bounds = hulls[key]
            fc = -1
        elif s.previous is not None:
            # z = (1 - s) p_prev + s p_foot + M u, M = (1 - s) R_prev + s R_foot, u in the sole:
            # local normals N give N M^-1 (z - (1 - s) p_prev - s p_foot) <= b
            prev, w2, w1 = s.previous, 1.0 - s.share, s.share
            rotation = np.zeros((2, 2))
            for foot, share in ((prev, w2), (s.foot, w1)):
                c, sn = math.cos(foot.yaw), math.sin(foot.yaw)
                rotation += share * np.array([[c, -sn], [sn, c]])
            normals = local_normals @ np.linalg.inv(rotation)
            bounds = transfer_bounds.copy()
            fc = -1
            for foot, share in ((prev, w2), (s.foot, w1)):
                if foot.pose is not None:
                    bounds = bounds + share * (normals @ np.array([foot.pose.x, foot.pose.y]))
                elif foot is prev:
                    fc2 = col[foot.index]
                else:
                    fc = col[foot.index]
        else:
            normals = np.array([[cos[j], sin[j]], [-cos[j], -sin[j]], [-sin[j], cos[j]], [sin[j], -cos[j]]])
            bounds = sole_bounds
            if s.foot.pose is not None:
                bounds = bounds + normals @ np.array([s.foot.pose.x, s.foot.pose.y])
                fc = -1
            else:
                fc = col[s.foot.index]
        normals_list.append(normals)
        bounds_list.append(bounds)
        sample += [j] * len(bounds)
        foot_col += [fc] * len(bounds)
        foot_share += [w1] * len(bounds)
        foot_col2 += [fc2] * len(bounds)
        foot_share2 += [w2] * len(bounds)
    # the terminal capture point: rows of the last sample's support on an extra "sample" n
    point_u, point_x, point_y = Zu, zs_x, zs_y
    if terminal_capture:
        point_u = np.vstack((Zu, op.Cu))
        point_x = np.append(zs_x, op.Cs @ cx + op.ct * cx[2])
        point_y = np.append(zs_y, op.Cs @ cy + op.ct * cy[2])
        count = len(bounds_list[-1])
        normals_list.append(normals_list[-1])
        bounds_list.append(bounds_list[-1])
        sample += [n] * count
        foot_col += foot_col[-count:]
        foot_share += foot_share[-count:]
        foot_col2 += foot_col2[-count:]
        foot_share2 += foot_share2[-count:]
    nrm = np.vstack(normals_list)
    js = np.array(sample)
    G_zmp = np.zeros((len(js), nv))
    G_zmp[:, ox : ox + n] = nrm[:, :1] * point_u[js]
    G_zmp[:, oy : oy + n] = nrm[:, 1:] * point_u[js]
    for cols, shares in ((foot_col, foot_share), (foot_col2, foot_share2)):
        fcs, ws = np.array(cols), np.array(shares)
        rows_f = np.nonzero(fcs >= 0)[0]
        G_zmp[rows_f, n + fcs[rows_f]] -= ws[rows_f] * nrm[rows_f, 0]
        G_zmp[rows_f, 2 * n + m + fcs[rows_f]] -= ws[rows_f] * nrm[rows_f, 1]
    rows = [G_zmp]
    rhs = [np.concatenate(bounds_list) - nrm[:, 0] * point_x[js] - nrm[:, 1] * point_y[js]]

    # footstep constraints, each relative to the previous foot
    hp = np.array(halfplanes(tuple(tuple(v) for v in region)))
    prev_pose, prev_yaw, prev_index = support_pose, None if support_pose is None else support_pose.yaw, 0
    for step in steps:
        if step.index not in col and step.known is None:
            break
        if step.known is None:
            side = step.foot.side
            c, s_ = math.cos(prev_yaw), math.sin(prev_yaw)
            cdx = hp[:, 0] * c - hp[:, 1] * side * s_
            cdy = hp[:, 0] * s_ + hp[:, 1] * side * c
            block_rows = np.zeros((len(hp), nv))
            i = col[step.index]
            block_rows[:, n + i] = cdx
            block_rows[:, 2 * n + m + i] = cdy
            bound = hp[:, 2].copy()
            if prev_pose is not None:
                bound += cdx * prev_pose.x + cdy * prev_pose.y
            else:
                ip = col[prev_index]
                block_rows[:, n + ip] = -cdx
                block_rows[:, 2 * n + m + ip] = -cdy
            rows.append(block_rows)
            rhs.append(bound)
        prev_pose, prev_yaw, prev_index = step.known, step.yaw, step.index
    G = np.vstack(rows)
    h = np.concatenate(rhs)
    return HerdtQp(
        P=P, q=q, G=G, h=h, intervals=intervals, c_x=c_x, c_y=c_y, supports=supports, steps=steps,
        variables=variables, support_pose=support_pose, v_ref=v_ref, zeta=zeta,
    )  # fmt: skip


@lru_cache(maxsize=256)
def _window_backs(
    intervals: tuple[float, ...], window: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where the window before each sample starts: ``(times, t_back, past, i, u)`` (cached).

    ``times`` are 0 and the sample times; ``t_back = t_j - window``; ``past`` marks those
    at or before now; for the others the start lies between the sample times
    ``times[i - 1]`` and ``times[i]`` at fraction ``u``.
    """
    times = np.concatenate(([0.0], np.cumsum(intervals)))
    t_back = times[1:] - window
    past = t_back <= 1e-9
    i = np.clip(np.searchsorted(times, t_back - 1e-9), 1, len(times) - 1)
    u = np.clip((t_back - times[i - 1]) / (times[i] - times[i - 1]), 0.0, 1.0)
    return times, t_back, past, i, u


def mean_velocity_map(
    intervals: tuple[float, ...],
    zeta: float,
    c_x: tuple[float, float, float],
    c_y: tuple[float, float, float],
    window: float,
    past: Any,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The COM's mean velocity over the ``window`` [s] before each sample, ``V = A U + b``.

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
    pr = prediction(intervals, zeta)
    n = len(intervals)
    # position rows at t = 0 and at the samples: X(t_i) = rows[i] U + (s[i, 0], s[i, 1])
    rows = np.vstack((np.zeros(n), pr.Ppu))
    s = np.column_stack((np.concatenate(([c_x[0]], pr.Pps @ np.asarray(c_x))),
                         np.concatenate(([c_y[0]], pr.Pps @ np.asarray(c_y)))))  # fmt: skip
    _, t_back, is_past, i, u = _window_backs(intervals, window)
    back_row = (1.0 - u)[:, None] * rows[i - 1] + u[:, None] * rows[i]
    back_s = (1.0 - u)[:, None] * s[i - 1] + u[:, None] * s[i]  # between samples: linear interpolation
    back_row[is_past] = 0.0
    if np.any(is_past):
        back_s[is_past] = past(t_back[is_past])
    A = (pr.Ppu - back_row) / window
    b = (s[1:] - back_s) / window
    return A, b[:, 0], b[:, 1]


def window_reference(intervals: tuple[float, ...], v_ref: np.ndarray, window: float, past: Any) -> np.ndarray:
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
    ahead = np.vstack(
        (np.zeros(2), np.cumsum(v_ref * np.asarray(intervals)[:, None], axis=0))
    )  # R(t_i) - R(0)
    _, t_back, is_past, i, u = _window_backs(intervals, window)
    back = (1.0 - u)[:, None] * ahead[i - 1] + u[:, None] * ahead[i]  # R linear within an interval
    if np.any(is_past):
        back[is_past] = -past(t_back[is_past])
    return (ahead[1:] - back) / window
