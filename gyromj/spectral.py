"""The launcher's vibration from its spectra: the paper's four figures (Figs. 6-7) from one integral.

The engine's linearisation of the launcher (centred differences of ``mj_forward``, Coulomb friction off,
at the static equilibrium; the gyro platform's joints locked, its payload riding rigidly) from the road
heights under the four wheels (the road followers' mocap heights) to the pedestal's and turret's rate
gyros gives, at each frequency, H(f): four angular accelerations (body axes: pitch about y, tilt about
x) per four road heights. The road's cross-spectral matrix S(f) follows from the ISO 8608 PSD (gyromj.road):
each track has Gd(n) at the wavenumber n = f / V_p, the tracks' correlation is the coherence c(n), and a
wheel at x along the vehicle sees its track shifted by x, a phase of 2 pi n x (the rear wheels' delay).
The run measures each acceleration as the first difference of its rate gyro over a control period,
low-passed by a 4th-order Butterworth at ``study.accel_lowpass``: both responses are applied. Then

    sigma_i^2 = sum over the road's harmonics n_k of [H S H^*]_ii Gd(n_k) dn,

the road's own lines (k / length inside the band), on which its harmonic superposition puts exactly that
power. The salvo changes the launcher's mass as it goes: the variance is the mean over the statistics'
window of the models with 4, 3, ... missiles aboard, weighted by the time each count lasts (a missile
counted gone from its release; its thrust and blast are left out).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import mujoco
import numpy as np
from scipy import signal

from gyromj.controllers.linearize import centred, default_joints, frictionless_copy, linearize
from gyromj.errors import ConfigError
from gyromj.model import Scene, build, sensor_slice
from gyromj.names import CORNERS, GYRO_GIMBALS, PLATFORM_JOINTS, SPIN_JOINTS
from gyromj.road import coherence, iso8608_psd
from gyromj.salvo import depart
from gyromj.scenario import Scenario
from gyromj.statistics import PAPER_LAUNCHER_SIGMA

KEYS = tuple(PAPER_LAUNCHER_SIGMA)  # pedestal pitch, pedestal tilt, turret pitch, turret tilt
GYRO_PLATFORM = (*PLATFORM_JOINTS, *GYRO_GIMBALS, *SPIN_JOINTS)


@dataclass(frozen=True)
class LauncherModel:
    """dx/dt = A x + B z, y = C x + D z: x the launcher's joint positions and rates, z the road heights
    under the wheels (fl, fr, rl, rr) [m], y the four angular accelerations in KEYS order [rad/s^2]."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    wheel_x: np.ndarray  # each wheel's position along the vehicle [m]
    wheel_side: np.ndarray  # +1 left track, -1 right track
    aboard: int

    def response(self, frequency_hz: np.ndarray) -> np.ndarray:
        """H(f), (len(f), 4, 4): y per z at each frequency, from the modes of A."""
        eigenvalues, modes = np.linalg.eig(self.A)
        left = self.C @ modes
        right = np.linalg.solve(modes, self.B)
        s = 2j * np.pi * np.asarray(frequency_hz)[:, None] - eigenvalues[None, :]
        # sum over the modes m of left[o, m] right[m, i] / s[f, m], as one batched product (einsum's
        # three-operand contraction took a third of the whole estimate)
        return (left[None, :, :] / s[:, None, :]) @ right + self.D[None]


def launcher_scene(s: Scenario) -> Scene:
    """The scene the launcher's linear models are taken from: the gyro platform's joints locked."""
    return build(s, lock=GYRO_PLATFORM)


