"""Shared test helpers: scenarios with overrides, and scenes with all but some joints locked."""

from __future__ import annotations

import mujoco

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
