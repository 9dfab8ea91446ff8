"""The Unitree G1 on the pybullet plant under its profile (``pybullet-g1``): contacts and tracking."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pybullet")
pytest.importorskip("placo")

from tests.conftest import needs_example_robot_data  # noqa: E402
from workbench.config import load_config  # noqa: E402
from workbench.loop import simulate  # noqa: E402
from workbench.metrics import COL, summarize  # noqa: E402

pytestmark = needs_example_robot_data

G1 = ["robot.kind=g1", "plant.kind=pybullet"]
STANDING = ["scenario.duration=1.0", "scenario.goals=[{t=0,x=0,y=0,yaw=0}]"]


def _standing_cop_error(*overrides: str) -> tuple[float, float, int]:
    """After 0.5 s standing: desired-ZMP minus measured-CoP RMS [m], median cycle-to-cycle CoP
    jump [m], and the cycles with no foot on the ground (no CoP)."""
    config = load_config(None, [*G1, *STANDING, *overrides])
    assert config.profile == "pybullet-g1"
    trace = simulate(config).trace[500:]
    x, y = trace[:, COL["zmp_x"]], trace[:, COL["zmp_y"]]
    error = np.hypot(x - trace[:, COL["zmp_des_x"]], y - trace[:, COL["zmp_des_y"]])
    jump = np.hypot(np.diff(x), np.diff(y))
    return math.sqrt(float(np.nanmean(error**2))), float(np.nanmedian(jump)), int(np.isnan(x).sum())


def test_standing_g1_cop_does_not_jump_between_the_feet():
    """Standing, the measured CoP stays on the desired ZMP (at velocity gain 1 it jumped 0.2 m a cycle)."""
    rms, jump, airborne = _standing_cop_error()
    assert airborne == 0
    assert rms < 0.005, rms
    assert jump < 0.002, jump
    # the plant's own velocity gain, mighty's, makes the contact solver hand the weight from
    # one foot to the other every step on G1
    rms, jump, _ = _standing_cop_error("plant.velocity_gain=1.0")
    assert rms > 0.05 and jump > 0.05, (rms, jump)


@pytest.mark.parametrize("scenario", ["paper_a", "paper_b"])
def test_g1_walks_the_papers_experiment_with_its_cop_on_the_desired_zmp(scenario):
    """paper_a, paper_b on G1 (rail-zmp, its profile): reached, ZMP RMS at most 30 mm (56, 60 mm before)."""
    from workbench.paths import resolve_config

    config = load_config(resolve_config(scenario), G1)
    summary = summarize(simulate(config), config)
    assert summary["outcome"] == "reached", (summary["outcome"], summary["outcome_reason"])
    assert summary["zmp_tracking_rms_m"] <= 0.030, summary["zmp_tracking_rms_m"]
