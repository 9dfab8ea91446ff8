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

Build (what a real-time implementation computes once, in :mod:`~controllers.mpc.herdt.terms`,
and what per solve, here):

- *grid terms* (:func:`grid_terms`, cached on the intervals, ``zeta``, the sampling period,
  the weights and the velocity window; the grid differs from one cycle to the next only by
  its first interval, so the stage computes them for every first interval when it is built,
  :func:`prepare_grid`): ``T, t``, ``Zu, Zs``, ``Vu, Vs``, the capture-point rows, ``H_EE``
  and the inverse of its Cholesky factor, the map from the augmented state to the residuals
  and the maps from residuals to the gradient; with ``mean`` the window's interpolation
  between sample times and which samples' windows start before now;
- *pattern terms* (:func:`pattern_terms`, cached on the grid terms and the support pattern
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
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from controllers.geometry import halfplanes
from controllers.mpc.herdt.support import Polygon, SampleSupport, StepPreview, SupportPlan
from controllers.mpc.herdt.terms import (
    grid_terms,
    intervals_array,
    pattern_terms,
    reference_window,
    window_terms,
)
from controllers.mpc.prediction import prediction
from controllers.types import Foot, Pose2
from robots import Sole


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
    P_key: Hashable | None = None  # stands for P (the class docstring)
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
        u /= intervals_array(self.intervals)
        return u

    def variables_from(self, ux: np.ndarray, uy: np.ndarray, fx: np.ndarray, fy: np.ndarray) -> np.ndarray:
        """Solver variables of jerks ``ux, uy`` and footstep positions ``fx, fy`` (:meth:`jerks` inverted)."""
        return self.variables_from_array(np.array((ux, uy)), fx, fy)

    def variables_from_array(
        self, u: np.ndarray, fx: Sequence[float] | np.ndarray, fy: Sequence[float] | np.ndarray
    ) -> np.ndarray:
        """Solver variables of jerks ``u`` (2, N) and footstep positions ``fx, fy`` (:meth:`jerk_array`)."""
        z2 = self.zeta * self.zeta
        n, m = self.n_jerk, len(fx)
        y = np.empty((2, n + m))
        e = y[:, :n]
        np.multiply(u, intervals_array(self.intervals), out=e)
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
    grid = grid_terms(intervals, zeta, sampling_period, weights, velocity_window)
    pt = pattern_terms(grid, plan.pattern, terminal_capture)
    n = grid.n
    variables = plan.variables
    C = np.array(((c_x[0], c_y[0]), (c_x[1], c_y[1]), (c_x[2], c_y[2]), zmp_offset))  # (4, 2)
    # the residuals the gradient maps: [V0 - v_ref; Z0 - r; xdd_0], (2 N + 1, 2); the
    # differences taken first, as small as the tracking errors
    state = pt.state_map @ C  # the residuals' and the ZMP rows' parts in C, at once
    residuals = state[: 2 * n + 1]
    v0 = residuals[:n]
    if grid.window is not None and (k := len(grid.window.t_past)):
        assert past_com is not None, "a velocity window reaching before now needs past_com"
        v0[:k] -= past_com(grid.window.t_past) / grid.window.window
    v0 -= v_ref
    # the soles: reference points (rotated sole centre, plus the pose when known), table rows
    scx, scy = sole_centre
    single_margin = margin if sole_margin is None else sole_margin
    b0, b1 = sole.x_max - single_margin, -sole.x_min - single_margin
    b2, b3 = sole.y_max - single_margin, -sole.y_min - single_margin
    ref_points: list[tuple[float, float]] = []
    table: list[float] = []  # flat: (n_x, n_y, b) per row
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
    out: list[float] = []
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
    index: list[int] = []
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
    layout: list[tuple[int, int]] = []
    values: list[float] = []
    h: list[float] = []
    prev_pose, prev_yaw, prev_index = support_pose, None if support_pose is None else support_pose.yaw, 0
    for step in steps:
        if step.index not in col and step.known is None:
            break
        if step.known is None:
            hp = left if step.foot is Foot.LEFT else right
            assert prev_yaw is not None, "a footstep to place without a support foot"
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
    wt = window_terms(intervals, zeta, window)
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
    R, t_past = reference_window(intervals, window)
    out = R @ v_ref
    if k := len(t_past):
        out[:k] += past(t_past) / window
    return out
