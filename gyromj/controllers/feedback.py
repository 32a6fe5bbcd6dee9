"""The platform controller: programmed control from inverse dynamics plus LQR correction (paper §5).

Called by the run loop once per control period (zero-order hold between calls). With
``control.state_source`` = "ideal" (the default) it reads the scene's ideal sensors, not the true state:
the gyro gimbals' angle and rate sensors, the platform's attitude (quaternion) and rate gyro, and, for
the programmed control, the base's attitude, rate gyro and angular acceleration sensors. Noise and bias
per sensor are scenario options (off by default).

u = u_p + u_k, each term switched by ``control.mode``:

* u_p: ``mj_inverse`` on a copy of the model (Coulomb friction off: the engine's friction loss is a
  constraint, without an inverse) at the current base motion and the desired platform and gyro motion,
  plus, with ``control.friction_feedforward``, the model's friction loss times tanh(v / v_s) along each
  joint's desired relative rate v (the friction the desired motion meets);
* u_k = -K (x - x_p), K from :mod:`gyromj.controllers.lqr` on the engine's linearisation
  (:func:`gyromj.controllers.linearize.controlled_subsystem`).

With ``control.state_source`` = "sensors" or "estimator" the controller reads only the realisable
sensors (:mod:`gyromj.sensors`): x as read, or from the Kalman filter
(:mod:`gyromj.controllers.estimator`); and u_p comes from the platform alone on a free base that the
base IMU's readings drive, with nothing of the launcher's true state.

The command goes to ``d.ctrl`` unclipped; MuJoCo clips it to each motor's range. The controller
records, per motor, the unclipped peak and the fraction of control periods spent saturated.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from gyromj.arguments import not_a_file
from gyromj.compiled import bind
from gyromj.controllers import period
from gyromj.controllers.estimator import ROWS, FilterDesign, KalmanFilter, design_filter
from gyromj.controllers.linearize import SUBSYSTEM_JOINTS, controlled_subsystem
from gyromj.controllers.lqr import Gains, design, initial_weights
from gyromj.controllers.record import ControlRecord
from gyromj.errors import ConfigError
from gyromj.model import FREE_BASE, Scene, platform_on_free_base, sensor_slice
from gyromj.names import CORRECTION_MOTORS, SPIN_JOINTS
from gyromj.scenario import read_toml, scenario_dir
from gyromj.sensors import SensorSuite
from gyromj.summary import Part

# Platform joints within SUBSYSTEM_JOINTS and the inertial axis each one turns about (x, y, z).
PLATFORM_AXES = {"platform_roll": 0, "platform_pitch": 1, "platform_yaw": 2}
GYRO_JOINTS = tuple(j for j in SUBSYSTEM_JOINTS if j.startswith("gyro"))
NOISE_BLOCK = 250  # control periods of ideal-sensor noise drawn at once


def state_limits(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """x_max (14) and u_max (7) of the weight rule, in the order of SUBSYSTEM_JOINTS and the motors."""
    c = scene.scenario.control
    angles = [c.gyro_angle_max if j.startswith("gyro") else c.platform_angle_max for j in SUBSYSTEM_JOINTS]
    rates = [c.gyro_rate_max if j.startswith("gyro") else c.platform_rate_max for j in SUBSYSTEM_JOINTS]
    s = scene.scenario
    u_max = [s.platform.motor_limit] * 3 + [s.gyro1.torquer_limit] * 2 + [s.gyro2.torquer_limit] * 2
    return np.array(angles + rates), np.array(u_max)


def load_weights(scene: Scene) -> tuple[np.ndarray, np.ndarray, str]:
    """Q, R and where they came from, per ``control.weights``."""
    s = scene.scenario
    x_max, u_max = state_limits(scene)
    choice = s.control.weights
    if choice == "initial":
        q, r = initial_weights(x_max, u_max)
        return q, r, "initial (rule 5.7)"
    path = Path(choice)
    if choice == "optimized":
        path = scenario_dir() / f"{s.name}.weights.toml"
        if not path.is_file():
            raise ConfigError(
                f"control.weights = 'optimized': no optimized weights for scenario {s.name!r} "
                f"(expected {path.name}); run `gyromj tune {s.name}` or give a weights file"
            )
    if why := not_a_file(path):
        raise ConfigError(f"control.weights: {choice!r} is neither initial nor optimized, and as a file it {why}")
    raw = read_toml(path, "control.weights file")
    try:
        q = np.diag(np.asarray(raw["q"], dtype=float))
        r = np.diag(np.asarray(raw["r"], dtype=float))
    except (KeyError, ValueError, TypeError, RecursionError) as exc:
        raise ConfigError(f"control.weights file {str(path)!r}: needs arrays q (14) and r (7): {exc}") from None
    if q.shape != (14, 14) or r.shape != (7, 7):
        raise ConfigError(f"control.weights file {str(path)!r}: q must have 14 entries and r 7")
    if not (np.isfinite(q).all() and np.isfinite(r).all() and (np.diag(q) >= 0).all() and (np.diag(r) > 0).all()):
        raise ConfigError(f"control.weights file {str(path)!r}: q must be finite and >= 0, r finite and > 0")
    return q, r, str(path)


def controller_model(scene: Scene) -> Scene:
    """The scene as the controller believes it: every inertia off by control.model_inertia_error."""
    error = scene.scenario.control.model_inertia_error
    if error == 0.0:
        return scene
    model = copy.deepcopy(scene.model)
    believe_inertias(model, scene)
    return dataclasses.replace(scene, model=model)


def believe_inertias(model: mujoco.MjModel, scene: Scene) -> None:
    """Every inertia of model off by control.model_inertia_error, in place (masses as built: the paper's
    variant errs in inertia only)."""
    model.body_inertia[:] *= 1.0 + scene.scenario.control.model_inertia_error


def period_layout(model: mujoco.MjModel, ff_model: mujoco.MjModel, mount: str) -> period.Layout:
    """Where the control period reads and writes: the run model's sensors and motors, the feedforward
    model's joints (the run's model, or the realisable loop's free-base platform: both name their joints
    as the scene does)."""

    def addresses(values) -> np.ndarray:  # int64, the type the kernels are compiled for (MuJoCo's are int32)
        return np.array(values, dtype=np.int64)

    def qpos(j: str) -> int:
        return int(ff_model.joint(j).qposadr[0])

    def dof(j: str) -> int:
        return int(ff_model.joint(j).dofadr[0])

    def sensor(name: str) -> int:
        return sensor_slice(model, name).start

    gimbal_x = [SUBSYSTEM_JOINTS.index(j) for j in GYRO_JOINTS]
    return period.Layout(
        gimbal_sensors=addresses([sensor(f"{j}_{kind}") for kind in ("angle", "rate") for j in GYRO_JOINTS]),
        gimbal_x=addresses(gimbal_x + [period.RATE + i for i in gimbal_x]),
        platform_x=addresses([SUBSYSTEM_JOINTS.index(j) for j in PLATFORM_AXES]),
        platform_axis=addresses(list(PLATFORM_AXES.values())),
        platform_quat=sensor("platform_attitude"),
        platform_gyro=sensor("platform_imu_gyro"),
        base_quat=sensor(f"{mount}_attitude"),
        base_gyro=sensor(f"{mount}_imu_gyro"),
        base_angacc=sensor(f"{mount}_angacc"),
        platform_q=addresses([qpos(j) for j in PLATFORM_AXES]),
        platform_v=addresses([dof(j) for j in PLATFORM_AXES]),
        gyro_q=addresses([qpos(j) for j in GYRO_JOINTS]),
        gyro_v=addresses([dof(j) for j in GYRO_JOINTS]),
        motor_dofs=addresses([dof(j) for j in CORRECTION_MOTORS]),  # (each motor is named as its joint)
        motor_ids=addresses([model.actuator(a).id for a in CORRECTION_MOTORS]),
    )


def period_design(scene: Scene, believed: Scene, gains: Gains) -> period.Design:
    """The control period's constants: -K, the motors' limits, the friction feedforward's friction loss (the
    controller's belief of each motor joint's), the switches of control.mode, the ideal sensors' errors."""
    s, c, m = scene.scenario, scene.scenario.control, scene.model
    motor_ids = [m.actuator(a).id for a in CORRECTION_MOTORS]
    motor_dofs = [m.joint(j).dofadr[0] for j in CORRECTION_MOTORS]
    friction = believed.model.dof_frictionloss[motor_dofs] if c.friction_feedforward else np.zeros(len(motor_dofs))
    return period.Design(
        minus_K=np.ascontiguousarray(-gains.K),
        limits=m.actuator_ctrlrange[motor_ids, 1].copy(),
        friction=np.ascontiguousarray(friction, dtype=float),
        friction_velocity=float(c.friction_velocity),
        dt=float(s.sim.ctrl_dt),
        feedforward=c.mode in ("feedforward", "both"),
        friction_feedforward=bool(c.friction_feedforward),
        correction=c.mode in ("correction", "both"),
        cone=c.reference == "cone",
        angle_bias=float(c.angle_bias),
        rate_bias=float(c.rate_bias),
        angle_noise=bool(c.angle_noise),
        rate_noise=bool(c.rate_noise),
    )


