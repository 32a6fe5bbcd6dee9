"""Print the scene's closed-form checks as measured figures (the numbers docs/design.md quotes).

Run from the repository root: .venv/bin/python scripts/physics_figures.py
The same measurements are asserted, with their tolerances, by tests/test_gyro_laws.py and tests/test_mounts.py.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from helpers import FRICTIONLESS, dof  # noqa: E402
from test_gyro_laws import GYROS, SPIN_MOTOR_GROUP, held_gyro, zero_crossing_frequency  # noqa: E402
from test_mounts import mount_modes  # noqa: E402


def gyro_figures(i: int) -> None:
    scene, gyro = held_gyro(i, f"gyro{i}.gimbal_friction=0")
    m, d = scene.model, scene.make_data()
    d.actuator(f"gyro{i}_inner").ctrl = 0.01
    spin, outer_axis, inner_axis = GYROS[i]
    h = gyro.rotor_polar_inertia * gyro.spin_rate
    expected = float(np.cross(h * spin, 0.01 * inner_axis) @ outer_axis) / h**2
    mujoco.mj_step(m, d, nstep=2000)
    rates = []
    for _ in range(8000):
        mujoco.mj_step(m, d)
        rates.append(d.qvel[dof(m, f"gyro{i}_outer")])
    print(f"gyro {i}: precession {np.mean(rates):.6f} rad/s, M/H {expected:.6f}, ratio {np.mean(rates) / expected:.5f}")

    scene, gyro = held_gyro(i, *FRICTIONLESS)
    m = scene.model
    m.opt.disableactuator = 1 << SPIN_MOTOR_GROUP
    d = scene.make_data()
    inner, outer, spin_dof = dof(m, f"gyro{i}_inner"), dof(m, f"gyro{i}_outer"), dof(m, f"gyro{i}_spin")
    d.qvel[inner] = 0.01
    spin0 = d.qvel[spin_dof]
    t, r = np.empty(10000), np.empty(10000)
    for k in range(10000):
        mujoco.mj_step(m, d)
        t[k], r[k] = d.time, d.qvel[inner]
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    predicted = h / np.sqrt(full[outer, outer] * full[inner, inner]) / (2 * np.pi)
    period = int(round(1 / predicted / m.opt.timestep))
    decay = 1 - np.abs(r[-3 * period :]).max() / np.abs(r[: 3 * period]).max()
    print(
        f"gyro {i}: nutation {zero_crossing_frequency(t, r):.2f} Hz, H/sqrt(I1 I2) {predicted:.2f} Hz; "
        f"amplitude decay over 1 s {100 * decay:.3f} %; spin drift {abs(d.qvel[spin_dof] - spin0) / spin0:.1e}"
    )


def mount_figures(body: str) -> None:
    engine, analytic = mount_modes(body)
    print(f"{body} (others locked): modes {np.round(engine, 3)} Hz, analytic {np.round(analytic, 3)} Hz")


def main() -> int:
    argparse.ArgumentParser(description=__doc__).parse_args()
    for i in (1, 2):
        gyro_figures(i)
    for body in ("pedestal", "turret"):
        mount_figures(body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
