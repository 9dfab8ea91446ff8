"""herdt-mpc and the stabilizer's momentum offset: in the commanded CoP, not in the plan."""

from __future__ import annotations

import numpy as np

from controllers.mpc.herdt import HerdtMpc, HerdtMpcParams
from controllers.params import build_params
from controllers.types import ComState, Pose2
from robots import get_robot
from workbench.plants.lipm import LipmParams, LipmPlant

DT = 0.001


def _run(offset: tuple[float, float], t_stop: float) -> tuple[list[np.ndarray], list[tuple[float, float]]]:
    """Walk herdt-mpc on lipm from the measured state carrying ``offset``; per cycle (reference, CoP)."""
    robot = get_robot("mighty")
    stage = HerdtMpc(build_params(HerdtMpcParams, {}, "locomotion"), robot, DT)
    plant = LipmPlant(LipmParams(), robot, DT)
    obs = plant.reset(Pose2(0.0, robot.rail_half_width, 0.0), Pose2(0.0, -robot.rail_half_width, 0.0))
    stage.reset(obs)
    goal = Pose2(0.3, -0.1, -0.3)
    references, cops = [], []
    for _ in range(int(round(t_stop / DT))):
        (x, y, _), (vx, vy, _) = obs.p_world_com, obs.v_world_com
        command = stage.step(obs, goal, ComState(x, y, vx, vy, measured=True, zmp_offset=offset))
        references.append(np.array(command.p_world_com[:2]))
        cops.append(command.p_world_zmp)
        # the plant moves under the model's ZMP, the CoP less the offset (the stabilizer's contract)
        command.p_world_zmp = (command.p_world_zmp[0] - offset[0], command.p_world_zmp[1] - offset[1])
        obs = plant.step(command, None)
        assert not plant.fall.fell, plant.fall.reason
    return references, cops


def test_momentum_offset_enters_the_command_not_the_plan() -> None:
    """An offset d leaves the plan (the COM reference) unchanged and moves the commanded CoP by d."""
    offset = (0.02, -0.015)
    plain_refs, plain_cops = _run((0.0, 0.0), 1.5)
    refs, cops = _run(offset, 1.5)
    np.testing.assert_allclose(np.array(refs), np.array(plain_refs), rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(
        np.array(cops) - np.array(plain_cops), np.tile(offset, (len(cops), 1)), rtol=0.0, atol=1e-9
    )