def feedforward_model(believed: Scene, free_base: bool) -> mujoco.MjModel:
    """The model mj_inverse runs on: the controller's belief of the scene, or (the realisable loop) the gyro
    platform alone on a free base that the base IMU's readings drive (:func:`gyromj.model.platform_on_free_base`),
    so that the programmed control needs nothing of the launcher's true state. Coulomb friction off (the
    engine's friction loss is a constraint, without an inverse), and sensors off (mj_inverse would compute
    them for nothing; qfrc_inverse is bit for bit the same)."""
    if free_base:
        model = platform_on_free_base(believed)
        believe_inertias(model, believed)
    else:
        model = copy.deepcopy(believed.model)
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS | mujoco.mjtDisableBit.mjDSBL_SENSOR
    return model


class PlatformController:
    """The controller of one run (a run component). Its data: the LQR design (``gains``), the control
    period's :class:`~gyromj.controllers.period.Layout`, :class:`~gyromj.controllers.period.Design` and
    :class:`~gyromj.controllers.period.Work` (``layout``, ``design``, ``work``), the noise generator, and for
    the realisable loop its sensors and filter; its behaviour: the period's functions of
    :mod:`gyromj.controllers.period`, called once a period."""

    def __init__(self, scene: Scene, weights: tuple[np.ndarray, np.ndarray] | None = None):
        """weights: (Q, R) to use instead of control.weights (the tuner's candidates)."""
        s = scene.scenario
        c = s.control
        self.scene = scene
        self.mode = c.mode
        self.ctrl_dt = s.sim.ctrl_dt
        self.state_source = c.state_source
        believed = controller_model(scene)
        self.linearization = controlled_subsystem(believed)
        if weights is None:
            q, r, self.weights_source = load_weights(scene)
        else:
            (q, r), self.weights_source = weights, "given"
        self.gains: Gains = design(self.linearization.A, self.linearization.B, q, r, self.ctrl_dt, c.design)
        self.cone = (c.cone_half_angle, 2 * np.pi * c.cone_frequency) if c.reference == "cone" else None

        self.ff_model = feedforward_model(believed, free_base=self.state_source != "ideal")
        self.ff_data = mujoco.MjData(self.ff_model)
        # The period's data, packed once (period.pack: what the compiled entry points are handed); the named
        # tuples the rest of the controller reads are views of the same records (period.unpacked), so that
        # there is one copy of each array and the kernels' writes to Work are its values.
        layout = period_layout(scene.model, self.ff_model, s.platform.mount)
        self.packed = (period.pack(layout), period.pack(period_design(scene, believed, self.gains)),
                       period.pack(period.new_work()))  # fmt: skip
        self.layout, self.design, self.work = (
            period.unpacked(packed, kind)
            for packed, kind in zip(self.packed, (period.Layout, period.Design, period.Work))
        )
        # What this period decided, emitted to the loggers and the statistics (gyromj.components): the
        # period's reference and its work's torques, rewritten in place each period.
        self.record = ControlRecord(feedforward=self.work.u_p, correction=self.work.u_k)
        self.reference_now = np.zeros((3, 3))  # the period's reference (at rest: the zeros, never written)

        # The ideal sensors' noise, NOISE_BLOCK periods drawn at once (see _noise).
        self.rng = np.random.default_rng(s.seed + 1)
        self.noise_scales = np.array([c.angle_noise] * 7 + [c.rate_noise] * 7)
        self.noise_block = np.zeros((NOISE_BLOCK, 14))
        self.noise_row = NOISE_BLOCK if (c.angle_noise or c.rate_noise) else -1

        # The realisable loop: its sensors, the filter, the free base's inputs.
        self.sensors = SensorSuite(scene) if self.state_source != "ideal" else None
        self.delay_periods = round(s.sensors.delay / self.ctrl_dt)
        self.filter_design: FilterDesign | None = None
        if self.state_source == "estimator":
            self.filter_design = design_filter(self.linearization, s.sensors, self.ctrl_dt)
        self.filter: KalmanFilter | None = None
        self.last_pickoffs: np.ndarray | None = None
        self.last_correction = np.zeros(len(CORRECTION_MOTORS))
        self.reading = None  # the period's realisable measurements (gyromj.sensors.Reading)
        if self.sensors is not None:
            fm = self.ff_model
            self.spin_dofs = np.array([fm.joint(j).dofadr[0] for j in SPIN_JOINTS])
            self.spin_rates = np.array([s.gyro1.spin_rate, s.gyro2.spin_rate])
            self.free_q, self.free_v = fm.joint(FREE_BASE).qposadr[0], fm.joint(FREE_BASE).dofadr[0]
            self.gravity = fm.opt.gravity.copy()
            self.linear_acc = np.empty(3)
        self.bound: mujoco.MjData | None = None  # the run's data whose views are kept (see _bind)

    def _bind(self, d: mujoco.MjData) -> None:
        """Keep views of d's arrays, and the period's kernels bound to their types (again whenever another
        MjData is given)."""
        self.bound = d
        self.sd = d.sensordata
        self.run_frame, self.ff_frame = period.frame(d), period.frame(self.ff_data)
        self.d_ctrl = d.ctrl
        self.qfrc_inverse = self.ff_data.qfrc_inverse
        ref, packed = self.reference_now, self.packed
        self._ideal_inputs = bind(period.ideal_inputs_packed, self.sd, self.noise_block[0], self.run_frame,
                                  self.ff_frame, ref, *packed)  # fmt: skip
        self._command = bind(period.command_packed, self.qfrc_inverse, self.d_ctrl, ref, 0.0, *packed)

    # ---------------------------------------------------------------------------------------------

    def reference(self, t: float, out: np.ndarray | None = None) -> np.ndarray:
        """The desired inertial platform [roll, pitch, yaw], their rates and accelerations at time t, (3, 3)
        by row, into out (default self.reference_now, the period's; the zeros without a cone)."""
        out = self.reference_now if out is None else out
        if self.cone is not None:
            a, w = self.cone  # (yaw, pitch) on a circle of radius a: sinusoids in quadrature
            out[0] = [0.0, a * np.sin(w * t), a * np.cos(w * t)]
            out[1] = [0.0, a * w * np.cos(w * t), -a * w * np.sin(w * t)]
            out[2] = -(w**2) * out[0]
        return out

    def _reference_state(self, t: float) -> np.ndarray:
        """x_p at time t (before t = 0, the reference at t = 0), a new array."""
        x_p = np.zeros(14)
        if self.cone is not None:
            period.reference_state(self.reference(max(t, 0.0), np.zeros((3, 3))), self.layout, x_p)
        return x_p

    def measured_state(self, d: mujoco.MjData) -> np.ndarray:
        """x in the order of SUBSYSTEM_JOINTS (angles, then rates), from the sensors of
        ``control.state_source`` (the ideal ones: into self.work.x, which the next call overwrites)."""
        if d is not self.bound:
            self._bind(d)
        if self.sensors is not None:
            return self._realisable_state(d)
        period.ideal_state(self.sd, self._noise(), self.layout, self.design, self.work)
        return self.work.x

    def _noise(self) -> np.ndarray:
        """This period's ideal-sensor noise (7 angles, then 7 rates; not read without noise). The block holds
        NOISE_BLOCK periods, drawn at once: the generator's stream in the order of one draw a period (the
        angles', then the rates', of those that are on), each value loc + scale z as Generator.normal makes it."""
        row = self.noise_row
        if row < 0:
            return self.noise_block[0]
        if row == NOISE_BLOCK:
            on = self.noise_scales != 0
            z = self.rng.standard_normal((NOISE_BLOCK, int(on.sum())))
            self.noise_block[:, on] = 0.0 + self.noise_scales[on] * z
            row = 0
        self.noise_row = row + 1
        return self.noise_block[row]

    def _realisable_state(self, d: mujoco.MjData) -> np.ndarray:
        """x from the realisable sensors (and the attitude's error against the truth, for the figure)."""
        x = self._from_readings(d)
        truth = period.euler(*self.sd[self.layout.platform_quat : self.layout.platform_quat + 4].tolist())
        error = x[self.layout.platform_x] - np.array(truth)[self.layout.platform_axis]
        self.work.estimation_sq[:] += error * error
        return x

    def _readings_state(self, reading, last_pickoffs: np.ndarray) -> np.ndarray:
        """x as read: pick-offs, their first difference with last_pickoffs, the platform's attitude and rate."""
        x = np.empty(14)
        period.readings_state(reading.pickoffs, last_pickoffs, reading.platform_attitude, reading.platform_rate,
                              self.layout, self.design, x)  # fmt: skip
        return x

    def _from_readings(self, d: mujoco.MjData) -> np.ndarray:
        """x as read ("sensors": the gimbal rates by the pick-offs' first difference), or the Kalman
        filter's estimate ("estimator")."""
        reading = self.reading = self.sensors.read(d)
        if self.filter_design is None:
            last = reading.pickoffs if self.last_pickoffs is None else self.last_pickoffs
            self.last_pickoffs = reading.pickoffs
            return self._readings_state(reading, last)
        as_read = self._readings_state(reading, reading.pickoffs)  # (the gimbals' rates are not measured)
        y = np.concatenate([as_read[ROWS[row]] for row in self.filter_design.rows])
        # The filter follows the deviation from the reference, which the programmed control drives and the
        # correction alone corrects: the readings' reference is that of their own time.
        measured_at = self.bound.time - self.delay_periods * self.ctrl_dt
        y = y - self.filter_design.C @ self._reference_state(measured_at)
        if self.filter is None:  # started from the first readings, the gimbals' rates at rest
            self.filter = KalmanFilter(self.filter_design, as_read - self._reference_state(measured_at),
                                       self.delay_periods)  # fmt: skip
        return self.filter.step(y, self.last_correction) + self._reference_state(self.bound.time)

    def _measured_base_into_model(self) -> None:
        """The free base from the base IMU alone: its integrated attitude; its rate gyro's rate and that
        rate's derivative by difference (body axes, as the free joint's); its accelerometer's specific force f,
        turned to the world, plus gravity: the linear acceleration a = R f + g of the mount's centre of
        mass, where the IMU is."""
        ff, r, q, v = self.ff_frame, self.reading, self.free_q, self.free_v
        ff.qpos[q + 3 : q + 7] = self.sensors.base_quat
        ff.qvel[v + 3 : v + 6] = r.base_rate
        mujoco.mju_rotVecQuat(self.linear_acc, r.base_accel, self.sensors.base_quat)
        ff.qacc[v : v + 3] = self.linear_acc + self.gravity
        ff.qacc[v + 3 : v + 6] = r.base_angacc
        ff.qvel[self.spin_dofs] = self.spin_rates

    def feedforward(self, d: mujoco.MjData, reference: np.ndarray) -> np.ndarray:
        """u_p's inverse: the state mj_inverse reads for the desired motion (reference, (3, 3)) on the current
        base motion — the run's own (ideal sensors), or the free base the base IMU's readings drive — then
        mj_inverse and the friction feedforward's tanh. Returns the generalised force (qfrc_inverse)."""
        if d is not self.bound:
            self._bind(d)
        if self.reading is None:
            period.feedforward_inputs(self.sd, self.run_frame, self.ff_frame, reference, self.layout, self.design,
                                      self.work)  # fmt: skip
        else:
            self._measured_base_into_model()
            r = self.reading
            period.desired_joints(reference, r.base_attitude, r.base_rate, r.base_angacc, self.layout, self.ff_frame)
            period.friction_arguments(self.ff_frame, self.layout, self.design, self.work)
        self._inverse()
        return self.qfrc_inverse

    def _inverse(self) -> None:
        """mj_inverse on the feedforward model, and the friction feedforward's tanh of its joint rates."""
        mujoco.mj_inverse(self.ff_model, self.ff_data)
        if self.design.friction_feedforward:
            np.tanh(self.work.tanh_arg, out=self.work.friction_tanh)  # numpy's tanh: the figures were made with it

    def __call__(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        self.before_step(d)

    def before_step(self, d: mujoco.MjData) -> None:
        """Set d.ctrl of the seven correction motors for this control period (a run component)."""
        if d is not self.bound:
            self._bind(d)
        reference = self.reference(d.time)
        if self.sensors is None:  # the ideal sensors: the state and the inverse's input in one call
            self._ideal_inputs(self.sd, self._noise(), self.run_frame, self.ff_frame, reference, *self.packed)
            if self.design.feedforward:
                self._inverse()
        else:
            period.copy(self.measured_state(d), self.work.x)
            if self.design.feedforward:
                self.feedforward(d, reference)
        self._command(self.qfrc_inverse, self.d_ctrl, reference, d.time, *self.packed)
        if self.filter is not None:
            self.last_correction = self.work.u_k.copy()  # the filter's model input of the next period
        if self.cone is not None:  # (at rest the record's reference stays the zeros it was made with)
            self.record.reference[:3], self.record.reference[3:] = reference[0], reference[1]

    @property
    def periods(self) -> int:
        return int(self.work.figures[period.PERIODS])

    @property
    def itae(self) -> float:
        """integral of t |e| dt, rad s^2"""
        return float(self.work.figures[period.ITAE])

    @property
    def excess(self) -> float:
        """integral of sum_k max(0, |u_k| / u_max,k - 1) dt, s"""
        return float(self.work.figures[period.EXCESS])

    def summary(self) -> ControlFigures:
        """The control figures of the run."""
        n = max(self.periods, 1)
        figures = self.work.figures
        initial_error, last_unsettled = figures[period.INITIAL_ERROR], float(figures[period.LAST_UNSETTLED])
        displaced = bool(initial_error >= 1e-3)  # nan (no period ran): False
        settled = displaced and last_unsettled < self.periods * self.ctrl_dt - 1e-9
        return ControlFigures(
            mode=self.mode,
            lqr_design=self.gains.design,
            lqr_weights=self.weights_source,
            lqr_spectral_radius=self.gains.spectral_radius,
            itae_rad_s2=self.itae,
            # to 2 % of the initial displacement; None without one of at least 1 mrad, or not settled by the end
            settling_time_s=last_unsettled if settled else None,
            settled=settled if displaced else None,  # nothing to settle from: unmeasured, not False
            settling_reason=None
            if settled
            else (
                "not settled to 2 % of the initial error by the end of the run"
                if displaced
                else "no initial displacement of at least 1 mrad to settle from"
            ),
            max_abs_torque_nm={a: float(v) for a, v in zip(CORRECTION_MOTORS, self.work.peak_command)},
            saturation_fraction={a: float(v / n) for a, v in zip(CORRECTION_MOTORS, self.work.saturated)},
            # the largest attitude error after 0.5 s over the cone's half-angle (None without a cone)
            tracking_error_rel=float(figures[period.TRACKING_PEAK]) / self.cone[0] if self.cone is not None else None,
            state_source=self.state_source,
            estimation_rms_error_rad=self._estimation_error(),
        )

    def _estimation_error(self) -> dict[str, float] | None:
        """rms of the platform attitude the controller used minus the true one, per inertial axis and
        their norm [rad]."""
        if not self.periods:
            return None
        rms = np.sqrt(self.work.estimation_sq / self.periods)
        names = ("roll", "pitch", "yaw")
        out = {names[a]: float(rms[i]) for i, a in enumerate(self.layout.platform_axis.tolist())}
        out["total"] = float(np.sqrt((rms * rms).sum()))
        return out


@dataclass(frozen=True)
class ControlFigures(Part):
    """The platform controller's figures. itae_rad_s2: integral of t |e| dt of the platform's inertial
    attitude error [rad s^2]; settling_time_s: when the error last exceeded 2 % of its initial value [s]
    (None, with settling_reason, without an initial displacement or when it never settled);
    max_abs_torque_nm: the largest unclipped command per motor [N m]; saturation_fraction: the fraction of
    control periods each motor's command exceeded its limit [-]; tracking_error_rel: the cone's largest
    error after 0.5 s over its half-angle [-]; state_source: where the controller's state came from
    (control.state_source); estimation_rms_error_rad: rms of the platform attitude it used minus the true
    one, per inertial axis and their norm ("total") [rad]."""

    mode: str
    lqr_design: str
    lqr_weights: str
    lqr_spectral_radius: float
    itae_rad_s2: float
    settling_time_s: float | None
    settled: bool | None
    max_abs_torque_nm: Mapping[str, float]
    saturation_fraction: Mapping[str, float]
    tracking_error_rel: float | None
    settling_reason: str | None = None
    state_source: str = "ideal"
    estimation_rms_error_rad: Mapping[str, float] | None = None

    @property
    def unmeasured(self) -> Mapping[str, str]:
        out = {"settling_time_s": self.settling_reason} if self.settling_time_s is None and self.settling_reason else {}
        if self.settled is None:
            out["settled"] = self.settling_reason
        if self.tracking_error_rel is None:
            out["tracking_error_rel"] = "no cone reference"
        if self.estimation_rms_error_rad is None:
            out["estimation_rms_error_rad"] = "no control period ran"
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "control_mode": self.mode,
            "lqr_design": self.lqr_design,
            "lqr_weights": self.lqr_weights,
            "lqr_spectral_radius": self.lqr_spectral_radius,
            "platform_itae_rad_s2": self.itae_rad_s2,
            "settling_time_s": self.settling_time_s,
            "settled": self.settled,
            "max_abs_torque_nm": dict(self.max_abs_torque_nm),
            "saturation_fraction": dict(self.saturation_fraction),
            "tracking_error_rel": self.tracking_error_rel,
            "state_source": self.state_source,
            "estimation_rms_error_rad": None
            if self.estimation_rms_error_rad is None
            else dict(self.estimation_rms_error_rad),
        }
