"""Statistics that accumulate as a run goes (memory independent of its length).

* :class:`LauncherVibration`: the standard deviations of the pedestal's and turret's inertial angular
  accelerations in pitch and tilt (the paper's Figs. 6-7 figures), measured one stated way: the body's
  rate gyro (body axes: pitch about y, tilt about x) sampled once per control period (1 kHz), its first
  difference over the period (the mean acceleration over it, an anti-aliasing average), low-passed by a
  causal 4th-order Butterworth filter at ``study.accel_lowpass`` (100 Hz), over the window
  [first launch - ``window_before``, last launch + ``window_after``] (the whole run without a salvo).
* :class:`Stabilisation`: the platform's inertial attitude error (rms and peak of the norm of its roll,
  pitch, yaw error from the reference), the pedestal's rms inertial angle (norm of its roll and pitch
  from the operating point), and the isolation ratio: the platform's inertial angular rate over the
  pedestal's, from Welch spectra (Hann segments of ``study.welch_segment``, 50 % overlap) summed over
  the three world axes, in dB.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from scipy import signal

from gyromj.compiled import njit, warm_up_with
from gyromj.controllers.record import ControlRecord
from gyromj.model import Scene, sensor_slice
from gyromj.rotations import quat_to_euler
from gyromj.summary import Part

# The paper's standard deviations of the launcher's angular accelerations [rad/s^2] (§3, Figs. 6-7), in
# LauncherVibration.KEYS order: the calibration's targets.
PAPER_LAUNCHER_SIGMA = {
    "pedestal_pitch": 11.5348,
    "pedestal_tilt": 7.9355,
    "turret_pitch": 28.0760,
    "turret_tilt": 53.9298,
}
ISOLATION_FREQUENCIES = (1, 2, 5, 10, 20)  # Hz, the reported points (docs/sources.md §8)
CURVE_MAX_HZ = 50.0


BLOCK = 250  # control periods gathered before a block is processed (vectorised): memory stays bounded


class Blocked:
    """An observer that copies a few values per control period into a row and processes full blocks.

    Subclasses define ``gather(d, rows, i)`` (cheap: one compiled copy into rows[i]) and ``process(rows)`` (vectorised);
    ``flush()`` processes what is left (called before the summary)."""

    width = 0

    def __init__(self):
        self.rows = np.empty((BLOCK, self.width))
        self.filled = 0

    def before_step(self, d: mujoco.MjData) -> None:
        self.gather(d, self.rows, self.filled)
        self.filled += 1
        if self.filled == BLOCK:
            self.flush()

    def flush(self) -> None:
        if self.filled:
            self.process(self.rows[: self.filled])
            self.filled = 0

    def gather(self, d: mujoco.MjData, rows: np.ndarray, i: int) -> None:
        raise NotImplementedError

    def process(self, rows: np.ndarray) -> None:
        raise NotImplementedError


class LauncherVibration(Blocked):
    """Standard deviations of the launcher's filtered inertial angular accelerations (observer)."""

    KEYS = tuple(PAPER_LAUNCHER_SIGMA)  # pitch and tilt of the pedestal, then of the turret
    width = 5  # time, then the rates in KEYS order

    def __init__(self, scene: Scene):
        super().__init__()
        s = scene.scenario
        m = scene.model
        fs = 1.0 / s.sim.ctrl_dt
        self.dt = s.sim.ctrl_dt
        ped, tur = sensor_slice(m, "pedestal_imu_gyro"), sensor_slice(m, "turret_imu_gyro")
        # pitch (about y) and tilt (about x) of each body, from the rate gyros (body axes)
        self.index = np.array([ped.start + 1, ped.start, tur.start + 1, tur.start])
        self.sos = signal.butter(4, s.study.accel_lowpass, fs=fs, output="sos")
        self.zi = np.zeros((self.sos.shape[0], 2, 4))
        times = s.launch_times
        if times:
            self.window = (times[0] - s.study.window_before, times[-1] + s.study.window_after)
        else:
            self.window = (0.0, np.inf)
        self.previous: np.ndarray | None = None
        self.sum = np.zeros(4)
        self.sum_sq = np.zeros(4)
        self.samples = 0
        self.last = self.window[0]

    @staticmethod
    def measurable(s) -> bool:
        """The low-pass must lie below half the sampling (control) rate; otherwise the run reports none."""
        return s.study.accel_lowpass < 0.5 / s.sim.ctrl_dt

    def gather(self, d: mujoco.MjData, rows: np.ndarray, i: int) -> None:
        timed_row(d.time, d.sensordata, self.index, rows, i)

    def process(self, rows: np.ndarray) -> None:
        t, rate = rows[:, 0], rows[:, 1:]
        if self.previous is None:  # the first sample only starts the differences
            self.previous = rate[0].copy()
            t, rate = t[1:], rate[1:]
            if not len(t):
                return
        acc = np.diff(np.vstack([self.previous, rate]), axis=0) / self.dt
        self.previous = rate[-1].copy()
        filtered, self.zi = signal.sosfilt(self.sos, acc, axis=0, zi=self.zi)
        inside = (t >= self.window[0] - 1e-9) & (t <= self.window[1] + 1e-9)
        if inside.any():
            kept = filtered[inside]
            self.sum += kept.sum(axis=0)
            self.sum_sq += (kept**2).sum(axis=0)
            self.samples += int(inside.sum())
            self.last = float(t[inside][-1])

    def summary(self) -> LauncherFigures:
        self.flush()
        window = (float(self.window[0]), float(self.last))  # as far as the run got
        if self.samples < 2:
            window_text = f"the window [{self.window[0]:g}, {self.window[1]:g}] s of the salvo"
            if not np.isfinite(self.window[1]):  # no salvo: the whole run is the window
                window_text = "the run (no salvo: its window is the whole run)"
            reason = (
                f"no samples in {window_text} before the run ended"
                if self.samples == 0
                else f"one sample in {window_text}: a standard deviation needs two"
            )
            return LauncherFigures(sigma=dict.fromkeys(self.KEYS), window_s=window, reason=reason)
        n = self.samples
        std = np.sqrt(np.maximum(self.sum_sq / n - (self.sum / n) ** 2, 0.0))
        return LauncherFigures(sigma={k: float(v) for k, v in zip(self.KEYS, std)}, window_s=window)


