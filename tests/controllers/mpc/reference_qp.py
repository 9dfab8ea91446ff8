"""The pre-optimisation QP build of ``herdt-mpc``, frozen: the tests pin the new one against it.

A verbatim copy of ``build_qp``, ``mean_velocity_map``, ``window_reference``,
``preview_reference`` (with ``saturate_body``) and of the stage's ``_grid``, ``_foot_yaws``,
``_supports``, ``_build`` and ``_warm_start`` as they were before the QP build was cached and
vectorised (the stage's methods as functions of the stage). :func:`reference_problem` builds
the QP a solve of ``stage`` would build now, the old way, from the same stage state as
``stage.problem``; the data types (``FootRef``, ``SampleSupport``, ``StepPreview``,
``HerdtQp``) and the prediction matrices are the production ones (the one change: the
supports enter ``HerdtQp`` as ``SupportPlan.from_samples``). Not to be optimised.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from controllers.geometry import halfplanes, support_polygon
from controllers.mpc.herdt.params import HerdtMpcParams
from controllers.mpc.herdt.problem import HerdtQp
from controllers.mpc.herdt.stage import STAND, WALK, HerdtMpc
from controllers.mpc.herdt.support import FootRef, SampleSupport, StepPreview, SupportPlan
from controllers.mpc.prediction import prediction
from controllers.types import Observation, Pose2, wrap_angle
from robots import Sole

# ---------------------------------------------------------------------------------------
# problem.py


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
        P=P, q=q, G=G, h=h, intervals=intervals, c_x=c_x, c_y=c_y, plan=SupportPlan.from_samples(supports),
        steps=steps, variables=variables, support_pose=support_pose, v_ref=v_ref, zeta=zeta,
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


# ---------------------------------------------------------------------------------------
# reference.py


def saturate_body(
    vx: float, vy: float, yaw: float, fwd: float, back: float, lat: float
) -> tuple[float, float]:
    """Scale (vx, vy) down, keeping its direction, to the speed limits of the body frame ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    f, l = c * vx + s * vy, -s * vx + c * vy
    scale = 1.0
    limit = fwd if f > 0.0 else back
    if abs(f) > limit:
        scale = limit / abs(f)
    if abs(l) > lat:
        scale = min(scale, lat / abs(l))
    return vx * scale, vy * scale


@dataclass(frozen=True)
class Reference:
    """The previewed body path: velocity at each sample interval and yaw at each sample."""

    v: np.ndarray  # (N, 2) [m/s]
    yaw: np.ndarray  # (N + 1,) [rad], at t0 and the N samples
    times: np.ndarray  # (N + 1,) [s] from t0


def preview_reference(body: Pose2, goal: Pose2, intervals: tuple[float, ...], p: HerdtMpcParams) -> Reference:
    """The saturated goal law previewed over the sample intervals (module docstring)."""
    n = len(intervals)
    v = np.zeros((n, 2))
    yaws = np.zeros(n + 1)
    times = np.zeros(n + 1)
    x, y, yaw = body.x, body.y, body.yaw
    yaws[0] = yaw
    goal_yaw = yaw + wrap_angle(goal.yaw - yaw)
    w_max = p.max_turn_rate
    t = 0.0
    for j, d in enumerate(intervals):
        decay = 1.0 - math.exp(-p.position_gain * d)
        vx, vy = (goal.x - x) * decay / d, (goal.y - y) * decay / d
        vx, vy = saturate_body(vx, vy, yaw, p.max_forward_speed, p.max_backward_speed, p.max_lateral_speed)
        w = (goal_yaw - yaw) * (1.0 - math.exp(-p.yaw_gain * d)) / d
        w = max(-w_max, min(w_max, w))
        x, y, yaw = x + vx * d, y + vy * d, yaw + w * d
        t += d
        v[j] = (vx, vy)
        yaws[j + 1] = yaw
        times[j + 1] = t
    return Reference(v, yaws, times)


# ---------------------------------------------------------------------------------------
# stage.py


