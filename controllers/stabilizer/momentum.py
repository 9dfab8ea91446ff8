"""The CoP offset of the legs' angular momentum, from the robot's kinematic model.

On a multibody robot the centre of pressure is the LIPM's ZMP of the COM motion plus
``(-dL_y/dt, dL_x/dt) / (m g)``, ``L`` the centroidal angular momentum (mostly the swinging
leg's). A stabilizer that compensates a share of it makes the COM reference follow the
model "COM driven by the CoP minus that offset", so that the CoP, not the point-mass ZMP,
lands on the command.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.arrays import contiguous_index
from controllers.params import ParameterError
from robots import GRAVITY, RobotDescription


class LegMomentum:
    """The CoP offset ``(-dL_y/dt, dL_x/dt) / (m g)`` of the robot's legs.

    ``L`` is the centroidal angular momentum of the URDF model at the measured joint state,
    with the trunk upright and not rotating, rotated by the trunk's yaw; ``dL/dt`` is its
    finite difference over a cycle, low-passed.

    Args:
        robot: description with a URDF and ``joint_names``.
        dt: control cycle [s].
        filter_time: time constant of the low-pass filter on ``dL/dt`` [s].

    Raises:
        ParameterError: the robot has no URDF, or pinocchio is missing.
    """

    def __init__(self, robot: RobotDescription, dt: float, filter_time: float) -> None:
        if robot.urdf is None or not robot.joint_names:
            raise ParameterError(f"momentum_gain > 0 needs a robot with a URDF; {robot.name!r} has none")
        try:
            import pinocchio as pin
        except ImportError as exc:  # pragma: no cover - pinocchio comes with placo
            raise ParameterError("momentum_gain > 0 needs pinocchio: pip install pin") from exc
        self._pin = pin
        # a floating base left at rest with the identity orientation (a fixed-base model
        # would leave the trunk's mass out of the centroidal frame)
        model = pin.buildModelFromUrdf(str(robot.urdf), pin.JointModelFreeFlyer())
        self._model = model
        self._data = model.createData()
        joints = [model.joints[model.getJointId(n)] for n in robot.joint_names]
        self._q_index = contiguous_index([j.idx_q for j in joints])
        self._v_index = contiguous_index([j.idx_v for j in joints])
        self._q = pin.neutral(model)
        self._v = np.zeros(model.nv)
        self._weight = sum(inertia.mass for inertia in self._model.inertias) * GRAVITY
        self._share = min(1.0, dt / filter_time)
        self._dt = dt
        self.reset()

    def reset(self) -> None:
        """Forget the momentum history."""
        self._L: tuple[float, float] | None = None
        self.dLx = self.dLy = 0.0

    def update(self, q_joints: np.ndarray, dq_joints: np.ndarray) -> None:
        """Fold in one cycle's measured joint positions and velocities (``joint_names`` order)."""
        q, v = self._q, self._v
        q[self._q_index] = q_joints
        v[self._v_index] = dq_joints
        Lx, Ly, _ = self._pin.computeCentroidalMomentum(self._model, self._data, q, v).angular.tolist()
        self.fold(Lx, Ly)

    def fold(self, Lx: float, Ly: float) -> None:
        """Fold in one cycle's legs' angular momentum in the trunk's upright frame [kg m^2/s]."""
        if self._L is not None:
            a = self._share
            self.dLx += a * ((Lx - self._L[0]) / self._dt - self.dLx)
            self.dLy += a * ((Ly - self._L[1]) / self._dt - self.dLy)
        self._L = (Lx, Ly)

    def offset(self, yaw: float) -> tuple[float, float]:
        """World CoP offset [m] for a trunk yawed by ``yaw`` [rad]."""
        ox, oy = -self.dLy / self._weight, self.dLx / self._weight
        c, s = math.cos(yaw), math.sin(yaw)
        return c * ox - s * oy, s * ox + c * oy