@dataclass(frozen=True)
class LauncherFigures(Part):
    """Standard deviations of the launcher's filtered inertial angular accelerations [rad/s^2], body axes
    (pitch about y, tilt about x), over window_s [s]; None where the window held no samples (reason).

    From a study over seeds (gyromj.study): sigma is the mean over the seeds, spread the sample standard
    deviation over them (None for one seed: no spread is measured), per_seed each seed's figures."""

    sigma: Mapping[str, float | None]
    window_s: tuple[float, float]
    reason: str | None = None
    spread: Mapping[str, float | None] | None = None
    per_seed: Mapping[str, Mapping[str, float | None]] | None = None

    @staticmethod
    def key(name: str) -> str:
        return f"sigma_accel_{name}_rad_s2"

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {self.key(k): v for k, v in self.sigma.items()}
        out["launcher_window_s"] = list(self.window_s)
        if self.spread is not None:
            out.update({f"{self.key(k)}_spread": v for k, v in self.spread.items()})
        if self.per_seed is not None:
            out["launcher_per_seed"] = {
                seed: {self.key(k): v for k, v in figures.items()} for seed, figures in self.per_seed.items()
            }
        return out

    @property
    def unmeasured(self) -> Mapping[str, str]:
        out = {self.key(k): self.reason for k, v in self.sigma.items() if v is None and self.reason}
        if self.spread is not None:
            out.update({f"{self.key(k)}_spread": "one seed: no spread over seeds" for k, v in self.spread.items()
                        if v is None})  # fmt: skip
        return out


