"""The engine's continuous linearisation against the analytic gyroscope model."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import gyromj
from gyromj.controllers.linearize import linearize

from helpers import scenario, scene_with_only
from test_gyro_laws import GYROS


@pytest.mark.parametrize("i", [1, 2])
def test_single_gyro_matches_the_analytic_model(i):
    s = scenario()
    g = s.gyro1 if i == 1 else s.gyro2
    scene = scene_with_only(s, [f"gyro{i}_outer", f"gyro{i}_inner", f"gyro{i}_spin"], equilibrium=False)
    lin = linearize(scene, joints=[f"gyro{i}_outer", f"gyro{i}_inner"], actuators=[f"gyro{i}_outer", f"gyro{i}_inner"])
    m = scene.model
    d = scene.make_data()
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    outer, inner = m.joint(f"gyro{i}_outer").dofadr[0], m.joint(f"gyro{i}_inner").dofadr[0]
    i1, i2 = full[outer, outer], full[inner, inner]  # compiled inertias about the two gimbal axes
    spin, a_axis, b_axis = GYROS[i]
    h = g.rotor_polar_inertia * g.spin_rate
    c = g.gimbal_damping
    # Small rotations a, b tilt the rotor axis to s + a (a_axis x s) + b (b_axis x s); the rate of its
    # angular momentum H s' is the gyroscopic torque: I1 a'' = M1 - c a' - H b' ((b x s).a), and
    # I2 b'' = M2 - c b' - H a' ((a x s).b).
    k_ab = h * np.dot(np.cross(b_axis, spin), a_axis)
    k_ba = h * np.dot(np.cross(a_axis, spin), b_axis)
    expected_a = np.array(
        [
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [0, 0, -c / i1, -k_ab / i1],
            [0, 0, -k_ba / i2, -c / i2],
        ]
    )
    expected_b = np.array([[0, 0], [0, 0], [1 / i1, 0], [0, 1 / i2]])
    # The engine's coupling is J_go n_g: the centred differences (eps_velocity 1e-2 rad/s) of a term linear
    # in the rates; measured 8e-8 relative, 1e-6 is 12x
    assert abs(lin.A[2, 3]) * i1 == pytest.approx(h, rel=1e-6)
    assert abs(lin.A[3, 2]) * i2 == pytest.approx(h, rel=1e-6)
    nonzero = expected_a != 0
    # measured 2.9e-6 (the damping entries: the rate differences also see the frames' quadratic rate terms);
    # 2e-5 is 7x
    np.testing.assert_allclose(lin.A[nonzero], expected_a[nonzero], rtol=2e-5)
    # the angle terms the analytic model omits: measured 0.019 1/s^2, 1.1e-5 of the largest entry; 1e-4 is 9x
    np.testing.assert_allclose(lin.A[~nonzero], 0.0, atol=1e-4 * np.abs(expected_a).max())
    # B is the inverse gimbal inertia, linear in the control: exact but for round-off (measured 1.5e-16 and 0)
    np.testing.assert_allclose(lin.B[expected_b != 0], expected_b[expected_b != 0], rtol=1e-10)
    np.testing.assert_allclose(lin.B[expected_b == 0], 0.0, atol=1e-10 * np.abs(expected_b).max())
    # Its nutation: the oscillatory eigenvalue pair at H / sqrt(I1 I2). The damping lowers it by 2.2e-7
    # (the damped analytic pair), the engine's differences move it by 5e-8: measured 2.3e-7, 1e-6 is 4x.
    nutation = np.abs(np.linalg.eigvals(lin.A).imag).max()
    assert nutation == pytest.approx(h / np.sqrt(i1 * i2), rel=1e-6)


def test_api_returns_a_named_statespace_without_the_spin_states():
    sys = gyromj.linearize(scenario())
    assert "gyro1_spin" not in sys.state_labels and "gyro1_inner_rate" in sys.state_labels
    assert list(sys.input_labels) == [
        "platform_yaw", "platform_pitch", "platform_roll", "gyro1_outer", "gyro1_inner", "gyro2_outer", "gyro2_inner"
    ]  # fmt: skip
    assert sys.nstates == 2 * 24 and sys.isctime()


def test_platform_model_api_has_motors_then_base_motion_as_inputs():
    plant = gyromj.linearize_platform(scenario())
    assert plant.nstates == 14 and plant.ninputs == 7 + 9
    assert plant.input_labels[:3] == ["platform_yaw", "platform_pitch", "platform_roll"]
    assert "pedestal_pitch_rate" in plant.input_labels
