"""The elastic launcher against closed forms: static sag, natural frequencies, energy conservation."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from gyromj.accuracy import energy_drift, zero_crossing_frequency
from gyromj.names import MISSILES

from helpers import dof, element_stiffness, scenario, scene_with_only, weightless_mount_model

G = 9.81


def tgp_mass(s) -> float:
    pl = s.platform
    gyros = sum(g.rotor_mass + g.inner_frame_mass + g.outer_frame_mass for g in (s.gyro1, s.gyro2))
    return pl.outer_frame_mass + pl.inner_frame_mass + pl.mass + pl.payload_mass + gyros


def turret_mass(s) -> float:
    return s.turret.platform_mass + s.turret.rail_guide_mass + 4 * s.missiles.mass


def test_static_sag_is_supported_weight_over_total_stiffness():
    # From the unloaded nominal pose, with the vehicle held and the gyro platform's joints locked (its
    # slow pendulum modes would keep the pedestal moving), let the launcher settle under gravity. The
    # elements' damping is raised tenfold to settle in a few seconds; it does not enter the static sag.
    s = scenario(
        "sim.integrator='implicit'",
        "sim.timestep=0.0005",
        "sim.ctrl_dt=0.0005",
        "pedestal.mount_damping=[6000, 6000, 6000, 6000]",
        "turret.mount_damping=[25000, 25000, 25000, 25000]",
    )
    joints = ["pedestal_z", "pedestal_pitch", "pedestal_tilt", "turret_z", "turret_pitch", "turret_tilt"]
    scene = scene_with_only(s, joints + [f"{name}_rail" for name in MISSILES], equilibrium=False)
    m = scene.model
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, nstep=12000)  # 6 s with the raised damping
    launcher = [dof(m, j) for j in joints]
    # settled: measured 1.1e-11 m/s (rad/s) after 6 s; 1e-10 is 9x, and leaves the sag's reading untouched
    assert np.abs(d.qvel[launcher]).max() < 1e-10
    pedestal_weight = G * (s.pedestal.mass + turret_mass(s) + tgp_mass(s))
    turret_weight = G * turret_mass(s)
    # The sag at the elements' centroid (their mean compression; equal elements) is W / sum k: the four
    # forces carry the weight whatever the pitch (S_v is not above the centroid, so the turret also pitches
    # a little under its own weight), but for the elements' slight tilt; measured 1.8e-7, 2e-6 is 10x.
    for body, weight, k in (
        ("pedestal", pedestal_weight, s.pedestal.mount_stiffness),
        ("turret", turret_weight, s.turret.mount_stiffness),
    ):
        ids = [m.tendon(f"{body}_mount_{i}").id for i in range(1, 5)]
        compression = m.tendon_lengthspring[ids, 0] - d.ten_length[ids]
        assert compression.mean() == pytest.approx(weight / sum(k), rel=2e-6)


def analytic_frequencies(m, d, body: str, k: list[float]) -> np.ndarray:
    """Frequencies [Hz] of heave/pitch/tilt from K = sum k_i a_i a_i^T (element positions) and the
    compiled mass matrix."""
    stiffness = element_stiffness(m, d, body, k)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    eig = np.linalg.eigvals(np.linalg.solve(full, stiffness))
    return np.sort(np.sqrt(eig.real)) / (2 * np.pi)


def mount_modes(body: str) -> tuple[np.ndarray, np.ndarray]:
    """(engine, analytic) heave/pitch/tilt frequencies [Hz] of one body with the others locked, gravity
    and damping off (gravity adds a pendulum term -m g h to the pitch and tilt stiffness, a separate
    effect)."""
    s = scenario(f"{body}.mount_damping=[0, 0, 0, 0]")
    _, m, d, a = weightless_mount_model(s, body)
    engine = np.sort(np.abs(np.linalg.eigvals(a).imag))[::2] / (2 * np.pi)
    return engine, analytic_frequencies(m, d, body, getattr(s, body).mount_stiffness)


@pytest.mark.parametrize("body", ["pedestal", "turret"])
def test_mount_frequencies_match_the_analytic_values(body):
    engine, analytic = mount_modes(body)
    # the engine's centred-difference A against K from the element positions (same compiled mass matrix):
    # linear springs, measured 3.7e-8; 3e-7 is 8x
    np.testing.assert_allclose(engine, analytic, rtol=3e-7)


def test_pedestal_heave_free_vibration_has_the_closed_form_period():
    # Time domain: pedestal heave alone, f = sqrt(sum k / m) / 2 pi with m the mass it carries.
    s = scenario("pedestal.mount_damping=[0, 0, 0, 0]")
    scene = scene_with_only(s, ["pedestal_z"], equilibrium=False)
    m = scene.model
    m.opt.gravity[:] = 0
    d = mujoco.MjData(m)
    d.joint("pedestal_z").qpos = 1e-3
    n = int(round(2.0 / m.opt.timestep))  # 2 s, about 7.5 periods
    t, z = np.empty(n), np.empty(n)
    for i in range(n):
        mujoco.mj_step(m, d)
        t[i], z[i] = d.time, d.joint("pedestal_z").qpos[0]
    carried = s.pedestal.mass + turret_mass(s) + tgp_mass(s)
    expected = np.sqrt(sum(s.pedestal.mount_stiffness) / carried) / (2 * np.pi)
    # interpolated zero crossings of an RK4 linear oscillator: measured 1.4e-10 at 1e-4 s, 2.2e-10 at 1/6 ms
    # (the crossings' interpolation, not RK4's (w h)^4 / 120 = 4e-13); 2e-9 is 9x
    assert zero_crossing_frequency(t, z) == pytest.approx(expected, rel=2e-9)


def test_free_vibration_conserves_energy():
    # Damping, friction and actuation off, rotors still, vehicle at rest, missiles held rigidly (their
    # latch is a soft, dissipative constraint); energy measured from the static equilibrium, the launcher
    # displaced by 1 mm / 1 mrad in each of its six mount DOFs (gyromj.accuracy.energy_drift, sampled
    # every 1 ms over 2 s). RK4 conserves the energy of this undamped vibration to 1.3e-8 of it at 1/6 ms
    # (measured; 1.6e-9 at 1e-4 s, in the ratio of RK4's h^4); 1e-7 is 8x.
    # Round-off of the total (1.6e5 J) is 3e-12 of the vibration's 11.7 J: far below.
    assert energy_drift(scenario().sim.timestep) < 1e-7