class StreamingWelch:
    """Welch power spectra of several channels, one sample at a time (Hann, 50 % overlap)."""

    def __init__(self, segment: int, channels: int, fs: float):
        self.segment, self.hop, self.fs = segment, segment // 2, fs
        self.window = signal.get_window("hann", segment)
        self.buffer = np.zeros((segment, channels))
        self.filled = 0
        self.power = np.zeros((segment // 2 + 1, channels))
        self.count = 0

    def add(self, samples: np.ndarray) -> None:
        """Append samples (n, channels); every complete segment adds its periodogram."""
        samples = np.atleast_2d(samples)
        while len(samples):
            take = min(self.segment - self.filled, len(samples))
            self.buffer[self.filled : self.filled + take] = samples[:take]
            self.filled += take
            samples = samples[take:]
            if self.filled == self.segment:
                block = self.buffer - self.buffer.mean(axis=0)  # detrend 'constant', as scipy's welch
                spectrum = np.fft.rfft(block * self.window[:, None], axis=0)
                self.power += np.abs(spectrum) ** 2
                self.count += 1
                self.buffer[: self.segment - self.hop] = self.buffer[self.hop :]
                self.filled = self.segment - self.hop

    @property
    def frequencies(self) -> np.ndarray:
        return np.fft.rfftfreq(self.segment, 1.0 / self.fs)

    def psd(self) -> np.ndarray:
        """One-sided PSD of each channel, scaled as scipy.signal.welch's 'density'."""
        psd = self.power / (self.fs * (self.window**2).sum() * max(self.count, 1))
        psd[1 : None if self.segment % 2 else -1] *= 2.0  # one-sided: all but DC (and Nyquist) doubled
        return psd


class Stabilisation(Blocked):
    """Platform attitude error, pedestal angle and the isolation ratio of a run (observer)."""

    # platform quaternion, pedestal quaternion, reference (roll, pitch, yaw), the two rate gyros, the
    # two sites' rotation matrices
    width = 4 + 4 + 3 + 3 + 3 + 9 + 9

    def __init__(self, scene: Scene):
        super().__init__()
        s = scene.scenario
        m = scene.model
        self.scene = scene
        self.control = ControlRecord()  # the controller's record, once the run hands it (read_control)
        sensors = [sensor_slice(m, n) for n in ("platform_attitude", "pedestal_attitude")]
        gyros = [sensor_slice(m, n) for n in ("platform_imu_gyro", "pedestal_imu_gyro")]
        self.sensor_index = np.concatenate([np.arange(x.start, x.stop) for x in sensors])
        self.gyro_index = np.concatenate([np.arange(x.start, x.stop) for x in gyros])
        self.sites = np.array([m.site("platform_imu").id, m.site("pedestal_imu").id])
        self.pedestal_quat = sensors[1]
        self.pedestal_start = np.zeros(2)
        fs = 1.0 / s.sim.ctrl_dt
        segment = int(round(s.study.welch_segment * fs))
        self.welch = StreamingWelch(segment, 6, fs)
        self.periods = 0
        self.error_sq_sum = 0.0
        self.error_peak = 0.0
        self.pedestal_sq_sum = 0.0

    def start(self, scene: Scene, data: mujoco.MjData) -> None:
        """The pedestal's attitude at the operating point: its angles are reported from it."""
        self.pedestal_start = quat_to_euler(data.sensordata[self.pedestal_quat][None, :])[0, :2]

    def read_control(self, record: ControlRecord) -> None:
        self.control = record

    def gather(self, d: mujoco.MjData, rows: np.ndarray, i: int) -> None:
        stabilisation_row(
            d.sensordata,
            self.sensor_index,
            self.control.reference,
            self.gyro_index,
            d.site_xmat,
            self.sites,
            rows,
            i,
        )

    def process(self, rows: np.ndarray) -> None:
        n = len(rows)
        platform = quat_to_euler(rows[:, 0:4])
        pedestal = quat_to_euler(rows[:, 4:8])
        error = platform - rows[:, 8:11]
        error[:, 2] = (error[:, 2] + np.pi) % (2 * np.pi) - np.pi
        e2 = (error**2).sum(axis=1)
        self.error_sq_sum += float(e2.sum())
        self.error_peak = max(self.error_peak, float(np.sqrt(e2.max())))
        tilt = pedestal[:, :2] - self.pedestal_start
        self.pedestal_sq_sum += float((tilt**2).sum())
        self.periods += n
        # inertial rates: the rate gyros (site axes) turned into world axes
        w_platform = np.einsum("nij,nj->ni", rows[:, 17:26].reshape(n, 3, 3), rows[:, 11:14])
        w_pedestal = np.einsum("nij,nj->ni", rows[:, 26:35].reshape(n, 3, 3), rows[:, 14:17])
        self.welch.add(np.hstack([w_platform, w_pedestal]))

    def isolation_curve(self) -> tuple[np.ndarray, np.ndarray]:
        """Frequencies [Hz] and isolation ratio [dB] up to 50 Hz (empty before 8 Welch averages)."""
        psd = self.welch.psd()
        if self.welch.count < 8 or not psd[:, 3:].any():  # too short, or the pedestal held still
            return np.zeros(0), np.zeros(0)
        f = self.welch.frequencies
        keep = (f > 0) & (f <= CURVE_MAX_HZ)
        platform, pedestal = psd[keep, :3].sum(axis=1), psd[keep, 3:].sum(axis=1)
        return f[keep], 10.0 * np.log10(np.maximum(platform, 1e-300) / np.maximum(pedestal, 1e-300))

    def summary(self) -> StabilisationFigures:
        self.flush()
        n = max(self.periods, 1)
        f, db = self.isolation_curve()
        points, reason = None, None
        if f.size:
            points = {str(k): float(np.interp(k, f, db)) for k in ISOLATION_FREQUENCIES}
        elif self.scene.scenario.fixed_base:  # whatever the run's length
            reason = "the base is fixed (fixed_base = true): no base motion to isolate from"
        elif self.welch.count < 8:
            reason = (
                f"{self.welch.count} Welch segments, fewer than the 8 an isolation estimate needs: the run is too short"
            )
        else:
            reason = "the pedestal held still: no base motion to isolate from"
        return StabilisationFigures(
            platform_rms_error_rad=float(np.sqrt(self.error_sq_sum / n)),
            platform_peak_error_rad=float(self.error_peak),
            pedestal_rms_angle_rad=float(np.sqrt(self.pedestal_sq_sum / n)),
            isolation_db=points,
            isolation_reason=reason,
            welch_averages=int(self.welch.count),
            curve_frequency_hz=tuple(f.tolist()),
            curve_db=tuple(db.tolist()),
        )


@dataclass(frozen=True)
class StabilisationFigures(Part):
    """The platform's inertial attitude error [rad] (rms and peak of the norm of its roll, pitch, yaw
    error, world frame), the pedestal's rms inertial angle [rad] (roll and pitch from the operating
    point), and the isolation ratio [dB] (platform over pedestal inertial rate spectra, world axes) at
    ISOLATION_FREQUENCIES and as a curve up to 50 Hz. control_off: the same figures of the control-off
    companion run (gyromj.study), when it ran."""

    platform_rms_error_rad: float
    platform_peak_error_rad: float
    pedestal_rms_angle_rad: float
    isolation_db: Mapping[str, float] | None
    welch_averages: int
    curve_frequency_hz: tuple[float, ...] = ()
    curve_db: tuple[float, ...] = ()
    isolation_reason: str | None = None
    control_off: StabilisationFigures | None = field(default=None)
    control_off_error: str | None = None  # the control-off companion was asked for but failed

    def to_dict(self) -> dict[str, Any]:
        curve: dict[str, Any] = {"frequency_hz": list(self.curve_frequency_hz), "isolation_db": list(self.curve_db)}
        out: dict[str, Any] = {
            "platform_rms_error_rad": self.platform_rms_error_rad,
            "platform_peak_error_rad": self.platform_peak_error_rad,
            "pedestal_rms_angle_rad": self.pedestal_rms_angle_rad,
            "isolation_db": dict(self.isolation_db) if self.isolation_db is not None else None,
            "isolation_welch_averages": self.welch_averages,
            "isolation_curve_db": curve,
        }
        if self.control_off is not None:
            off = self.control_off
            out["isolation_db_control_off"] = dict(off.isolation_db) if off.isolation_db is not None else None
            out["platform_rms_error_rad_control_off"] = off.platform_rms_error_rad
            curve["control_off_db"] = list(off.curve_db)
        elif self.control_off_error is not None:
            out["isolation_db_control_off"] = None
            out["platform_rms_error_rad_control_off"] = None
        return out

    @property
    def unmeasured(self) -> Mapping[str, str]:
        out = {}
        if self.isolation_db is None and self.isolation_reason:
            out["isolation_db"] = self.isolation_reason
        if self.control_off is not None and self.control_off.isolation_db is None and self.control_off.isolation_reason:
            out["isolation_db_control_off"] = self.control_off.isolation_reason
        if self.control_off is None and self.control_off_error is not None:
            reason = f"the control-off companion failed: {self.control_off_error}"
            out.update({"isolation_db_control_off": reason, "platform_rms_error_rad_control_off": reason})
        return out


# ---------------------------------------------------------------------------------------------------
# Compiled (gyromj.compiled): one call a period


@warm_up_with(lambda: (0.0, np.zeros(1), np.zeros(1, dtype=np.int64), np.zeros((1, 2)), 0))
@njit
def timed_row(t: float, sd: np.ndarray, index: np.ndarray, rows: np.ndarray, i: int) -> None:
    """rows[i] = t, then sd[index] (gyromj.statistics.LauncherVibration's row)."""
    rows[i, 0] = t
    for k in range(index.shape[0]):
        rows[i, 1 + k] = sd[index[k]]


@warm_up_with(
    lambda: (
        np.eye(1, 8)[0],
        np.zeros(1, dtype=np.int64),
        np.zeros(3),
        np.zeros(1, dtype=np.int64),
        np.zeros((1, 9)),
        np.zeros(1, dtype=np.int64),
        np.zeros((1, 14)),
        0,
    )
)
@njit
def stabilisation_row(
    sd: np.ndarray,
    attitudes: np.ndarray,
    reference: np.ndarray,
    gyros: np.ndarray,
    site_xmat: np.ndarray,
    sites: np.ndarray,
    rows: np.ndarray,
    i: int,
) -> None:
    """gyromj.statistics.Stabilisation's rows[i]: the attitude quaternions sd[attitudes], the reference's
    angles (reference[:3]), the rate gyros sd[gyros], then each site's frame (site_xmat[sites], 9 each)."""
    n = 0
    for a in attitudes:
        rows[i, n] = sd[a]
        n += 1
    for k in range(3):
        rows[i, n] = reference[k]
        n += 1
    for g in gyros:
        rows[i, n] = sd[g]
        n += 1
    for site in sites:
        for k in range(9):
            rows[i, n] = site_xmat[site, k]
            n += 1
