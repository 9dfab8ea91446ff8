"""QP back-ends behind one call: DAQP directly, qpsolvers' solvers and CasADi's ``conic`` plugins.

A problem is ``min 1/2 x' P x + q' x  s.t.  G x <= h`` with dense numpy matrices (the MPC
builds it once per solve). :func:`make_backend` turns a solver name into a backend:

- ``daqp`` (the MPC's default) calls DAQP directly, in the least-distance form DAQP works in:
  with ``P = L L'`` and ``z = L' x`` the problem is ``min 1/2 |z|^2 + (L^-1 q)' z  s.t.
  (G L^-T) z <= h``, solved with an identity Hessian, so that DAQP does not factorise
  ``P`` at each solve: ``L^-1`` is the caller's ``P_factor`` when given, else kept under
  its ``P_key`` (a ``P`` that is not positive definite goes to DAQP as it is). The initial
  guess warm-starts DAQP's working set: the constraints within ``ACTIVE_TOLERANCE`` of their
  bound at ``x0`` start active (a failure from that working set is retried cold);
- the other qpsolvers names (``osqp``, ``proxqp``, ``clarabel``, ``quadprog``) are solved
  through ``qpsolvers.solve_problem``; OSQP and Clarabel get CSC matrices (``P``'s kept
  under ``P_key``), the others dense ones. The initial guess is passed as ``initvals`` (a
  warm start for OSQP and ProxQP; quadprog and Clarabel ignore it);
- ``casadi-PLUGIN`` (``casadi-osqp``, ``casadi-qpoases``, ...) solves the same matrices
  through ``casadi.conic``. A conic object needs its sparsity up front, so one is built and
  cached per problem shape (dense patterns); ``x0`` and the previous multipliers warm-start
  it (``x0`` only for ``qrqp``, which fails from the previous problem's multipliers).

Every solve returns a :class:`QpOutcome` (found, status, iterations, time); a solver that
raises or reports failure gives ``found=False`` with the reason, never an exception.
``P_key`` (optional, any hashable) stands for ``P``'s contents: two solves given equal keys
have equal ``P``, so that what a back-end derives from ``P`` alone is computed once per key
(the last ``FACTOR_CACHE_SIZE`` keys are kept); ``P_factor``, when the caller has it, is the
inverse ``L^-1`` of a Cholesky factor of ``P`` (``P = L L'``), which the back-ends that work
with one use instead of factorising ``P`` (the others ignore it).
An unknown or uninstalled name is a :class:`~controllers.params.ParameterError` listing the
installed ones.
"""

from __future__ import annotations

import contextlib
import importlib.util
import time
import warnings
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from controllers.params import ParameterError
from controllers.quiet import silenced_fds

QPSOLVERS_NAMES = ("osqp", "daqp", "proxqp", "clarabel", "quadprog")
"""Solver names this module supports (when installed): qpsolvers ones, and ``daqp`` called directly."""
CASADI_PLUGINS = ("osqp", "qpoases", "proxqp", "daqp", "highs", "qrqp")
"""CasADi conic plugins this module supports (when CasADi has them)."""
_SPARSE_INPUT = frozenset({"osqp", "clarabel"})
# qrqp started from the previous problem's multipliers (rows that now mean other
# constraints) fails ("failed to calculate search direction", then its iteration limit)
_NO_DUAL_WARM_START = frozenset({"qrqp"})


ACTIVE_TOLERANCE = 1e-6
"""A constraint is in DAQP's initial working set when ``G x0 >= h - ACTIVE_TOLERANCE`` (``h``'s units)."""
FACTOR_CACHE_SIZE = 2048
"""How many ``P_key``s a back-end keeps what it derived from ``P`` for."""


@dataclass(frozen=True)
class QpOutcome:
    """What one solve produced."""

    found: bool
    status: str
    iterations: int  # -1 when the solver does not say
    solve_time_ns: int  # wall time of the solver call, conversion included
    x: np.ndarray | None


