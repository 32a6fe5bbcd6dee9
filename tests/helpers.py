"""Shared test helpers: scenarios with overrides, and scenes with all but some joints locked."""

from __future__ import annotations

import mujoco
import numpy as np

import gyromj
from gyromj.model import build, build_spec

FRICTIONLESS = [
    "platform.bearing_friction=0",
    "platform.bearing_damping=0",
    "gyro1.gimbal_friction=0",
    "gyro1.gimbal_damping=0",
    "gyro2.gimbal_friction=0",
    "gyro2.gimbal_damping=0",
]


def scenario(*overrides: str, name: str = "rest") -> gyromj.Scenario:
    return gyromj.load_scenario(name, list(overrides))


def all_joints(s: gyromj.Scenario) -> list[str]:
    return [j.name for j in build_spec(s).joints]


def scene_with_only(s: gyromj.Scenario, keep: list[str], equilibrium: bool = True) -> gyromj.Scene:
    """The scene with every joint but ``keep`` removed (their bodies welded to their parents)."""
    return build(s, lock=[j for j in all_joints(s) if j not in keep], equilibrium=equilibrium)


def dof(model: mujoco.MjModel, joint: str) -> int:
    return int(model.joint(joint).dofadr[0])


def continuous_jacobians(model: mujoco.MjModel, data: mujoco.MjData, eps: float = 1e-6):
    """d(qacc)/d(qpos) and d(qacc)/d(qvel) by centred differences of mj_forward (hinge/slide joints only)."""
    nv = model.nv
    dq = np.zeros((nv, nv))
    dv = np.zeros((nv, nv))
    q0, v0 = data.qpos.copy(), data.qvel.copy()
    for i in range(nv):
        for sign in (1, -1):
            data.qpos[:] = q0
            data.qvel[:] = v0
            mujoco.mj_integratePos(model, data.qpos, np.eye(nv)[i] * sign * eps, 1.0)
            mujoco.mj_forward(model, data)
            dq[:, i] += sign * data.qacc / (2 * eps)
            data.qpos[:] = q0
            data.qvel[:] = v0 + np.eye(nv)[i] * sign * eps
            mujoco.mj_forward(model, data)
            dv[:, i] += sign * data.qacc / (2 * eps)
    data.qpos[:] = q0
    data.qvel[:] = v0
    mujoco.mj_forward(model, data)
    return dq, dv
