"""QP back-ends: selection by name, agreement on the MPC's problem, failures as outcomes."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.mpc.qp import available_solvers, make_backend
from controllers.params import ParameterError
from controllers.types import Pose2
from tests.controllers.mpc.test_herdt import walking_problem

INSTALLED = available_solvers()


def test_unknown_solver_lists_the_installed_ones():
    """An unknown solver name is a ParameterError naming it and listing the installed solvers."""
    with pytest.raises(ParameterError) as info:
        make_backend("gurobo")
    message = str(info.value)
    assert "'gurobo'" in message
    for name in INSTALLED:
        assert name in message


@pytest.mark.parametrize("name", INSTALLED)
def test_infeasible_problem_is_an_outcome(name):
    """An infeasible QP gives found=False with a status, never an exception."""
    backend = make_backend(name)
    P, q = np.eye(2), np.zeros(2)
    G = np.array([[1.0, 0.0], [-1.0, 0.0]])
    h = np.array([-1.0, -1.0])  # x <= -1 and x >= 1
    outcome = backend.solve(P, q, G, h)
    assert not outcome.found
    assert outcome.x is None
    assert isinstance(outcome.status, str)
    assert outcome.solve_time_ns > 0


@pytest.fixture(scope="module")
def mpc_problem():
    """The MPC's QP in the middle of a walk towards a turned goal."""
    return walking_problem(goal=Pose2(0.3, -0.1, -0.4), t_stop=1.45)


REFERENCE = "quadprog" if "quadprog" in INSTALLED else INSTALLED[0]
OTHERS = [
    n for n in ("clarabel", "daqp", "proxqp", "osqp", "casadi-qpoases", "casadi-osqp") if n in INSTALLED
]


@pytest.mark.parametrize("name", OTHERS)
def test_backends_agree_on_first_jerk(mpc_problem, name):
    """Two back-ends give the same first jerk (x and y) within 1e-6 relative when both succeed."""
    qp = mpc_problem
    assert len(qp.variables) >= 1  # footsteps are decision variables in this problem
    ref = make_backend(REFERENCE).solve(qp.P, qp.q, qp.G, qp.h)
    # the solver's variables are COM-ZMP offsets and the first jerk is their difference over
    # the first interval: 1e-6 on it needs the offsets to about 1e-12 m (Clarabel's default
    # gap tolerances stop short of that)
    other = make_backend(name, eps=1e-12, max_iter=200000).solve(qp.P, qp.q, qp.G, qp.h, qp.x0)
    assert ref.found, ref.status
    if not other.found:
        pytest.skip(f"{name} did not report success ({other.status})")
    for a, b in zip(qp.jerks(ref.x), qp.jerks(other.x), strict=True):  # along x, along y
        a, b = a[0], b[0]  # the first jerk
        assert abs(a - b) <= 1e-6 * max(abs(a), abs(b)), (name, a, b)


def test_daqp_warm_start_from_the_solution(mpc_problem):
    """DAQP started from a problem's own solution returns it within two iterations; cold it takes more."""
    qp = mpc_problem
    backend = make_backend("daqp")
    cold = backend.solve(qp.P, qp.q, qp.G, qp.h)
    warm = backend.solve(qp.P, qp.q, qp.G, qp.h, cold.x)
    assert cold.found and warm.found, (cold.status, warm.status)
    assert warm.iterations <= 2 < cold.iterations
    np.testing.assert_allclose(warm.x, cold.x, rtol=0.0, atol=1e-9)


def test_daqp_keeps_one_factor_per_P_key(mpc_problem):
    """Solves under one P_key share one factor of P and give what a solve without a key gives."""
    qp = mpc_problem
    backend = make_backend("daqp")
    plain = backend.solve(qp.P, qp.q, qp.G, qp.h, qp.x0)
    keyed = [backend.solve(qp.P, qp.q, qp.G, qp.h, qp.x0, P_key="walking") for _ in range(3)]
    assert len(backend._factors._items) == 1
    for outcome in keyed:
        assert outcome.found
        np.testing.assert_allclose(outcome.x, plain.x, rtol=0.0, atol=1e-12)


def test_daqp_solves_a_semidefinite_problem():
    """A positive semidefinite P (no Cholesky factor) goes to DAQP as it is and is solved."""
    P = np.diag([1.0, 0.0])
    q = np.array([-1.0, -1.0])
    G = np.array([[0.0, 1.0], [0.0, -1.0]])
    h = np.array([2.0, 0.0])  # 0 <= x_2 <= 2
    outcome = make_backend("daqp").solve(P, q, G, h)
    assert outcome.found, outcome.status
    np.testing.assert_allclose(outcome.x, [1.0, 2.0], atol=1e-6)