def launcher_model(s: Scenario, aboard: int | None = None, scene: Scene | None = None) -> LauncherModel:
    """The launcher's linear model with ``aboard`` missiles on their rails (default: all the scene has),
    the others gone (gyromj.salvo.depart), at the static equilibrium. ``scene``: launcher_scene(s), when
    the caller has it (it is left unchanged: the departures change a copy of its model)."""
    scene = launcher_scene(s) if scene is None else scene
    scene = replace(scene, model=copy.copy(scene.model))
    m, d = scene.model, scene.make_data()
    missiles = [f"missile_{k}" for k in s.missiles.launch_order]
    aboard = len(missiles) if aboard is None else aboard
    for name in missiles[: len(missiles) - aboard]:  # in launch order: the first fired leave first
        d.qpos[m.joint(f"{name}_rail").qposadr[0]] = s.missiles.rail_length
        depart(m, d, name)
    joints = default_joints(m)
    lin = linearize(scene, data=d, joints=joints, actuators=[])
    if not np.isfinite(lin.A).all():  # (scipy's "Array must not contain infs or NaNs" further on)
        raise ConfigError(
            "the launcher's linear model is not finite: a mass, inertia or stiffness so far out of range that "
            "the engine's linearisation overflows; check the scenario's launcher parameters"
        )
    dofs = np.array([m.joint(j).dofadr[0] for j in joints])
    qadr = np.array([m.joint(j).qposadr[0] for j in joints])
    n = len(joints)
    gyros = [sensor_slice(m, f"{body}_imu_gyro") for body in ("pedestal", "turret")]
    rows = np.array([gyros[0].start + 1, gyros[0].start, gyros[1].start + 1, gyros[1].start])
    heights = np.array([m.body(f"road_{c}").mocapid[0] * 3 + 2 for c in CORNERS])
    with frictionless_copy(m, d) as work:

        def rates() -> np.ndarray:
            mujoco.mj_forward(m, work)
            return work.sensordata[rows].copy()

        def qacc() -> np.ndarray:
            mujoco.mj_forward(m, work)
            return work.qacc[dofs].copy()

        flat_mocap = work.mocap_pos.reshape(-1)
        c_q = centred(rates, work.qpos, qadr, 1e-6, 4)  # the gyros' reading of the pose (0 at rest)
        c_v = centred(rates, work.qvel, dofs, 1e-4, 4)
        b_z = centred(qacc, flat_mocap, heights, 1e-5, n)
        wheel_x = np.array([work.xpos[m.body(f"wheel_{c}").id, 0] for c in CORNERS])
    a = lin.A
    b = np.vstack([np.zeros((n, 4)), b_z])
    # y = d/dt (C_q q + C_v v) = C_q v + C_v dv/dt, dv/dt the lower rows of A x + B z
    c = np.hstack([c_v @ a[n:, :n], c_q + c_v @ a[n:, n:]])
    side = np.array([1.0 if corner[1] == "l" else -1.0 for corner in CORNERS])
    return LauncherModel(a, b, c, c_v @ b_z, wheel_x, side, aboard)


