"""The paper's linear model of the gyro platform (Koruba, Dziopa & Krzysztofik 2010, eqs. 4.1-4.2), as a
state-space system built directly from the parameter set. This module does not use MuJoCo.

Small angles, the base at rest, V_p = 0, gravity and friction off: M q'' + G q' = u, with
q = the joints of ``SUBSYSTEM_JOINTS`` (gyro 1 inner b1 about y, gyro 1 outer a1 about z, gyro 2 outer a2
about z, gyro 2 inner b2 about x, platform roll phi, pitch theta, yaw psi: the joints' own angles, positive
about +x, +y, +z) and u the seven correction motors on those joints. The paper's angles are
psi_g1 = b1, theta_g1 = -a1, psi_g2 = -a2, theta_g2 = b2 (and phi_p, theta_p, psi_p).

Each rotor's spin axis turns with the rotation vector r of its housing (platform angle + gimbal angle):
e1 = (1, psi + a1, -(theta + b1)) for gyro 1, e2 = (-(psi + a2), 1, phi + b2) for gyro 2, so the torque it
needs is d(H e)/dt + J_gk (transverse angular acceleration). The joint equations are the torques of the
bodies beyond each joint about its axis. Written out (H_i = J_go n_gi):

  b1:  J_gk (theta'' + b1'') + H1 (psi' + a1')                     = M_b1   (paper: 3rd of 4.1)
  a1:  J_gk (psi'' + a1'')   - H1 (theta' + b1')                   = M_a1   (1st of 4.1, times -1)
  a2:  J_gk (psi'' + a2'')   + H2 (phi' + b2')                     = M_a2   (4th of 4.1, corrected)
  b2:  J_gk (phi'' + b2'')   - H2 (psi' + a2')                     = M_b2   (2nd of 4.1)
  phi: (I_x + J_go + J_gk) phi'' + J_gk b2'' - H2 (psi' + a2')     = M_phi  (1st of 4.2, corrected)
  theta: (I_y + J_go + J_gk) theta'' + J_gk b1'' + H1 (psi' + a1') = M_theta (2nd of 4.2)
  psi: (I_z + 2 J_gk) psi'' + J_gk (a1'' + a2'') - H1 (theta' + b1') + H2 (phi' + b2') = M_psi (3rd of 4.2)

with I_x = J_xp + m_p l_p^2 + sum m_gi l_gi^2 (the platform, its payload and the gyros' masses about the
centre of rotation), I_y = J_yrw + J_yp + m_p l_p^2, I_z = J_zrz + J_zrw + J_zp + sum m_gi l_gi^2. The
gyros' frames are massless (the paper's assumption); the J_go terms are the rotors' polar inertia, which
turns with the platform about the spin axis when the spin motor holds the rotor's speed relative to its
housing (the paper leaves them out). docs/design.md, "The paper's linear model", lists every departure from
the printed equations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gyromj.scenario import Scenario

JOINTS = ("gyro1_inner", "gyro1_outer", "gyro2_outer", "gyro2_inner", "platform_roll", "platform_pitch", "platform_yaw")
MOTORS = ("platform_yaw", "platform_pitch", "platform_roll", "gyro1_outer", "gyro1_inner", "gyro2_outer", "gyro2_inner")


@dataclass(frozen=True)
class PaperModel:
    """dx/dt = A x + B u, x = [angles of JOINTS, their rates], u = the motors in MOTORS order."""

    A: np.ndarray
    B: np.ndarray
    M: np.ndarray
    G: np.ndarray


def _point_mass_inertia(mass: float, position) -> np.ndarray:
    p = np.asarray(position, dtype=float)
    return mass * (p @ p * np.eye(3) - np.outer(p, p))


def platform_inertia(s: Scenario) -> np.ndarray:
    """The roll body's inertia about the centre of rotation: platform (CoM l_p below), payload, and the two
    gyros' masses (rotor, frames) at their centres; the rotors' own inertia is not in it (kept apart)."""
    pl = s.platform
    inertia = np.diag(pl.inertia) + _point_mass_inertia(pl.mass, [0.0, 0.0, -pl.imbalance])
    inertia += np.diag(pl.payload_inertia) + _point_mass_inertia(pl.payload_mass, pl.payload_position)
    for g, position in ((s.gyro1, pl.gyro1_position), (s.gyro2, pl.gyro2_position)):
        inertia += _point_mass_inertia(g.rotor_mass + g.inner_frame_mass + g.outer_frame_mass, position)
    return inertia


def paper_model(s: Scenario) -> PaperModel:
    """The paper's model of scenario ``s``'s gyro platform (see the module's docstring)."""
    g1, g2, pl = s.gyro1, s.gyro2, s.platform
    if not np.isclose(g1.rotor_equatorial_inertia, g2.rotor_equatorial_inertia):
        raise ValueError("the paper's model has one J_gk: gyro1 and gyro2 rotor_equatorial_inertia must match")
    jgk = g1.rotor_equatorial_inertia
    jgo1, jgo2 = g1.rotor_polar_inertia, g2.rotor_polar_inertia
    h1, h2 = jgo1 * g1.spin_rate, jgo2 * g2.spin_rate
    ip = platform_inertia(s)
    ix = ip[0, 0]
    iy = ip[1, 1] + pl.inner_frame_inertia[1]
    iz = ip[2, 2] + pl.inner_frame_inertia[2] + pl.outer_frame_inertia[2]
    b1, a1, a2, b2, phi, theta, psi = range(7)
    m = np.zeros((7, 7))
    gyro = np.zeros((7, 7))

    def rotor(row: int, cols: tuple[int, ...], value: float) -> None:
        for c in cols:
            m[row, c] += value

    rotor(b1, (b1, theta), jgk)
    rotor(a1, (a1, psi), jgk)
    rotor(a2, (a2, psi), jgk)
    rotor(b2, (b2, phi), jgk)
    m[phi, phi] = ix + jgo1 + jgk
    m[phi, b2] = jgk
    m[theta, theta] = iy + jgo2 + jgk
    m[theta, b1] = jgk
    m[psi, psi] = iz + 2 * jgk
    m[psi, a1] = m[psi, a2] = jgk
    # gyroscopic terms (skew-symmetric)
    for row, col, value in (
        (b1, a1, h1), (b1, psi, h1), (a1, b1, -h1), (a1, theta, -h1),
        (a2, b2, h2), (a2, phi, h2), (b2, a2, -h2), (b2, psi, -h2),
        (phi, psi, -h2), (phi, a2, -h2), (theta, psi, h1), (theta, a1, h1),
        (psi, theta, -h1), (psi, b1, -h1), (psi, phi, h2), (psi, b2, h2),
    ):  # fmt: skip
        gyro[row, col] += value
    m_inv = np.linalg.inv(m)
    inputs = np.zeros((7, 7))
    for k, motor in enumerate(MOTORS):
        inputs[JOINTS.index(motor), k] = 1.0
    a = np.block([[np.zeros((7, 7)), np.eye(7)], [np.zeros((7, 7)), -m_inv @ gyro]])
    b = np.vstack([np.zeros((7, 7)), m_inv @ inputs])
    return PaperModel(A=a, B=b, M=m, G=gyro)


def scaled_difference(a1: np.ndarray, a2: np.ndarray, b1: np.ndarray, b2: np.ndarray, x_max, u_max, floor=1e-9):
    """Entry-by-entry relative differences of two (A, B) pairs after scaling rows by 1/x_max and columns by
    x_max (A) or u_max (B): |1 - 2/1| at the entries where either is above ``floor`` of its matrix's largest
    scaled entry. Returns (largest relative difference, {(matrix, row, col): relative difference})."""
    x_max, u_max = np.asarray(x_max, float), np.asarray(u_max, float)
    out = {}
    for name, p, q, cols in (("A", a1, a2, x_max), ("B", b1, b2, u_max)):
        sp = p * cols[None, :] / x_max[:, None]
        sq = q * cols[None, :] / x_max[:, None]
        scale = max(np.abs(sp).max(), np.abs(sq).max())
        for i, j in zip(*np.nonzero((np.abs(sp) > floor * scale) | (np.abs(sq) > floor * scale))):
            out[(name, int(i), int(j))] = float(abs(sp[i, j] - sq[i, j]) / max(abs(sq[i, j]), abs(sp[i, j])))
    return (max(out.values()) if out else 0.0), out


# The paper's configuration: the gyros' frames negligibly light, the base at rest and level, V_p = 0, friction and
# viscous damping off (gravity is switched off on the compiled model: it has no parameter).
NEGLIGIBLE_FRAMES = [
    f"gyro{i}.{k}"
    for i in (1, 2)
    for k in (
        "inner_frame_mass=1e-6",
        "inner_frame_inertia=[1e-9, 1e-9, 1e-9]",
        "outer_frame_mass=1e-6",
        "outer_frame_inertia=[1e-9, 1e-9, 1e-9]",
    )
]
PAPER_CONFIGURATION = [
    "fixed_base=true",
    "vehicle.speed=0.0",
    "platform.bearing_friction=0.0",
    "platform.bearing_damping=0.0",
    "platform.initial_angles=[0.0, 0.0, 0.0]",
    *[f"gyro{i}.{k}" for i in (1, 2) for k in ("gimbal_friction=0.0", "gimbal_damping=0.0")],
]
