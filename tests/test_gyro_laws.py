"""Each gyroscope against the closed-form laws (docs/sources.md §2), with the platform held still.

H = J_go n_g from the parameter set; inertias about the gimbal axes from the compiled model's
joint-space inertia matrix.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from helpers import FRICTIONLESS, dof, scenario, scene_with_only

GYROS = {
    # gyro: (spin axis in the platform frame, outer gimbal axis, inner gimbal axis)
    1: (np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), np.array([0, 1.0, 0])),
    2: (np.array([0, 1.0, 0]), np.array([0, 0, 1.0]), np.array([1.0, 0, 0])),
}
SPIN_MOTOR_GROUP = 3


def held_gyro(i: int, *overrides: str):
    s = scenario(*overrides)
    scene = scene_with_only(s, [f"gyro{i}_outer", f"gyro{i}_inner", f"gyro{i}_spin"], equilibrium=False)
    gyro = s.gyro1 if i == 1 else s.gyro2
    return scene, gyro


def zero_crossing_frequency(t: np.ndarray, x: np.ndarray) -> float:
    """Frequency [Hz] from the linearly interpolated zero crossings of x(t), a signal centred on zero."""
    idx = np.nonzero(np.signbit(x[:-1]) != np.signbit(x[1:]))[0]
    crossings = t[idx] - x[idx] * (t[idx + 1] - t[idx]) / (x[idx + 1] - x[idx])
    return 1.0 / (2.0 * np.mean(np.diff(crossings)))


@pytest.mark.parametrize("i", [1, 2])
def test_steady_precession_is_m_over_h(i):
    # Coulomb friction off (it would hold the gimbal still below its breakaway torque); viscous damping
    # stays: it changes the steady rate to M / (H + c^2 / H), 3e-6 relative here.
    scene, gyro = held_gyro(i, f"gyro{i}.gimbal_friction=0")
    m = scene.model
    d = scene.make_data()
    torque = 0.01  # N m on the inner gimbal, 2 % of the torquer limit
    d.actuator(f"gyro{i}_inner").ctrl = torque
    spin_axis, outer_axis, inner_axis = GYROS[i]
    h = gyro.rotor_polar_inertia * gyro.spin_rate
    expected = np.cross(h * spin_axis, torque * inner_axis) / h**2  # Omega x H = M with Omega normal to H
    expected_rate = float(expected @ outer_axis)

    mujoco.mj_step(m, d, nstep=2000)  # 0.2 s: let the nutation transient ring down a little
    n = 8000
    rates = np.empty(n)
    for k in range(n):
        mujoco.mj_step(m, d)
        rates[k] = d.qvel[dof(m, f"gyro{i}_outer")]
    # The mean over 0.8 s (about 150 nutation periods) is within 0.5 % of M/H: the nutation ripple left by
    # the damping and an incomplete last period; measured 5.1e-4, 10x margin.
    assert rates.mean() == pytest.approx(expected_rate, rel=5e-3)


@pytest.mark.parametrize("i", [1, 2])
def test_nutation_frequency_decay_and_spin(i):
    scene, gyro = held_gyro(i, *FRICTIONLESS)
    m = scene.model
    m.opt.disableactuator = 1 << SPIN_MOTOR_GROUP  # no axial torque at all
    d = scene.make_data()
    inner, outer, spin = dof(m, f"gyro{i}_inner"), dof(m, f"gyro{i}_outer"), dof(m, f"gyro{i}_spin")
    d.qvel[inner] = 0.01  # rad/s kick
    spin0 = d.qvel[spin]

    n = 10000  # 1 s at 1e-4 s
    t = np.empty(n)
    rate = np.empty(n)
    for k in range(n):
        mujoco.mj_step(m, d)
        t[k] = d.time
        rate[k] = d.qvel[inner]

    # Frequency of H / sqrt(I1 I2), I1 and I2 the compiled inertias about the two gimbal axes: the
    # interpolated zero crossings of about 390 half-periods give it to 1.8e-6 (measured); 1e-5 is 5x.
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    h = gyro.rotor_polar_inertia * gyro.spin_rate
    predicted_hz = h / np.sqrt(full[outer, outer] * full[inner, inner]) / (2 * np.pi)
    assert zero_crossing_frequency(t, rate) == pytest.approx(predicted_hz, rel=1e-5)

    # The amplitude is kept over 1 s with friction off (RK4 at 1e-4 s).
    period = int(round(1 / predicted_hz / m.opt.timestep))
    first = np.abs(rate[: 3 * period]).max()
    last = np.abs(rate[-3 * period :]).max()
    # |change| both ways: the amplitude neither decays nor grows by 0.1 % in 1 s (RK4's error at 1e-4 s
    # is about (w h)^6 / 144 per step, 0.016 %/s at 194 Hz, as measured: 1.6e-4; 1e-3 is 6x; growth would be
    # an unstable integration)
    assert abs(1 - last / first) < 1e-3

    # With no axial torque the rotor's absolute spin is constant; the joint's rate is relative to the inner
    # frame, whose rate along the tilted spin axis (outer rate x inner angle, ~5e-8 rad/s here) is what moves
    # it: measured 3.0e-8 rad/s, 1.2e-11 relative; 1e-10 is 8x.
    assert abs(d.qvel[spin] - spin0) / spin0 < 1e-10