def road_lines(s: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The random road's harmonics inside the band: wavenumbers n_k [cycle/m] and the power Gd(n_k) dn of
    each [m^2] (gyromj.road.iso8608_tracks puts exactly that on each)."""
    road = s.road
    count = max(int(round(road.length / road.resolution)), 16)
    n = np.arange(count // 2 + 1) / road.length
    n = n[(n >= road.band[0]) & (n <= road.band[1])]
    return n, iso8608_psd(road, n) / road.length


def cross_spectrum(s: Scenario, model: LauncherModel, n: np.ndarray) -> np.ndarray:
    """(len(n), 4, 4): the road heights' cross-spectral matrix per unit track PSD at wavenumbers n: the
    tracks' coherence across, 1 along, and the phase 2 pi n (x_w - x_v) between the wheels' positions."""
    same = model.wheel_side[:, None] == model.wheel_side[None, :]
    c = coherence(s.road, n, s.vehicle.track)
    correlation = np.where(same[None], 1.0, c[:, None, None])
    shift = model.wheel_x[:, None] - model.wheel_x[None, :]
    return correlation * np.exp(2j * np.pi * n[:, None, None] * shift[None])


def measurement(s: Scenario, frequency_hz: np.ndarray) -> np.ndarray:
    """|response|^2 of the run's measurement of an angular acceleration (gyromj.statistics): the first
    difference of the rate over a control period T against the derivative, (1 - e^-iwT) / (iwT), then
    the 4th-order Butterworth low-pass at study.accel_lowpass."""
    dt = s.sim.ctrl_dt
    w = 2 * np.pi * np.asarray(frequency_hz)
    difference = np.abs((1 - np.exp(-1j * w * dt)) / (1j * w * dt)) ** 2
    sos = signal.butter(4, s.study.accel_lowpass, fs=1.0 / dt, output="sos")
    _, lowpass = signal.sosfreqz(sos, worN=w * dt)
    return difference * np.abs(lowpass) ** 2


def aboard_weights(s: Scenario) -> dict[int, float]:
    """The fraction of the statistics' window spent with each count of missiles aboard."""
    times = sorted(s.launch_times)
    count = len(s.missiles.launch_order)
    if not times:
        return {count: 1.0}
    start, end = times[0] - s.study.window_before, times[-1] + s.study.window_after
    edges = [start, *times, end]
    weights: dict[int, float] = {}
    for k in range(len(edges) - 1):
        weights[count - k] = weights.get(count - k, 0.0) + (edges[k + 1] - edges[k]) / (end - start)
    return weights


@dataclass(frozen=True)
class LauncherSpectra:
    """The four angular accelerations' one-sided PSDs (as measured) and their standard deviations."""

    frequency_hz: np.ndarray  # the road's harmonics at V_p [Hz]
    psd: np.ndarray  # (len(f), 4) in KEYS order [(rad/s^2)^2 / Hz]
    sigma: Mapping[str, float]  # [rad/s^2], body axes
    weights: Mapping[int, float]  # missiles aboard -> fraction of the window

    def dominant_hz(self) -> dict[str, float]:
        """The frequency of each PSD's peak [Hz]."""
        return {k: float(self.frequency_hz[np.argmax(self.psd[:, i])]) for i, k in enumerate(KEYS)}


def realized_lines(s: Scenario, model: LauncherModel, n: np.ndarray) -> np.ndarray:
    """(len(n), 4): the complex amplitude of each road harmonic under each wheel for the scenario's own
    seed (the generated tracks' Fourier coefficients, shifted to each wheel's position)."""
    from gyromj.road import RoadProfile

    profile = RoadProfile.of(s)
    count = profile.grid.shape[1]
    coefficients = np.fft.rfft(profile.grid, axis=1) * (2.0 / count)  # A_k e^(i phi_k) of each track
    index = np.rint(n * s.road.length).astype(int)
    track = np.where(model.wheel_side > 0, 0, 1)
    shift = model.wheel_x - profile.front_axle_x  # the wheel reads the track at V t + x - x_front
    return coefficients[track][:, index].T * np.exp(2j * np.pi * n[:, None] * shift[None, :])


def launcher_spectra(s: Scenario, road: str = "expected") -> LauncherSpectra:
    """The spectral estimate of the paper's four figures for scenario s (an iso8608 road). road:
    "expected", over the road's random phases (the figure the paper's seeds estimate), or "realized",
    for the scenario's own seed (what one run over a whole period of the road measures)."""
    if road not in ("expected", "realized"):
        raise ValueError(f"road must be 'expected' or 'realized', not {road!r}")
    if s.fixed_base or s.excitation.kind == "pedestal":  # no launcher to vibrate: it is held or prescribed
        raise ValueError("fixed_base / excitation.kind: the spectral model needs the launcher free on its elements")
    if s.road.profile != "iso8608":
        raise ValueError(f"road.profile: the spectral model needs an iso8608 road, not {s.road.profile!r}")
    if not s.vehicle.speed > 0:
        raise ValueError("vehicle.speed: the spectral model needs the vehicle moving (V_p > 0)")
    n, power = road_lines(s)
    f = n * s.vehicle.speed
    nyquist = 0.5 / s.sim.ctrl_dt
    if f[-1] > nyquist:  # the run samples at the control rate: above its Nyquist it would alias
        raise ValueError(
            f"vehicle.speed: at {s.vehicle.speed:g} m/s the road's shortest waves ({s.road.band[1]:g} cycle/m) "
            f"reach {f[-1]:.4g} Hz, above the {nyquist:g} Hz the run's measurement can see"
        )
    dn = 1.0 / s.road.length
    weights = aboard_weights(s)
    psd = np.zeros((len(f), len(KEYS)))
    scene = launcher_scene(s)  # compiled once: each count of missiles aboard departs on a copy
    for aboard, weight in weights.items():
        model = launcher_model(s, aboard, scene)
        h = model.response(f)
        if road == "realized":  # each line's variance |Y_k|^2 / 2, spread over its df
            lines = np.einsum("foi,fi->fo", h, realized_lines(s, model, n))
            psd += weight * np.abs(lines) ** 2 / 2 / (dn * s.vehicle.speed)
            continue
        spectrum = cross_spectrum(s, model, n)
        out = np.einsum("foj,foj->fo", h @ spectrum, h.conj()).real  # diag(H S H*)
        # per unit track PSD Gd(n) [m^3] -> per Hz: Gd(n) dn = S(f) df with df = V dn
        psd += weight * out * (power / dn / s.vehicle.speed)[:, None]
    psd *= measurement(s, f)[:, None]
    df = dn * s.vehicle.speed
    sigma = {k: math.sqrt(float(psd[:, i].sum() * df)) for i, k in enumerate(KEYS)}
    return LauncherSpectra(f, psd, sigma, weights)
