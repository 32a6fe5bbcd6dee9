"""Shared test helpers: scenarios with overrides, and scenes with all but some joints locked."""

from __future__ import annotations

import mujoco
import numpy as np

import gyromj
from gyromj.accuracy import FRICTIONLESS as ACCURACY_FRICTIONLESS
from gyromj.model import build, build_spec

# the gyro platform's friction and damping off (gyromj.accuracy's, which the study uses)
FRICTIONLESS = list(ACCURACY_FRICTIONLESS)


def scenario(*overrides: str, name: str = "rest") -> gyromj.Scenario:
    return gyromj.load_scenario(name, list(overrides))


def all_joints(s: gyromj.Scenario) -> list[str]:
    return [j.name for j in build_spec(s).joints]


def scene_with_only(s: gyromj.Scenario, keep: list[str], equilibrium: bool = True) -> gyromj.Scene:
    """The scene with every joint but ``keep`` removed (their bodies welded to their parents)."""
    return build(s, lock=[j for j in all_joints(s) if j not in keep], equilibrium=equilibrium)


def dof(model: mujoco.MjModel, joint: str) -> int:
    return int(model.joint(joint).dofadr[0])


def element_stiffness(model: mujoco.MjModel, data: mujoco.MjData, body: str, k: list[float]) -> np.ndarray:
    """Closed-form heave/pitch/tilt stiffness (3, 3) of a body's four vertical elements: element i at
    (x_i, y_i) from the joint axes stretches by dz - x_i dtheta + y_i dphi, so K = sum k_i a_i a_i^T."""
    origin = data.xpos[model.body(body).id]
    stiffness = np.zeros((3, 3))
    for i in range(4):
        x, y = (data.site(f"{body}_mount_{i + 1}").xpos - origin)[:2]
        arm = np.array([1.0, -x, y])
        stiffness += k[i] * np.outer(arm, arm)
    return stiffness


def weightless_mount_model(s: gyromj.Scenario, body: str):
    """One body free on its mount elements (z, pitch, tilt), everything else locked, gravity off, at the
    unloaded nominal pose: (scene, model, data, the engine's A of those three DOFs)."""
    from gyromj.controllers.linearize import linearize

    joints = [f"{body}_z", f"{body}_pitch", f"{body}_tilt"]
    scene = scene_with_only(s, joints, equilibrium=False)
    m = scene.model
    m.opt.gravity[:] = 0
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return scene, m, d, linearize(scene, data=d, joints=joints, actuators=[]).A


def _read_and_wait(payload: bytes) -> None:
    import time

    time.sleep(60)


def spawn_a_slow_child(marker: str, size: int) -> None:
    """A worker's task that starts a child of its own with a large start-up payload (as a companion run
    starts its log writer), after touching marker: the child is still reading it for a while."""
    import multiprocessing
    from pathlib import Path

    context = multiprocessing.get_context("spawn")
    child = context.Process(target=_read_and_wait, args=(b"x" * size,))
    Path(marker).touch()
    child.start()
    child.join()
