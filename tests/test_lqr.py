"""LQR design against closed forms and residuals, and on the gyro platform's engine linearisation."""

from __future__ import annotations

import numpy as np
import pytest

from gyromj.controllers.linearize import controlled_subsystem
from gyromj.controllers.lqr import DesignError, design, initial_weights
from gyromj.model import build

from helpers import scenario

DOUBLE_INTEGRATOR = (np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]))


def test_double_integrator_gain_is_one_and_root_three():
    a, b = DOUBLE_INTEGRATOR
    gains = design(a, b, np.eye(2), np.eye(1), ctrl_dt=1e-3, method="continuous")
    np.testing.assert_allclose(gains.K, [[1.0, np.sqrt(3.0)]], rtol=1e-12)  # round-off: 9e-16 measured
    # The Riccati residual vanishes at P (entries ~1): round-off, 1.8e-15 measured.
    p = gains.P
    residual = a.T @ p + p @ a - p @ b @ b.T @ p + np.eye(2)
    np.testing.assert_allclose(residual, 0.0, atol=1e-12)


def test_the_papers_riccati_form_is_the_standard_one_with_half_r():
    a, b = DOUBLE_INTEGRATOR
    q, r = np.eye(2), 2.0 * np.eye(1)
    paper = design(a, b, q, r, ctrl_dt=1e-3, method="paper")
    p = paper.P
    # (5.6) as printed: A'P + PA - 2 P B R^-1 B'P + Q = 0, and K = R^-1 B'P (5.5); each to round-off
    # (measured 1.8e-15, 0 and 0)
    np.testing.assert_allclose(a.T @ p + p @ a - 2 * p @ b @ np.linalg.inv(r) @ b.T @ p + q, 0.0, atol=1e-12)
    np.testing.assert_allclose(paper.K, np.linalg.inv(r) @ b.T @ p, rtol=1e-12)
    standard = design(a, b, q, r / 2, ctrl_dt=1e-3, method="continuous")
    np.testing.assert_allclose(paper.K, standard.K / 2, rtol=1e-12)


def test_discrete_design_satisfies_the_dare_and_is_stable():
    import control

    a, b = DOUBLE_INTEGRATOR
    gains = design(a, b, np.eye(2), np.eye(1), ctrl_dt=0.01)
    sampled = control.c2d(control.ss(a, b, np.eye(2), 0), 0.01)
    ad, bd, p = sampled.A, sampled.B, gains.P
    residual = ad.T @ p @ ad - p - ad.T @ p @ bd @ np.linalg.solve(1 + bd.T @ p @ bd, bd.T @ p @ ad) + np.eye(2)
    # round-off: P's entries are ~170 here, the residual 1.8e-13 (measured); 1e-11 is 55x (LAPACK's order of
    # operations differs between builds)
    np.testing.assert_allclose(residual, 0.0, atol=1e-11)
    # stable, checked from the sampled model here rather than from the design's own figure (the unit circle
    # is the criterion; spectral radius 0.991 measured)
    assert np.abs(np.linalg.eigvals(ad - bd @ gains.K)).max() < 1


def test_the_simulated_cost_of_the_continuous_lqr_is_x0_p_x0():
    # dm_control's lqr test: the closed loop from x0 costs J = x0' P x0 (integrated here to 30 s; the poles'
    # real part, -1.31, leaves e^-39 of the state by then: the tail is far below the tolerance)
    from scipy.integrate import solve_ivp

    a, b = DOUBLE_INTEGRATOR
    q, r = np.diag([2.0, 0.5]), np.array([[0.3]])
    gains = design(a, b, q, r, ctrl_dt=1e-3, method="continuous")
    k = gains.K

    def flow(_, z):
        x = z[:2]
        u = -k @ x
        return np.concatenate([(a - b @ k) @ x, [x @ q @ x + u @ r @ u]])

    x0 = np.array([0.7, -0.2])
    end = solve_ivp(flow, (0.0, 30.0), np.concatenate([x0, [0.0]]), rtol=1e-10, atol=1e-12).y[:, -1]
    # solve_ivp at rtol 1e-10: measured 9e-12; 1e-9 is the integrator's tolerance with 10x to spare
    assert end[2] == pytest.approx(x0 @ gains.P @ x0, rel=1e-9)


def test_bad_weights_are_errors():
    a, b = DOUBLE_INTEGRATOR
    with pytest.raises(DesignError, match="R must be positive definite"):
        design(a, b, np.eye(2), np.zeros((1, 1)), ctrl_dt=1e-3)
    with pytest.raises(DesignError, match="Q must be positive semi-definite"):
        design(a, b, -np.eye(2), np.eye(1), ctrl_dt=1e-3)
    with pytest.raises(DesignError, match="x_max and u_max must be > 0"):
        initial_weights([0.1, 0.0], [1.0])


@pytest.fixture(scope="module")
def platform_model():
    return controlled_subsystem(build(scenario()))


def test_platform_lqr_stabilises_the_sampled_loop_with_the_nutation_modes(platform_model):
    lin = platform_model
    nutation = np.abs(np.linalg.eigvals(lin.A).imag).max()
    assert nutation / (2 * np.pi) > 150  # the 194 Hz nutation (measured 194.4) is in the model checked
    x_max = np.array([0.35] * 4 + [0.05] * 3 + [1.0] * 4 + [0.5] * 3)
    u_max = np.array([5.0] * 3 + [0.5] * 4)
    q, r = initial_weights(x_max, u_max)
    import control

    for method, ctrl_dt in (("discrete", 1e-3), ("paper", 1e-3), ("continuous", 5e-4)):
        gains = design(lin.A, lin.B, q, r, ctrl_dt=ctrl_dt, method=method)
        # the zero-order-hold loop, sampled here from the engine's model rather than taken from the design;
        # the criteria are the unit circle and the left half-plane (spectral radius 0.9987-0.9994 measured)
        sampled = control.c2d(control.ss(lin.A, lin.B, np.eye(len(lin.A)), 0), ctrl_dt)
        assert np.abs(np.linalg.eigvals(sampled.A - sampled.B @ gains.K)).max() < 1, method
        assert np.all(np.linalg.eigvals(lin.A - lin.B @ gains.K).real < 0), method
    # The continuous design is stable in continuous time, yet sampled at 1 kHz it destabilises the
    # nutation (spectral radius 1.45 measured): it is refused, which is why discrete is the default.
    with pytest.raises(DesignError, match="does not stabilise the loop sampled at 0.001 s"):
        design(lin.A, lin.B, q, r, ctrl_dt=1e-3, method="continuous")
