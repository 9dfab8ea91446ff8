"""The QP's parts computed once: the factor of P the DAQP back-end works with, the grids prepared up front."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.mpc.herdt import HerdtMpc, HerdtMpcParams, terms
from controllers.params import build_params
from controllers.types import Pose2
from robots import get_robot
from tests.controllers.mpc.test_herdt import DT, TRANSFER, walking_problem
from workbench.plants.lipm import LipmParams, LipmPlant


@pytest.mark.parametrize(
    ("t_stop", "settings"),
    [(0.05, {}), (0.35, {}), (1.45, {}), (1.05, TRANSFER)],
    ids=["standing", "first-double-support", "walking", "transfer"],
)
def test_inverse_factor_factorises_P(t_stop, settings):
    """The problem's P_factor F is the inverse of a lower Cholesky factor of P: F P F' = I."""
    qp = walking_problem(goal=Pose2(0.3, -0.1, -0.4), t_stop=t_stop, **settings)
    F = qp.P_factor
    assert F is not None
    assert np.allclose(np.tril(F), F)
    assert np.allclose(F @ qp.P @ F.T, np.eye(len(F)), atol=1e-8)


def test_solves_compute_no_grid_terms():
    """Every grid's terms are computed when the stage is built: the solves of a walk compute none."""
    robot = get_robot("mighty")
    params = build_params(HerdtMpcParams, {"replan_period": 0.001}, "locomotion")
    stage = HerdtMpc(params, robot, DT)
    misses = terms.grid_terms.cache_info().misses
    plant = LipmPlant(LipmParams(), robot, DT)
    obs = plant.reset(Pose2(0.0, robot.rail_half_width, 0.0), Pose2(0.0, -robot.rail_half_width, 0.0))
    stage.reset(obs)
    for _ in range(600):
        obs = plant.step(stage.step(obs, Pose2(0.3, -0.1, -0.4)), None)
    assert stage.stats()["qp_solves"] == 600
    assert terms.grid_terms.cache_info().misses == misses