def reference_grid(stage: HerdtMpc, k: int) -> list[int]:
    """Absolute cycle indices of the N samples after cycle ``k``."""
    rel = k - stage._origin
    first = (rel // stage.k_T + 1) * stage.k_T
    return [stage._origin + first + j * stage.k_T for j in range(stage.params.horizon)]


def _foot_yaws(stage: HerdtMpc, ref: Reference, grid: list[int], k: int) -> list[StepPreview]:
    """Previewed footsteps landing within the horizon, with their yaws (before the QP)."""
    lo, hi = stage.yaw_range
    steps: list[StepPreview] = []
    prev_yaw = stage._support_pose.yaw
    foot = stage._swing
    origin = stage._origin
    i = 0
    end = grid[-1]
    number = stage._stats.touchdowns + 1
    while True:
        _, length = stage._step_cycles(i)
        touchdown = origin + length
        if touchdown >= end:
            break
        t = (touchdown - k) * stage.dt
        yaw_ref = float(np.interp(t, ref.times, ref.yaw))
        rel = wrap_angle(yaw_ref - prev_yaw) * foot.side
        rel = min(max(rel, lo), hi)
        yaw = prev_yaw + foot.side * rel
        known = None
        if i == 0 and stage._frozen and stage._target is not None:
            known = stage._target
            yaw = known.yaw
        steps.append(StepPreview(number + i, foot, yaw, known))
        prev_yaw = yaw
        foot = foot.other
        origin = touchdown
        i += 1
    return steps


def _supports(
    stage: HerdtMpc, grid: list[int], steps: list[StepPreview], obs: Observation
) -> list[SampleSupport]:
    """What holds the ZMP at each walking sample (module docstring)."""
    supports = []
    starts = [stage._origin]
    ds_list = []
    for i in range(len(steps) + 1):
        ds, length = stage._step_cycles(i)
        ds_list.append(ds)
        starts.append(starts[-1] + length)
    support_ref = FootRef(stage._support_pose.yaw, pose=stage._support_pose)
    refs = [support_ref]
    for step in steps:
        refs.append(FootRef(step.yaw, pose=step.known, index=step.index))
    transfer = stage.params.double_support == "transfer"
    hull_now = None
    for s in grid:
        i = bisect.bisect_right(starts, s) - 1
        i = min(i, len(refs) - 1)
        tau = s - starts[i]
        if tau == 0 and i >= 1:
            supports.append(SampleSupport(refs[i - 1]))
        elif tau < ds_list[i] and i == 0:
            if hull_now is None:
                hull_now = support_polygon(stage._support_pose, stage.placed[stage._swing], stage.sole)
            centre = stage._transfer_centre(tau / ds_list[0]) if transfer else None
            supports.append(SampleSupport(refs[0], hull=hull_now, centre=centre))
        elif transfer and tau < ds_list[i]:
            supports.append(SampleSupport(refs[i], previous=refs[i - 1], share=tau / ds_list[i]))
        else:
            supports.append(SampleSupport(refs[i]))
    return supports


def reference_build(stage: HerdtMpc, obs: Observation, goal: Pose2, k: int) -> tuple[HerdtQp, list[int]]:
    """The stage's ``_build`` as it was: the QP of a solve at cycle ``k`` and its grid."""
    p = stage.params
    grid = reference_grid(stage, k)
    intervals = tuple((b - a) * stage.dt for a, b in zip([k, *grid[:-1]], grid, strict=True))
    body = stage.body_estimate(obs)
    c_x, c_y = stage._restart_state(obs)
    if stage._mode == STAND:
        ref_v = np.zeros((len(grid), 2))
        left, right = stage.placed.left, stage.placed.right
        hull = support_polygon(left, right, stage.sole)
        lc = stage.sole_centre_world(left)
        rc = stage.sole_centre_world(right)
        centre = (0.5 * (lc[0] + rc[0]), 0.5 * (lc[1] + rc[1]))
        foot = FootRef(left.yaw, pose=left)
        supports = [SampleSupport(foot, hull=hull, centre=centre)] * len(grid)
        steps: list[StepPreview] = []
        support_pose = None
    else:
        ref = preview_reference(body, goal, intervals, p)
        ref_v = ref.v
        steps = _foot_yaws(stage, ref, grid, k)
        supports = _supports(stage, grid, steps, obs)
        support_pose = stage._support_pose
    velocity_map = None
    tracked_v = ref_v
    if stage._mode == WALK and p.velocity_tracking == "mean":
        window = p.velocity_window_steps * (stage.k_ds + stage.k_ss) * stage.dt
        velocity_map = mean_velocity_map(intervals, stage.zeta, c_x, c_y, window, stage._past)
        tracked_v = window_reference(intervals, ref_v, window, stage._past_reference)
    qp = build_qp(
        velocity_map=velocity_map,
        intervals=intervals,
        sampling_period=p.sampling_period,
        zeta=stage.zeta,
        c_x=c_x,
        c_y=c_y,
        supports=tuple(supports),
        steps=tuple(steps),
        support_pose=support_pose,
        v_ref=tracked_v,
        sole=stage.sole,
        sole_centre=stage.sole_centre,
        region=stage.region,
        margin=p.zmp_margin,
        sole_margin=max(p.zmp_margin, p.liftoff_margin) if stage._mode == WALK else None,
        weights=(p.weight_velocity, p.weight_zmp, p.weight_jerk),
        terminal_capture=p.terminal_constraint == "capture",
        zmp_offset=stage._zmp_offset,
    )
    qp.v_preview = ref_v
    qp.x0 = _warm_start(stage, qp, grid, k)
    return qp, grid


def _warm_start(stage: HerdtMpc, qp: HerdtQp, grid: list[int], k: int) -> np.ndarray | None:
    """The previous plan resampled on the new grid (jerks) and by footstep number."""
    plan = stage._plan
    if plan is None:
        return None
    n, m = qp.n_jerk, len(qp.variables)
    ux, uy, fx, fy = np.zeros(n), np.zeros(n), np.zeros(m), np.zeros(m)
    for j, b in enumerate(grid):
        mid = (grid[j - 1] if j else k) + b
        ux[j], uy[j] = plan.jerk(mid // 2)
    for i, number in enumerate(qp.variables):
        pose = plan.footsteps.get(number)
        if pose is None:
            pose = stage._support_pose
        fx[i], fy[i] = pose.x, pose.y
    return qp.variables_from(ux, uy, fx, fy)


def reference_problem(stage: HerdtMpc, obs: Observation, goal: Pose2) -> HerdtQp:
    """The QP a solve of ``stage`` would build now, the pre-optimisation way (the stage is left unchanged)."""
    qp, _ = reference_build(stage, obs, goal, stage._cycle(obs))
    return qp
