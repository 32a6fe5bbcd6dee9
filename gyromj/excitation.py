"""Prescribed (kinematic) pedestal motion, recorded or band-limited random (paper Figs. 17-18).

A recording (``excitation.source = "recorded"``) is the pedestal's inertial pitch and tilt and their
rates, once per control period, written by ``gyromj run SCENARIO --record-pedestal FILE.npz``
(:class:`PedestalRecorder`); the replay follows its angles and rates, with the accelerations from the
rates' differences, from ``recording_start`` on.

Otherwise each axis follows theta(t) = theta_0 - sum_i A / w_i^2 sin(w_i t + phi_i), whose acceleration
sum_i A sin(w_i t + phi_i) has the stated standard deviation over the run (A scaled to it on the
control-period grid of [0, duration]), with frequencies drawn uniformly in the band and phases
uniformly (numpy's default_rng of the seed).
Once per control period the drive applies, as ``qfrc_applied`` on the pedestal's joints, the force
``mj_inverse`` finds for the desired acceleration at the middle of the coming period plus a stiff PD
correction of drift: the pedestal then moves as prescribed, the platform's reaction included.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from gyromj.arguments import not_a_file
from gyromj.errors import ConfigError
from gyromj.model import Scene, sensor_slice
from gyromj.rotations import quat_to_euler
from gyromj.summary import Part

AXES = ("pedestal_pitch", "pedestal_tilt")


@dataclass(frozen=True)
class ExcitationFigures(Part):
    """The standard deviation of the pedestal's inertial angular acceleration as the run measured it
    (world frame: pitch about y, tilt about x) [rad/s^2]."""

    pitch: float
    tilt: float

    def to_dict(self) -> dict[str, Any]:
        return {"pedestal_acc_std_rad_s2": {"pitch": self.pitch, "tilt": self.tilt}}


class PedestalExcitation:
    """Drives the pedestal's pitch and tilt along the prescribed motion (a run component)."""

    def __init__(self, scene: Scene):
        s = scene.scenario
        e = s.excitation
        m = scene.model
        rng = np.random.default_rng(s.seed + 1000)
        self.model = m
        self.data = mujoco.MjData(m)
        self.dt = s.sim.ctrl_dt
        self.dofs = np.array([m.joint(j).dofadr[0] for j in AXES])
        self.qadr = np.array([m.joint(j).qposadr[0] for j in AXES])
        self.q0 = np.zeros(len(AXES))
        self.scale = e.scale
        self.recording = load_recording(e.recording, e.recording_start, s.duration) if e.source == "recorded" else None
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
        self.acc_index = sensor_slice(m, "pedestal_angacc")
        self.acc_sum = np.zeros(2)
        self.acc_sq_sum = np.zeros(2)
        self.samples = 0

    def start(self, scene: Scene, data: mujoco.MjData) -> None:
        self.q0 = data.qpos[self.qadr].copy()  # the motion is about the operating point

    def desired(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired pedestal [pitch, tilt] angle, rate and acceleration at time t."""
        if self.recording is not None:
            r = self.recording
            at = [np.array([np.interp(t, r["t"], r[f"{axis}_{kind}"]) for axis in ("pitch", "tilt")])
                  for kind in ("angle", "rate", "acc")]  # fmt: skip
            return self.q0 + self.scale * at[0], self.scale * at[1], self.scale * at[2]
        q, v, a = self.q0.copy(), np.zeros(2), np.zeros(2)
        for k in range(2):
            w, amp, ph = self.omega[k], self.amplitude[k], self.phase[k]
            s, c = np.sin(w * t + ph), np.cos(w * t + ph)
            q[k] -= self.scale * np.sum(amp / w**2 * s)
            v[k] -= self.scale * np.sum(amp / w * c)
            a[k] += self.scale * np.sum(amp * s)
        return q, v, a

    def before_step(self, d: mujoco.MjData) -> None:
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

    def summary(self) -> ExcitationFigures:
        n = max(self.samples, 1)
        std = np.sqrt(np.maximum(self.acc_sq_sum / n - (self.acc_sum / n) ** 2, 0.0))
        return ExcitationFigures(pitch=float(std[0]), tilt=float(std[1]))


RECORDED = ("angle", "rate")


def load_recording(path: str, start: float, duration: float) -> dict[str, np.ndarray]:
    """A pedestal recording from ``start`` on, on the replay's clock (t = 0 at start)."""
    if not path:
        raise ConfigError("excitation.recording: source = 'recorded' needs the path of a recording (.npz)")
    if why := not_a_file(path):
        raise ConfigError(f"excitation.recording: {path!r} {why}")
    try:
        with np.load(path, allow_pickle=False) as data:
            r = {k: np.asarray(data[k], dtype=float) for k in data.files if k != "meta"}
    except Exception as exc:  # noqa: BLE001 - numpy's and zipfile's errors have no common base
        raise ConfigError(
            f"excitation.recording: {path!r} is not a pedestal recording ({type(exc).__name__}: {exc})"
        ) from None
    if not all(v.ndim == 1 and np.isfinite(v).all() for v in r.values()) or len({v.size for v in r.values()}) > 1:
        raise ConfigError(f"excitation.recording: {path!r}: its arrays must be finite, 1-D and of one length")
    if "t" in r and (r["t"].size < 2 or np.any(np.diff(r["t"]) <= 0)):
        raise ConfigError(f"excitation.recording: {path!r}: its times t must increase")
    needed = ["t"] + [f"{axis}_{kind}" for axis in ("pitch", "tilt") for kind in RECORDED]
    if any(k not in r for k in needed):
        raise ConfigError(f"excitation.recording: {path!r} lacks {', '.join(k for k in needed if k not in r)}")
    if r["t"][-1] < start + duration - 1e-9:
        raise ConfigError(
            f"excitation.recording: {path!r} covers {r['t'][-1]:.3f} s, less than recording_start + duration "
            f"= {start + duration:.3f} s"
        )
    keep = r["t"] >= start - 1e-9
    if keep.sum() < 2:  # (a rate's derivative needs two samples)
        raise ConfigError(
            f"excitation.recording: {path!r} holds fewer than two samples from recording_start = {start:g} s on"
        )
    out = {k: v[keep] for k, v in r.items()}
    out["t"] = out["t"] - out["t"][0]
    for axis in ("pitch", "tilt"):
        out[f"{axis}_angle"] = out[f"{axis}_angle"] - out[f"{axis}_angle"][0]  # from the operating point
        out[f"{axis}_acc"] = np.gradient(out[f"{axis}_rate"], out["t"])
    return out


class PedestalRecorder:
    """Observer: the pedestal's inertial pitch and tilt (from its attitude at the start) and its rates
    about the world's y and x axes, once per control period; ``save`` writes them to an .npz file."""

    def __init__(self, scene: Scene, path: Path):
        m = scene.model
        self.path = path
        self.quat = sensor_slice(m, "pedestal_attitude")
        self.gyro = sensor_slice(m, "pedestal_imu_gyro")
        self.site = m.site("pedestal_imu").id
        self.rows: list[tuple[float, ...]] = []
        self.scene = scene

    def before_step(self, d: mujoco.MjData) -> None:
        roll, pitch, _ = quat_to_euler(d.sensordata[self.quat][None, :])[0]
        rate = d.site_xmat[self.site].reshape(3, 3) @ d.sensordata[self.gyro]
        self.rows.append((d.time, pitch, roll, rate[1], rate[0]))

    def save(self, force: bool = False, complete: bool = True) -> Path:
        """Write the recording by gyromj.outputs' rule (a new file renamed into place; an existing one
        replaced only with force, and only by a complete run's); returns where it landed."""
        from gyromj.outputs import write_file

        rows = np.array(self.rows).reshape(-1, 5)  # (none at all: a run shorter than one control period)
        if len(rows) == 0:
            raise ConfigError("--record-pedestal: the run recorded no sample (it is shorter than a control period)")
        s = self.scene.scenario
        meta = json.dumps({"scenario": s.name, "seed": s.seed, "parameters": s.flat()}, default=str)
        angles = {"pitch_angle": rows[:, 1] - rows[0, 1], "tilt_angle": rows[:, 2] - rows[0, 2]}

        def write(temporary: Path) -> None:
            with temporary.open("wb") as f:  # a file object: numpy adds no .npz to the temporary name
                np.savez_compressed(f, t=rows[:, 0], pitch_rate=rows[:, 3], tilt_rate=rows[:, 4], meta=meta, **angles)

        return write_file(self.path, write, force, complete)
