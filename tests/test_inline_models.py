"""Closed-form laws on small inline models (no scene needed): the physics the scene relies on, checked
where nothing else can blur it."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

# One two-gimbal gyroscope on a fixed base: outer gimbal about z, inner about y, rotor spinning about x.
# Inertias are stated (the rotor's polar inertia is the gyroscope); RK4 as in the scene.
GYRO = """
<mujoco>
  <compiler angle="radian" inertiafromgeom="false"/>
  <option integrator="RK4" timestep="1e-4" gravity="0 0 0"/>
  <worldbody>
    <body name="outer">
      <joint name="outer" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="0.3" diaginertia="3.5e-4 3.5e-4 3.5e-4"/>
      <body name="inner">
        <joint name="inner" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="0.25" diaginertia="2e-4 2e-4 2e-4"/>
        <body name="rotor">
          <joint name="spin" type="hinge" axis="1 0 0"/>
          <inertial pos="0 0 0" mass="0.5" diaginertia="2.25e-4 1.2e-4 1.2e-4"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
SPIN = 2513.27  # rad/s


def gyro() -> tuple[mujoco.MjModel, mujoco.MjData]:
    m = mujoco.MjModel.from_xml_string(GYRO)
    d = mujoco.MjData(m)
    d.joint("spin").qvel = SPIN
    return m, d


def test_a_torque_on_the_inner_gimbal_precesses_the_outer_at_m_over_h():
    m, d = gyro()
    torque = 0.01  # N m about the inner (y) axis
    h = 2.25e-4 * SPIN
    d.qfrc_applied[m.joint("inner").dofadr[0]] = torque
    mujoco.mj_step(m, d, nstep=2000)  # let the nutation transient start
    rates = []
    for _ in range(8000):
        mujoco.mj_step(m, d)
        rates.append(d.joint("outer").qvel[0])
    # the mean over 0.8 s (about 150 nutation periods) within 0.5 % of M / H: undamped, the nutation rides on
    # the precession with an amplitude of M / H itself, and an incomplete period leaves up to 1 / (pi 150)
    # = 2e-3 of it in the mean; measured 1.4e-3 (the frames' inertia shifts it by 1e-5 only)
    assert abs(np.mean(rates)) == pytest.approx(torque / h, rel=5e-3)


def test_free_nutation_is_at_h_over_the_root_of_the_gimbal_inertias():
    m, d = gyro()
    d.joint("inner").qvel = 0.01
    rate = []
    for _ in range(10000):
        mujoco.mj_step(m, d)
        rate.append(d.joint("inner").qvel[0])
    rate = np.array(rate)
    crossings = np.nonzero(np.diff(np.signbit(rate - rate.mean())))[0]
    measured = (len(crossings) - 1) / 2 / ((crossings[-1] - crossings[0]) * m.opt.timestep)
    # about the outer axis: outer frame + inner frame + rotor transverse; about the inner: inner + rotor
    i_outer = 3.5e-4 + 2e-4 + 1.2e-4
    i_inner = 2e-4 + 1.2e-4
    predicted = 2.25e-4 * SPIN / np.sqrt(i_outer * i_inner) / (2 * np.pi)
    # crossings found to one step (1e-4 s) at each end of a 1 s span: 2e-4 resolution; measured 4e-6
    assert measured == pytest.approx(predicted, rel=3e-4)
