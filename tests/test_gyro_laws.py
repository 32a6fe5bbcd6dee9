"""Each gyroscope against the closed-form laws (docs/sources.md §2), with the platform held still.

H = J_go n_g from the parameter set; inertias about the gimbal axes from the compiled model's
joint-space inertia matrix.
"""

from __future__ import annotations

import numpy as np
import pytest

from gyromj.accuracy import GATES, free_nutation, precession

from helpers import scenario

GYROS = {
    # gyro: (spin axis in the platform frame, outer gimbal axis, inner gimbal axis)
    1: (np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), np.array([0, 1.0, 0])),
    2: (np.array([0, 1.0, 0]), np.array([0, 0, 1.0]), np.array([1.0, 0, 0])),
}


@pytest.mark.parametrize("i", [1, 2])
def test_steady_precession_is_m_over_h(i):
    # Coulomb friction off (it would hold the gimbal still below its breakaway torque); viscous damping
    # stays: it changes the steady rate to M / (H + c^2 / H), 3e-6 relative here. The closed form is
    # recomputed here from the parameters, not taken from gyromj.accuracy.precession.
    torque = 0.01  # N m on the inner gimbal, 2 % of the torquer limit
    rate, _ = precession(scenario().sim.timestep, i, torque)
    gyro = scenario().gyro1 if i == 1 else scenario().gyro2
    spin_axis, outer_axis, inner_axis = GYROS[i]
    h = gyro.rotor_polar_inertia * gyro.spin_rate
    expected = np.cross(h * spin_axis, torque * inner_axis) / h**2  # Omega x H = M with Omega normal to H
    # The mean over 0.8 s (about 150 nutation periods) is within 0.5 % of M/H: the nutation ripple left by
    # the damping and an incomplete last period; measured 5.1e-4 at 1e-4 s, 4.9e-4 at 1/6 ms, 10x margin.
    assert rate == pytest.approx(float(expected @ outer_axis), rel=5e-3)


@pytest.mark.parametrize("i", [1, 2])
def test_nutation_frequency_decay_and_spin(i):
    # Free nutation for 1 s at the default timestep (gyromj.accuracy.free_nutation, friction and axial
    # torque off). For an oscillation of w, one RK4 step of h multiplies the amplitude by |R(i w h)|, about
    # 1 - (w h)^6 / 144, and lags its phase by about (w h)^5 / 120 (R, RK4's stability function):
    # the engine's error must be that law, and within the accuracy study's gates.
    h = scenario().sim.timestep
    nutation = free_nutation(h, i)
    w_h = 2 * np.pi * nutation["closed_form_hz"] * h

    # Frequency of H / sqrt(I1 I2): the zero crossings' error is RK4's phase lag, -(w h)^4 / 120 relative
    # (1.43e-5 at 1/6 ms), measured within 0.3 % of it at 1/6 ms and 0.7 % at 1e-4 s; 3 % allows the
    # crossings' interpolation and the next term of the series.
    error = nutation["frequency_hz"] / nutation["closed_form_hz"] - 1
    assert error == pytest.approx(-(w_h**4) / 120, rel=0.03)
    assert abs(error) <= GATES["nutation_frequency"].limit

    # The amplitude (from the gimbals' kinetic energy, which the workless gyroscopic coupling keeps) decays
    # by RK4's factor |R(i w h)| a step (R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24), ln|R| / h a second: 0.29 %/s
    # at 1/6 ms. Measured within 6e-6 of it there, 1.4e-3 at 1e-4 s (where the kick's transient is more of
    # the smaller decay); 5e-3 allows that. Growth would be an unstable integration.
    z = 1j * w_h
    rk4_factor = abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)
    change = nutation["amplitude_change_per_s"]
    assert change == pytest.approx(np.log(rk4_factor) / h, rel=5e-3)
    assert abs(change) <= GATES["nutation_amplitude"].limit

    # With no axial torque the rotor's absolute spin is constant; the joint's rate is relative to the inner
    # frame, whose rate along the tilted spin axis (outer rate x inner angle, ~5e-8 rad/s here) is what moves
    # it: measured 3.0e-8 rad/s, 1.2e-11 relative at 1e-4 s and at 1/6 ms; 1e-10 is 8x.
    assert abs(nutation["spin_change"]) < 1e-10
