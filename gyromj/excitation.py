"""Prescribed (kinematic) pedestal motion: band-limited random pitch and tilt (paper Figs. 17-18).

Each axis follows theta(t) = theta_0 - sum_i A / w_i^2 sin(w_i t + phi_i), whose acceleration
sum_i A sin(w_i t + phi_i) has the stated standard deviation over the run (A scaled to it on the
control-period grid of [0, duration]), with frequencies drawn uniformly in the band and phases
uniformly (numpy's default_rng of the seed).
Once per control period the drive applies, as ``qfrc_applied`` on the pedestal's joints, the force
``mj_inverse`` finds for the desired acceleration at the middle of the coming period plus a stiff PD
correction of drift: the pedestal then moves as prescribed, the platform's reaction included.
"""

from __future__ import annotations

import mujoco
import numpy as np

from gyromj.model import Scene

AXES = ("pedestal_pitch", "pedestal_tilt")


class PedestalExcitation:
    def __init__(self, scene: Scene, start: mujoco.MjData):
        s = scene.scenario
        e = s.excitation
        m = scene.model
        rng = np.random.default_rng(s.seed + 1000)
        self.model = m
        self.data = mujoco.MjData(m)
        self.dt = s.sim.ctrl_dt
        self.dofs = np.array([m.joint(j).dofadr[0] for j in AXES])
        self.qadr = np.array([m.joint(j).qposadr[0] for j in AXES])
        self.q0 = start.qpos[self.qadr].copy()
        self.omega, self.amplitude, self.phase = [], [], []
        t = np.arange(0.0, s.duration, self.dt)
        for sigma in (e.pitch_acc_std, e.tilt_acc_std):
            omega = 2 * np.pi * rng.uniform(e.band[0], e.band[1], e.components)
            phase = rng.uniform(0.0, 2 * np.pi, e.components)
            # scaled so that over this run's window (not just on average) the std is the stated one
            window = np.sin(np.outer(t, omega) + phase).sum(axis=1)
            scale = sigma / window.std() if window.std() > 0 else 0.0
            self.omega.append(omega)
            self.amplitude.append(np.full(e.components, scale))
            self.phase.append(phase)
        wn = 2 * np.pi * e.tracking_frequency
        self.kp, self.kd = wn**2, 2 * 0.7 * wn
        site = m.sensor("pedestal_angacc")
        self.acc_index = slice(int(site.adr[0]), int(site.adr[0] + 3))
        self.acc_sum = np.zeros(2)
        self.acc_sq_sum = np.zeros(2)
        self.samples = 0

    def desired(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired pedestal [pitch, tilt] angle, rate and acceleration at time t."""
        q, v, a = self.q0.copy(), np.zeros(2), np.zeros(2)
        for k in range(2):
            w, amp, ph = self.omega[k], self.amplitude[k], self.phase[k]
            s, c = np.sin(w * t + ph), np.cos(w * t + ph)
            q[k] -= np.sum(amp / w**2 * s)
            v[k] -= np.sum(amp / w * c)
            a[k] += np.sum(amp * s)
        return q, v, a

    def __call__(self, d: mujoco.MjData) -> None:
        t_mid = d.time + 0.5 * self.dt  # the force is held over the period: aim at its middle
        q_des, v_des, a_des = self.desired(t_mid)
        q, v = d.qpos[self.qadr], d.qvel[self.dofs]
        a_cmd = a_des + self.kp * (q_des - q) + self.kd * (v_des - v)
        dd = self.data
        dd.qpos[:], dd.qvel[:], dd.qacc[:] = d.qpos, d.qvel, d.qacc
        dd.mocap_pos[:], dd.mocap_quat[:], dd.ctrl[:] = d.mocap_pos, d.mocap_quat, d.ctrl
        dd.qacc[self.dofs] = a_cmd
        mujoco.mj_inverse(self.model, dd)
        d.qfrc_applied[self.dofs] = dd.qfrc_inverse[self.dofs]
        # the pedestal's inertial angular acceleration as measured (world y: pitch, x: tilt)
        acc = d.sensordata[self.acc_index]
        sample = np.array([acc[1], acc[0]])
        self.acc_sum += sample
        self.acc_sq_sum += sample**2
        self.samples += 1

    def summary(self) -> dict:
        n = max(self.samples, 1)
        std = np.sqrt(np.maximum(self.acc_sq_sum / n - (self.acc_sum / n) ** 2, 0.0))
        return {"pedestal_acc_std_rad_s2": {"pitch": float(std[0]), "tilt": float(std[1])}}
