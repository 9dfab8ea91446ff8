"""The README's "Adding a controller": a COM stage written from it walks on pybullet, plant code untouched."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from controllers.com.zmp_stepping import zmp_law
from controllers.params import param
from controllers.registry import COM_STAGES
from controllers.stacks import STACKS, register_stack
from controllers.stepping import STAND, SteppingComStage, SteppingParams


@dataclass(frozen=True)
class CapturePointParams(SteppingParams):
    """Parameters of the test's COM stage (the lifecycle's are inherited)."""

    gain: float = param(2.0, "-", "standing gain k of x_Z = x_d + k (xi - x_d)", gt=1.0)


class CapturePointStep(SteppingComStage):
    """Eq. (11) on the stepping lifecycle, as the README writes it."""

    Params = CapturePointParams
    summary = "steps by eq. (11) on the stepping lifecycle"

    def law(self, obs, com, t):
        s, zeta = self.stepping, self.zeta
        xi_x, xi_y = com.capture_point(zeta)
        if s.mode == STAND:  # hold the capture point over the middle of the feet
            cx, cy = s.stance_centre()
            k = self.params.gain
            return cx + k * (xi_x - cx), cy + k * (xi_y - cy)
        px, py = s.sole_centre(s.placed[s.support])
        sx, sy = s.sole_centre(s.target_ik)
        remaining = max(s.t_touchdown - t, self.dt)
        return zmp_law(xi_x, px, sx, zeta, remaining), zmp_law(xi_y, py, sy, zeta, remaining)


@pytest.fixture
def rail_capture():
    """Register the stage and its stack for one test."""
    COM_STAGES.add("capture-step", CapturePointStep)
    register_stack("rail-capture", "virtual-rail", "capture-step", "virtual rails + the test's COM stage")
    yield "rail-capture"
    COM_STAGES._entries.pop("capture-step", None)
    STACKS._entries.pop("rail-capture", None)


def test_a_new_com_stage_walks_on_lipm(rail_capture):
    """Registered, the stage is selectable and reaches a goal on the reduced model."""
    from tests.conftest import goals_toml, run_lipm

    _, _, summary = run_lipm(
        f"locomotion.kind={rail_capture}", "scenario.duration=6", goals_toml((0, 0.2, 0.1, 20))
    )
    assert summary["outcome"] == "reached", summary["outcome_reason"]


def test_a_new_com_stage_walks_on_pybullet_with_the_default_profile(rail_capture):
    """With the plant's default profile (its stabilizer), the stage walks 0.3 m forward without a fall."""
    pytest.importorskip("pybullet")
    from workbench.config import load_config
    from workbench.loop import simulate
    from workbench.metrics import summarize

    config = load_config(
        None,
        [f"locomotion.kind={rail_capture}", "scenario.duration=6", "scenario.goals=[{t=0,x=0.3,y=0,yaw=0}]"],
    )
    assert config.plant.kind == "pybullet" and config.profile == "pybullet-mighty"
    summary = summarize(simulate(config), config)
    assert summary["outcome"] == "reached", (summary["outcome"], summary["outcome_reason"])
    assert summary["steps"] >= 4 and summary["stats"]["max_trunk_tilt_deg"] < 5.0