@lru_cache(maxsize=1)
def available_solvers() -> tuple[str, ...]:
    """Installed solver names: ``daqp`` and the qpsolvers ones, then ``casadi-PLUGIN`` ones."""
    names: list[str] = []
    reached: set[str] = set()
    if importlib.util.find_spec("daqp") is not None:
        reached.add("daqp")
    if importlib.util.find_spec("qpsolvers") is not None:
        import qpsolvers

        reached.update(qpsolvers.available_solvers)
    names += [n for n in QPSOLVERS_NAMES if n in reached]
    if importlib.util.find_spec("casadi") is not None:
        import casadi

        with silenced_fds():
            names += [f"casadi-{p}" for p in CASADI_PLUGINS if casadi.has_conic(p)]
    return tuple(names)


def check_solver(name: str) -> None:
    """Raise ParameterError unless ``name`` is an installed solver, listing the installed ones."""
    installed = available_solvers()
    if name in installed:
        return
    known = (*QPSOLVERS_NAMES, *(f"casadi-{p}" for p in CASADI_PLUGINS))
    why = "not installed" if name in known else "unknown QP solver"
    hint = " (pip install daqp qpsolvers[open_source_solvers] casadi)" if name in known else ""
    raise ParameterError(f"solver = {name!r}: {why}{hint}; installed: {', '.join(installed) or '(none)'}")


_MISSING = object()


class _KeyedCache:
    """What was derived from ``P``, by ``P_key``, the last ``size`` keys (least recently used out)."""

    def __init__(self, size: int = FACTOR_CACHE_SIZE) -> None:
        self.size = size
        self._items: OrderedDict[Hashable, Any] = OrderedDict()

    def get(self, key: Hashable | None, make: Callable[[], Any]) -> Any:
        """The item under ``key``, made by ``make()`` when missing (always made for a None key)."""
        if key is None:
            return make()
        items = self._items
        item = items.get(key, _MISSING)
        if item is _MISSING:
            item = items[key] = make()
            if len(items) > self.size:
                items.popitem(last=False)
        else:
            items.move_to_end(key)
        return item


class QpBackend:
    """A named QP solver; :meth:`solve` never raises on solver failure."""

    name: str = ""

    def solve(
        self,
        P: np.ndarray,
        q: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
        x0: np.ndarray | None = None,
        P_key: Hashable | None = None,
        P_factor: np.ndarray | None = None,
    ) -> QpOutcome:
        """Solve ``min 1/2 x'Px + q'x s.t. Gx <= h`` from the guess ``x0``.

        ``P_key`` and ``P_factor`` (``L^-1`` with ``P = L L'``, when the caller knows it):
        module docstring.
        """
        raise NotImplementedError


_DAQP_STATUS = {
    1: "optimal",
    2: "soft optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "nonconvex",
    -6: "overdetermined initial working set",
}


