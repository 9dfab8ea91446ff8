"""The step response of one joint servo in PyBullet and in MuJoCo, and the MuJoCo gains that match it.

The robot hangs with its base fixed in the knee-bent standing posture; at t = 0 the target of
one joint (the left knee by default) steps by ``--step`` rad while the others hold. PyBullet's
servo is the ``pybullet`` plant's (``POSITION_CONTROL``, its position and velocity gains, the
URDF effort as the torque limit); MuJoCo's is the ``mujoco`` plant's PD
``kp (q_t - q) + kv (qd_t - qd)``, clamped to the same effort; each plant's gains are those
of its profile for the robot (``pybullet-g1`` sets G1's velocity gain). Printed: each response's rise
time (10 to 90 %), overshoot and 2 % settling time, and, with ``--fit``, the (kp, kv) of a
grid whose response is closest to PyBullet's (RMS over the window), at the plant's joint
armature. The ``mujoco`` plant's default (kp 3000, kv 10, armature 0.005 kg m^2) is the
closest among the settings under which the robot walks: a stiffer servo on a lighter
armature matches PyBullet's step better but chatters on the floor and falls
(``docs/design/mujoco.md``).

    python benchmarks/servo_step.py [--robot mighty|g1] [--joint NAME] [--step 0.2] [--fit]
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from robots import get_robot
from workbench.quiet import silenced_fds

WINDOW = 0.25  # [s]
# any scenario: only the plant's settings are read
SCENARIO = ("scenario.duration=1", "scenario.goals=[{t=0,x=0,y=0,yaw=0}]")


def plant_params(robot, plant: str):
    """The plant's parameters under its profile for ``robot`` (the servo gains the runs use)."""
    from workbench.config import load_config

    config = load_config(None, [f"robot.kind={robot.name}", f"plant.kind={plant}", *SCENARIO])
    return config.plant.params


def pybullet_response(robot, joint: str, step: float, dt: float = 0.001) -> np.ndarray:
    """The joint's angle [rad] over the window after its target steps, in PyBullet."""
    with silenced_fds():
        import pybullet as pb

        cid = pb.connect(pb.DIRECT)
    try:
        params = plant_params(robot, "pybullet")
        pb.setGravity(0, 0, -9.81, physicsClientId=cid)
        pb.setTimeStep(dt, physicsClientId=cid)
        pb.setPhysicsEngineParameter(numSolverIterations=params.solver_iterations, physicsClientId=cid)
        with silenced_fds():
            body = pb.loadURDF(
                str(robot.urdf), [0, 0, 1.0], flags=pb.URDF_USE_INERTIA_FROM_FILE, useFixedBase=True,
                physicsClientId=cid,
            )  # fmt: skip
        index = {pb.getJointInfo(body, j, physicsClientId=cid)[1].decode(): j
                 for j in range(pb.getNumJoints(body, physicsClientId=cid))}  # fmt: skip
        joints = [index[n] for n in robot.joint_names]
        q0 = list(robot.q_initial)
        for j, q in zip(joints, q0, strict=True):
            pb.resetJointState(body, j, q, 0.0, physicsClientId=cid)
        n = len(joints)
        pb.setJointMotorControlArray(
            body,
            joints,
            pb.VELOCITY_CONTROL,
            targetVelocities=[0.0] * n,
            forces=[0.0] * n,
            physicsClientId=cid,
        )
        efforts = [pb.getJointInfo(body, j, physicsClientId=cid)[10] for j in joints]
        target = list(q0)
        k = robot.joint_names.index(joint)
        target[k] += step
        out = []
        for _ in range(int(round(WINDOW / dt))):
            pb.setJointMotorControlArray(
                body, joints, pb.POSITION_CONTROL, targetPositions=target, targetVelocities=[0.0] * n,
                forces=efforts, positionGains=[params.position_gain] * n,
                velocityGains=[params.velocity_gain] * n, physicsClientId=cid,
            )  # fmt: skip
            pb.stepSimulation(physicsClientId=cid)
            out.append(pb.getJointState(body, joints[k], physicsClientId=cid)[0])
        return np.array(out) - q0[k]
    finally:
        with silenced_fds():
            pb.disconnect(physicsClientId=cid)


