"""The reduced-model plant ``lipm``: the COM-ZMP model (7)-(9) with kinematic feet.

Each cycle the COM moves exactly as the COM-ZMP model says with the ZMP held constant;
the applied ZMP is the commanded one clipped to the actual support polygon (the soles in
contact); the swing foot goes where the command puts it and lands when the command says
so; a foot on the ground does not move. A push is an instantaneous change of the COM
velocity by impulse / mass.

Fall criterion (checked every cycle, the first one met ends the walk):

- ``com_out_of_reach``: the COM's ground projection is farther than the robot's
  ``leg_reach`` from every foot, so no leg can hold it up.
- ``capture_point_unrecoverable``: the capture point ``xi = p + v / zeta`` is farther than
  ``leg_reach`` outside the support polygon. A ZMP inside the polygon cannot bring it back,
  and no step within the leg's reach of the support can land under it.
- ``feet_overlap``: the soles intersect at touchdown.
- ``capture_point_outside_at_touchdown`` (only with ``viability = "strict"``): at a
  touchdown, the capture point lies outside the support polygon of both soles by more than
  ``viability_margin``. Standing is then not recoverable with the ZMP in the new support
  polygon; the default test lets the next step catch it, as long as it is within a leg
  reach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.geometry import distance_outside, polygons_overlap, project, sole_polygon, support_polygon
from controllers.lipm import LipmStepper
from controllers.params import param
from controllers.types import Command, Observation, Phase, Pose2
from robots import RobotDescription
from workbench.plants.base import PLANTS, Plant


@dataclass(frozen=True)
class LipmParams:
    """Parameters of the reduced-model plant."""

    dt: float = param(0.001, "s", "simulation step, equal to the control cycle", ge=1e-4, le=0.05)
    viability: str = param(
        "reach",
        "-",
        "fall test: 'reach' (the capture point a leg reach outside the support polygon) or 'strict' "
        "(also: the capture point outside both soles at a touchdown by more than viability_margin)",
        choices=("reach", "strict"),
    )
    viability_margin: float = param(
        0.005,
        "m",
        "strict viability: how far outside both soles the capture point may be at touchdown",
        ge=0.0,
    )


@PLANTS.register("lipm")
class LipmPlant(Plant):
    """COM-ZMP model, exact per cycle, ZMP clipped to the support polygon, kinematic feet."""

    Params = LipmParams
    summary = "COM-ZMP model (7)-(9) integrated exactly, kinematic feet, ZMP clipped to support"

    def __init__(self, params: LipmParams, robot: RobotDescription, dt: float) -> None:
        super().__init__(params, robot, dt)
        self._lipm = LipmStepper(robot.zeta, dt)
        self._reach = robot.leg_reach

    def reset(self, T_world_left: Pose2, T_world_right: Pose2) -> Observation:
        self.t = 0.0
        self.left, self.right = T_world_left, T_world_right
        self.z_left = self.z_right = 0.0
        self.contact_left = self.contact_right = True
        poly = support_polygon(self.left, self.right, self.robot.sole)
        cx = sum(p[0] for p in poly) / len(poly)
        cy = sum(p[1] for p in poly) / len(poly)
        self.x, self.y, self.vx, self.vy = cx, cy, 0.0, 0.0
        self.zmp = (cx, cy)
        return self._observe()

    def _observe(self) -> Observation:
        return Observation(
            t=self.t,
            p_world_com=(self.x, self.y, self.robot.com_height),
            v_world_com=(self.vx, self.vy, 0.0),
            T_world_left=self.left,
            T_world_right=self.right,
            z_left=self.z_left,
            z_right=self.z_right,
            contact_left=self.contact_left,
            contact_right=self.contact_right,
            p_world_zmp=self.zmp,
        )

    def push(self, impulse: tuple[float, float], duration: float) -> None:
        self.vx += impulse[0] / self.robot.mass
        self.vy += impulse[1] / self.robot.mass

    def step(self, command: Command, q_targets: np.ndarray | None) -> Observation:
        sole = self.robot.sole
        support = command.phase.support
        if support is not None:
            # single support: the other foot follows the command in the air
            if support.value == 0:
                self.contact_right = False
                self.right, self.z_right = command.T_world_right, command.z_right
            else:
                self.contact_left = False
                self.left, self.z_left = command.T_world_left, command.z_left
        left = self.left if self.contact_left else None
        right = self.right if self.contact_right else None
        poly = support_polygon(left, right, sole)
        zx, zy = project(poly, *command.p_world_zmp)
        self.zmp = (zx, zy)
        self.x, self.vx = self._lipm.step(self.x, self.vx, zx)
        self.y, self.vy = self._lipm.step(self.y, self.vy, zy)
        self.t += self.dt
        if command.touchdown or command.phase is Phase.DOUBLE:
            if not (self.contact_left and self.contact_right):
                self.z_left = self.z_right = 0.0
                self.contact_left = self.contact_right = True
                if polygons_overlap(sole_polygon(self.left, sole), sole_polygon(self.right, sole)):
                    self._fall(self.t, "feet_overlap")
                elif self.params.viability == "strict":
                    both = support_polygon(self.left, self.right, sole)
                    zeta = self._lipm.zeta
                    outside = distance_outside(both, self.x + self.vx / zeta, self.y + self.vy / zeta)
                    if outside > self.params.viability_margin:
                        self._fall(self.t, "capture_point_outside_at_touchdown")
        self._check_fall(poly)
        return self._observe()

    def _check_fall(self, poly) -> None:
        if self.fall.fell:
            return
        reach = self._reach
        if all(math.hypot(self.x - f.x, self.y - f.y) > reach for f in (self.left, self.right)):
            self._fall(self.t, "com_out_of_reach")
            return
        zeta = self._lipm.zeta
        if distance_outside(poly, self.x + self.vx / zeta, self.y + self.vy / zeta) > reach:
            self._fall(self.t, "capture_point_unrecoverable")