class DaqpBackend(QpBackend):
    """DAQP called directly, in least-distance form, warm-started from ``x0`` (module docstring).

    DAQP uses its own tolerances and iteration limit.
    """

    name = "daqp"

    def __init__(self) -> None:
        import daqp

        self._daqp = daqp
        self._factors = _KeyedCache()
        self._identity: dict[int, np.ndarray] = {}

    def _factor(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """``(L^-1, L^-T)`` with ``P = L L'``, or None when ``P`` is not positive definite."""
        try:
            inverse = np.linalg.inv(np.linalg.cholesky(P))
        except np.linalg.LinAlgError:
            return None
        return inverse, np.ascontiguousarray(inverse.T)

    def solve(self, P, q, G, h, x0=None, P_key=None, P_factor=None):
        daqp = self._daqp
        t0 = time.perf_counter_ns()
        try:
            if P_factor is not None:
                factor = (P_factor, P_factor.T)
            else:
                factor = self._factors.get(P_key, lambda: self._factor(P))
            h = np.array(h, dtype=float)  # DAQP takes writeable arrays only
            if factor is None:
                H, f, A, back = (
                    np.array(P, dtype=float),
                    np.array(q, dtype=float),
                    np.array(G, dtype=float),
                    None,
                )
            else:
                inverse, inverse_t = factor
                n = len(q)
                H = self._identity.get(n)
                if H is None:
                    H = self._identity[n] = np.eye(n)
                f, A, back = inverse @ q, G @ inverse_t, inverse_t
            sense = None if x0 is None else (G @ x0 >= h - ACTIVE_TOLERANCE).astype(np.intc)
            z, _, exitflag, info = daqp.solve(H, f, A, h, None, sense)
            iterations = int(info["iterations"])
            if exitflag <= 0 and sense is not None:  # retried without the guess
                z, _, exitflag, info = daqp.solve(H, f, A, h)
                iterations += int(info["iterations"])
        except Exception as exc:  # noqa: BLE001 - a failing solver is an outcome, not a crash
            return QpOutcome(
                False, f"error: {type(exc).__name__}: {exc}", -1, time.perf_counter_ns() - t0, None
            )
        found = exitflag > 0 and bool(np.all(np.isfinite(z)))
        x = (back @ z if back is not None else z) if found else None
        elapsed = time.perf_counter_ns() - t0
        return QpOutcome(found, _DAQP_STATUS.get(exitflag, f"exitflag {exitflag}"), iterations, elapsed, x)


class QpsolversBackend(QpBackend):
    """A solver reached through ``qpsolvers.solve_problem``.

    Args:
        name: qpsolvers solver name.
        eps: absolute and relative tolerance for OSQP (``eps_abs``, ``eps_rel``) and ProxQP
            (``eps_abs``); Clarabel's gap and feasibility tolerances when below its 1e-8
            defaults; DAQP and quadprog use their own.
        max_iter: iteration limit for OSQP.
    """

    def __init__(self, name: str, eps: float = 1e-5, max_iter: int = 4000) -> None:
        import qpsolvers
        import scipy.sparse as sp

        self.name = name
        self._qpsolvers = qpsolvers
        self._csc = sp.csc_matrix
        self._sparse = name in _SPARSE_INPUT
        self._sparse_P = _KeyedCache()
        if name == "osqp":
            self._options: dict[str, Any] = {
                "eps_abs": eps, "eps_rel": eps, "polish": True, "max_iter": max_iter, "verbose": False,
            }  # fmt: skip
        elif name == "proxqp":
            self._options = {"eps_abs": eps}
        elif name == "clarabel":  # its defaults (1e-8) unless asked for tighter
            tight = min(eps, 1e-8)
            self._options = {"tol_gap_abs": tight, "tol_gap_rel": tight, "tol_feas": tight}
        else:
            self._options = {}

    def solve(self, P, q, G, h, x0=None, P_key=None, P_factor=None):
        qpsolvers = self._qpsolvers
        t0 = time.perf_counter_ns()
        try:
            if self._sparse:
                problem = qpsolvers.Problem(
                    self._sparse_P.get(P_key, lambda: self._csc(P)), q, self._csc(G), h
                )
            else:
                problem = qpsolvers.Problem(P, q, G, h)
            quiet = silenced_fds() if self.name == "osqp" else contextlib.nullcontext()  # polish notes
            with warnings.catch_warnings(), quiet:
                warnings.simplefilter("ignore")
                solution = qpsolvers.solve_problem(problem, solver=self.name, initvals=x0, **self._options)
        except Exception as exc:  # noqa: BLE001 - a failing solver is an outcome, not a crash
            return QpOutcome(
                False, f"error: {type(exc).__name__}: {exc}", -1, time.perf_counter_ns() - t0, None
            )
        elapsed = time.perf_counter_ns() - t0
        status, iterations = _qpsolvers_status(self.name, solution)
        x = solution.x
        found = bool(solution.found) and x is not None and bool(np.all(np.isfinite(x)))
        return QpOutcome(found, status, iterations, elapsed, x if found else None)


def _qpsolvers_status(name: str, solution: Any) -> tuple[str, int]:
    """Status text and iteration count from a qpsolvers solution's extras."""
    extras = solution.extras or {}
    status = "solved" if solution.found else "not found"
    iterations = -1
    info = extras.get("info")
    if name == "osqp" and info is not None:
        status, iterations = str(info.status), int(info.iter)
    elif name == "proxqp" and info is not None:
        status = str(getattr(info, "status", status))
        iterations = int(getattr(info, "iter", -1))
    elif name == "clarabel" and "status" in extras:
        status = str(extras["status"])
    elif name == "quadprog" and "iterations" in extras:
        iterations = int(np.asarray(extras["iterations"]).ravel()[0])
    return status, iterations


class CasadiBackend(QpBackend):
    """The same matrices through ``casadi.conic(PLUGIN)``, one conic object per shape.

    Args:
        plugin: CasADi conic plugin (``osqp``, ``qpoases``, ...).
        eps: OSQP's ``eps_abs``/``eps_rel`` when the plugin is ``osqp``.
        max_iter: OSQP's iteration limit.
    """

    def __init__(self, plugin: str, eps: float = 1e-5, max_iter: int = 4000) -> None:
        import casadi

        self.name = f"casadi-{plugin}"
        self.plugin = plugin
        self._casadi = casadi
        opts: dict[str, Any] = {"error_on_fail": False}
        if plugin == "osqp":
            opts["osqp"] = {
                "verbose": False,
                "eps_abs": eps,
                "eps_rel": eps,
                "polish": True,
                "max_iter": max_iter,
            }
        elif plugin == "qpoases":
            opts["printLevel"] = "none"
        elif plugin == "highs":
            opts["highs"] = {"output_flag": False}
        elif plugin == "qrqp":
            opts.update(print_iter=False, print_header=False, print_info=False)
        self._opts = opts
        self._solvers: dict[tuple[int, int], Any] = {}
        self._last_lam: dict[tuple[int, int], np.ndarray] = {}

    def _solver(self, n: int, m: int) -> Any:
        key = (n, m)
        solver = self._solvers.get(key)
        if solver is None:
            casadi = self._casadi
            pattern = {"h": casadi.Sparsity.dense(n, n), "a": casadi.Sparsity.dense(m, n)}
            with silenced_fds():
                solver = casadi.conic(f"herdt_{n}_{m}", self.plugin, pattern, self._opts)
            self._solvers[key] = solver
        return solver

    def solve(self, P, q, G, h, x0=None, P_key=None, P_factor=None):
        n, m = P.shape[0], G.shape[0]
        t0 = time.perf_counter_ns()
        try:
            solver = self._solver(n, m)
            args: dict[str, Any] = {"h": P, "g": q, "a": G, "lba": -np.inf, "uba": h}
            if x0 is not None:
                args["x0"] = x0
                lam = self._last_lam.get((n, m))
                if lam is not None and self.plugin not in _NO_DUAL_WARM_START:
                    args["lam_a0"] = lam
            noisy = self.plugin == "osqp" or (self.plugin == "qpoases" and not self._last_lam)
            with silenced_fds() if noisy else contextlib.nullcontext():
                result = solver(**args)
            stats = solver.stats()
        except Exception as exc:  # noqa: BLE001 - a failing solver is an outcome, not a crash
            return QpOutcome(
                False, f"error: {type(exc).__name__}: {exc}", -1, time.perf_counter_ns() - t0, None
            )
        elapsed = time.perf_counter_ns() - t0
        x = np.asarray(result["x"], dtype=float).ravel()
        found = bool(stats.get("success", False)) and bool(np.all(np.isfinite(x)))
        if found:
            self._last_lam[(n, m)] = np.asarray(result["lam_a"], dtype=float).ravel()
        iterations = int(stats.get("iter_count", -1))
        status = str(stats.get("return_status", stats.get("unified_return_status", "")))
        return QpOutcome(found, status, iterations, elapsed, x if found else None)


def make_backend(name: str, eps: float = 1e-5, max_iter: int = 4000) -> QpBackend:
    """The back-end named ``name`` (see the module docstring).

    Raises:
        ParameterError: unknown or uninstalled name; the message lists the installed ones.
    """
    check_solver(name)
    if name.startswith("casadi-"):
        return CasadiBackend(name.removeprefix("casadi-"), eps, max_iter)
    if name == "daqp":
        return DaqpBackend()
    return QpsolversBackend(name, eps, max_iter)