def mujoco_response(robot, joint: str, step: float, kp: float, kv: float, dt: float = 0.001) -> np.ndarray:
    """The joint's angle [rad] over the window after its target steps, in MuJoCo."""
    import mujoco

    from workbench.plants.mujoco_plant import mjcf_from_urdf, root_body

    params = dataclasses.replace(plant_params(robot, "mujoco"), dt=dt, position_gain=kp, velocity_gain=kv)
    model = mujoco.MjModel.from_xml_string(mjcf_from_urdf(robot, params, fixed_base=True))
    data = mujoco.MjData(model)
    q_adr = [model.joint(n).qposadr[0] for n in robot.joint_names]
    q0 = np.array(robot.q_initial)
    data.qpos[q_adr] = q0
    n = len(q_adr)
    target = q0.copy()
    k = robot.joint_names.index(joint)
    target[k] += step
    data.ctrl[0 : 2 * n : 2] = target
    data.ctrl[1 : 2 * n : 2] = 0.0
    model.body_pos[root_body(model)] = (0.0, 0.0, 1.0)
    mujoco.mj_forward(model, data)
    out = []
    for _ in range(int(round(WINDOW / dt))):
        mujoco.mj_step(model, data)
        out.append(data.qpos[q_adr[k]])
    return np.array(out) - q0[k]


def describe(response: np.ndarray, step: float, dt: float = 0.001) -> str:
    """Rise time (10-90 %), overshoot and 2 % settling time of a step response."""
    r = response / step
    t10 = np.argmax(r >= 0.1) * dt
    t90 = np.argmax(r >= 0.9) * dt if np.any(r >= 0.9) else math.nan
    overshoot = max(0.0, float(r.max()) - 1.0)
    outside = np.flatnonzero(np.abs(r - 1.0) > 0.02)
    settle = (outside[-1] + 1) * dt if outside.size else 0.0
    rise = 1e3 * (t90 - t10)
    return f"rise {rise:5.1f} ms, overshoot {100 * overshoot:5.1f} %, settles in {1e3 * settle:6.1f} ms"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="mighty")
    parser.add_argument("--joint", default=None, help="joint name (default: the robot's first knee)")
    parser.add_argument("--step", type=float, default=0.2, help="step of the target [rad]")
    parser.add_argument("--fit", action="store_true", help="search the MuJoCo gains closest to PyBullet")
    args = parser.parse_args()
    robot = get_robot(args.robot)
    joint = args.joint or next((n for n in robot.joint_names if "knee" in n), robot.joint_names[0])
    if joint not in robot.joint_names:
        valid = ", ".join(robot.joint_names)
        raise SystemExit(f"--joint {joint!r}: not a driven joint of {robot.name}; valid: {valid}")
    ref = pybullet_response(robot, joint, args.step)
    print(f"{args.robot} {joint}, target step {args.step} rad, {WINDOW} s window:")
    print(f"  pybullet (POSITION_CONTROL)   {describe(ref, args.step)}")
    default = plant_params(robot, "mujoco")
    mj = mujoco_response(robot, joint, args.step, default.position_gain, default.velocity_gain)
    rms = float(np.sqrt(np.mean((mj - ref) ** 2)))
    print(
        f"  mujoco kp {default.position_gain:g}, kv {default.velocity_gain:g} (its profile's)"
        f" {describe(mj, args.step)}; RMS to pybullet {1e3 * rms:.2f} mrad"
    )
    if args.fit:
        best = None
        for kp in (100, 300, 1000, 2000, 3000, 5000, 10000, 20000, 50000):
            for kv in (1, 3, 5, 10, 20, 30, 50, 100, 200):
                mj = mujoco_response(robot, joint, args.step, kp, kv)
                rms = float(np.sqrt(np.mean((mj - ref) ** 2)))
                if best is None or rms < best[0]:
                    best = (rms, kp, kv, mj)
        rms, kp, kv, mj = best
        print(
            f"  mujoco kp {kp:g}, kv {kv:g} (closest)  {describe(mj, args.step)};"
            f" RMS to pybullet {1e3 * rms:.2f} mrad"
        )


if __name__ == "__main__":
    main()
