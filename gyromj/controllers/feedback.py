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
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from gyromj import kernels
from gyromj.controllers.estimator import FilterDesign, KalmanFilter, design_filter
from gyromj.controllers.linearize import SUBSYSTEM_JOINTS, controlled_subsystem
from gyromj.controllers.lqr import Gains, design, initial_weights
from gyromj.errors import ConfigError
from gyromj.model import FREE_BASE, Scene, platform_on_free_base, sensor_slice
from gyromj.names import CORRECTION_MOTORS, SPIN_JOINTS
from gyromj.rotations import euler
from gyromj.scenario import scenario_dir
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
    if not path.is_file():
        raise ConfigError(f"control.weights: {choice!r} is neither initial, optimized nor an existing file")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
        q = np.diag(np.asarray(raw["q"], dtype=float))
        r = np.diag(np.asarray(raw["r"], dtype=float))
    except (tomllib.TOMLDecodeError, KeyError, ValueError, TypeError, OSError) as exc:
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


def euler_rates(angles, body_rate) -> tuple[float, float, float]:
    """The z-y-x Euler angles' rates [roll, pitch, yaw] of a body at angles [roll, pitch, yaw] turning at
    body_rate (body axes x, y, z), rad/s."""
    roll, pitch, _ = angles
    wx, wy, wz = body_rate
    s, c, tan = math.sin(roll), math.cos(roll), math.tan(pitch)
    return (wx + (s * wy + c * wz) * tan, c * wy - s * wz, (s * wy + c * wz) / math.cos(pitch))


class PlatformController:
    """The controller of one run (stateful: statistics, noise generator)."""

    def __init__(self, scene: Scene, weights: tuple[np.ndarray, np.ndarray] | None = None):
        """weights: (Q, R) to use instead of control.weights (the tuner's candidates)."""
        s = scene.scenario
        self.scene = scene
        self.mode = s.control.mode
        self.ctrl_dt = s.sim.ctrl_dt
        believed = controller_model(scene)
        self.linearization = controlled_subsystem(believed)
        if weights is None:
            q, r, self.weights_source = load_weights(scene)
        else:
            (q, r), self.weights_source = weights, "given"
        self.gains: Gains = design(self.linearization.A, self.linearization.B, q, r, self.ctrl_dt, s.control.design)
        m = scene.model
        self.motor_ids = np.array([m.actuator(a).id for a in CORRECTION_MOTORS])
        self.limits = m.actuator_ctrlrange[self.motor_ids, 1].copy()
        # Feedforward model: the controller's belief, Coulomb friction off.
        self.ff_model = copy.deepcopy(believed.model)
        self.ff_model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
        # Nor its sensors: mj_inverse would compute them for nothing (qfrc_inverse is bit for bit the same).
        self.ff_model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
        self.ff_data = mujoco.MjData(self.ff_model)
        # Programmed control of the friction: the model's friction loss on each motor's joint.
        motor_dofs = np.array([m.joint(j).dofadr[0] for j in CORRECTION_MOTORS])
        self.friction = believed.model.dof_frictionloss[motor_dofs].copy() if s.control.friction_feedforward else None
        self.friction_velocity = s.control.friction_velocity
        # (addresses as int64, the type gyromj.kernels are compiled for: MuJoCo's own are int32)
        self.s_dofs = np.array([m.joint(j).dofadr[0] for j in SUBSYSTEM_JOINTS], dtype=np.int64)
        self.s_qadr = np.array([m.joint(j).qposadr[0] for j in SUBSYSTEM_JOINTS], dtype=np.int64)
        # Motor k drives SUBSYSTEM_JOINTS[motor_joint[k]] (motor names are their joints' names).
        self.motor_joint = np.array([SUBSYSTEM_JOINTS.index(a) for a in CORRECTION_MOTORS])

        # Where each state comes from, resolved once (x: angles of SUBSYSTEM_JOINTS, then their rates).
        self.gyro_pos = np.array([SUBSYSTEM_JOINTS.index(j) for j in GYRO_JOINTS])
        self.gyro_angle = np.array([sensor_slice(m, f"{j}_angle").start for j in GYRO_JOINTS])
        self.gyro_rate = np.array([sensor_slice(m, f"{j}_rate").start for j in GYRO_JOINTS])
        self.platform_pos = np.array([SUBSYSTEM_JOINTS.index(j) for j in PLATFORM_AXES])
        self.platform_axis = np.array(list(PLATFORM_AXES.values()))
        self.ff_platform_q = self.s_qadr[self.platform_pos]
        self.ff_platform_v = self.s_dofs[self.platform_pos]
        self.ff_gyro_q = self.s_qadr[self.gyro_pos]
        self.ff_gyro_v = self.s_dofs[self.gyro_pos]
        self.platform_quat = sensor_slice(m, "platform_attitude")
        self.platform_gyro = sensor_slice(m, "platform_imu_gyro")
        mount = s.platform.mount
        self.base_quat = sensor_slice(m, f"{mount}_attitude")
        self.base_gyro = sensor_slice(m, f"{mount}_imu_gyro")
        self.base_angacc = sensor_slice(m, f"{mount}_angacc")
        self.base_angacc_local = np.empty(3)
        self.rng = np.random.default_rng(s.seed + 1)
        self.noise = (s.control.angle_noise, s.control.rate_noise)
        self.bias = (s.control.angle_bias, s.control.rate_bias)
        c = s.control
        self.cone = (c.cone_half_angle, 2 * np.pi * c.cone_frequency) if c.reference == "cone" else None
        # Where the state comes from: the ideal sensors, or the realisable ones read raw or filtered.
        self.state_source = c.state_source
        self.sensors = SensorSuite(scene) if self.state_source != "ideal" else None
        self.filter_design: FilterDesign | None = None
        self.filter: KalmanFilter | None = None
        self.delay_periods = round(s.sensors.delay / self.ctrl_dt)
        if self.state_source == "estimator":
            self.filter_design = design_filter(self.linearization, s.sensors, self.ctrl_dt)
        self.last_pickoffs: np.ndarray | None = None
        self.last_correction = np.zeros(len(CORRECTION_MOTORS))
        self.reading = None  # the period's realisable measurements (gyromj.sensors.Reading)
        self.estimation_sq = np.zeros(3)
        # statistics (gyromj.kernels.account): the running figures, each motor's peak command and saturated periods
        self.figures = np.zeros(6)
        self.figures[kernels.INITIAL_ERROR] = np.nan  # none yet
        self.saturated = np.zeros(len(CORRECTION_MOTORS))
        self.peak_command = np.zeros(len(CORRECTION_MOTORS))
        # The per-period path, resolved once: index arrays fused, views of the arrays kept (a property
        # read of MjData makes a new numpy view each time), constants made once.
        self.direct_x = np.concatenate([self.gyro_pos, 7 + self.gyro_pos])
        self.direct_sensor = np.concatenate([self.gyro_angle, self.gyro_rate])
        self.motor_dofs = self.s_dofs[self.motor_joint]
        self.axis_order = tuple(self.platform_axis.tolist())
        self.at_rest = np.zeros(3)  # the fixed reference's angle, rate and acceleration, never written
        self.x_p_at_rest = np.zeros(14)
        self.feedforward_on = self.mode in ("feedforward", "both")
        self.correction_on = self.mode in ("correction", "both")
        dd = self.ff_data
        # the state mj_inverse reads (not ctrl: the inverse gives the whole generalised force, actuation and all)
        self.ff_arrays = (dd.qpos, dd.qvel, dd.qacc, dd.mocap_pos, dd.mocap_quat)
        self.ff_qfrc = dd.qfrc_inverse
        # For gyromj.kernels: addresses as int64 arrays, -K once, the period's outputs written in place.
        self.quat_at, self.gyro_at = self.platform_quat.start, self.platform_gyro.start
        self.base_at = np.array([self.base_quat.start, self.base_gyro.start, self.base_angacc.start])
        self.desired_at = np.concatenate([self.ff_platform_q, self.ff_platform_v, self.ff_gyro_q, self.ff_gyro_v])
        self.minus_K = np.ascontiguousarray(-self.gains.K)
        self.switches = np.array(
            [self.feedforward_on, self.friction is not None, self.correction_on, self.cone is not None]
        )
        self.friction_of_motor = self.friction if self.friction is not None else np.zeros(len(CORRECTION_MOTORS))
        angle_noise, rate_noise = self.noise
        self.errors = np.array([*self.bias, bool(angle_noise), bool(rate_noise)], dtype=float)
        self.noise_scales = np.array([angle_noise] * 7 + [rate_noise] * 7)
        self.noise_on = bool(angle_noise or rate_noise)
        self.noise_block, self.noise_row = np.zeros((NOISE_BLOCK, 14)), NOISE_BLOCK if self.noise_on else -1
        self.x = np.empty(14)
        # u_p and u_k are written where the logs read them
        self.u_p, self.u_k = scene.control.feedforward, scene.control.correction
        self.tanh_arg, self.friction_tanh = np.zeros(len(CORRECTION_MOTORS)), np.zeros(len(CORRECTION_MOTORS))
        if self.state_source != "ideal":
            self._use_free_base(believed)
        self.bound: mujoco.MjData | None = None  # the run's data whose views are kept (see _bind)

    def _use_free_base(self, believed: Scene) -> None:
        """The realisable loop's feedforward model: the gyro platform alone on a free base, which the base
        IMU's readings drive (:func:`gyromj.model.platform_on_free_base`), so that the programmed control
        needs nothing of the launcher's true state; the controller's belief in the inertias as above."""
        s = believed.scenario
        fm = platform_on_free_base(believed)
        believe_inertias(fm, believed)
        fm.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS | mujoco.mjtDisableBit.mjDSBL_SENSOR
        self.ff_model, self.ff_data = fm, mujoco.MjData(fm)
        qadr = {fm.joint(i).name: fm.jnt_qposadr[i] for i in range(fm.njnt)}
        dofadr = {fm.joint(i).name: fm.jnt_dofadr[i] for i in range(fm.njnt)}
        platform = [SUBSYSTEM_JOINTS[i] for i in self.platform_pos]
        gyros = [SUBSYSTEM_JOINTS[i] for i in self.gyro_pos]
        self.ff_platform_q = np.array([qadr[j] for j in platform])
        self.ff_platform_v = np.array([dofadr[j] for j in platform])
        self.ff_gyro_q = np.array([qadr[j] for j in gyros])
        self.ff_gyro_v = np.array([dofadr[j] for j in gyros])
        self.motor_dofs = np.array([dofadr[j] for j in CORRECTION_MOTORS], dtype=np.int64)  # named as their joints
        # the rotors at their commanded speed (the spin motors' speed loops hold it)
        self.spin_dofs = np.array([dofadr[j] for j in SPIN_JOINTS])
        self.spin_rates = np.array([s.gyro1.spin_rate, s.gyro2.spin_rate])
        self.free_q, self.free_v = qadr[FREE_BASE], dofadr[FREE_BASE]
        self.gravity = fm.opt.gravity.copy()
        self.linear_acc = np.empty(3)
        dd = self.ff_data
        self.ff_arrays = (dd.qpos, dd.qvel, dd.qacc, dd.mocap_pos, dd.mocap_quat)
        self.ff_qfrc = dd.qfrc_inverse

    def _bind(self, d: mujoco.MjData) -> None:
        """Keep views of d's arrays for the per-period path (again whenever another MjData is given)."""
        self.bound = d
        self.sd = d.sensordata
        self.d_arrays = (d.qpos, d.qvel, d.qacc, d.mocap_pos, d.mocap_quat)
        self.d_ctrl = d.ctrl
        # gyromj.kernels' arguments that stay for the run: ideal_state's (after sd, before the noise's row) and
        # feedforward_inputs' (after sd, before the reference)
        self.state_args = (
            self.direct_sensor,
            self.direct_x,
            self.platform_pos,
            self.quat_at,
            self.gyro_at,
            self.errors,
            self.noise_block,
            self.x,
            self.estimation_sq,
        )
        self.inverse_args = (
            *self.d_arrays,
            *self.ff_arrays,
            self.base_at,
            self.desired_at,
            self.platform_axis,
            self.motor_dofs,
            self.friction_velocity,
            self.base_angacc_local,
            self.tanh_arg,
        )

    # ---------------------------------------------------------------------------------------------

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired inertial platform [roll, pitch, yaw], rates and accelerations at time t."""
        if self.cone is None:
            zero = np.zeros(3)
            return zero, zero.copy(), zero.copy()
        a, w = self.cone  # (yaw, pitch) on a circle of radius a: sinusoids in quadrature
        angle = np.array([0.0, a * np.sin(w * t), a * np.cos(w * t)])
        rate = np.array([0.0, a * w * np.cos(w * t), -a * w * np.sin(w * t)])
        acc = -(w**2) * angle
        return angle, rate, acc

    def measured_state(self, d: mujoco.MjData) -> np.ndarray:
        """x in the order of SUBSYSTEM_JOINTS (angles, then rates), from the sensors of
        ``control.state_source`` (the ideal ones: gyromj.kernels.ideal_state, into self.x, which the next
        call overwrites)."""
        if d is not self.bound:
            self._bind(d)
        if self.sensors is not None:
            return self._realisable_state(d)
        kernels.ideal_state(self.sd, *self.state_args, self._noise_row())
        return self.x

    def _noise_row(self) -> int:
        """This period's row of ideal-sensor noise in self.noise_block (7 angles, then 7 rates; -1 without
        noise). The block holds NOISE_BLOCK periods, drawn at once: the generator's stream in the order of
        one draw a period (the angles', then the rates', of those that are on), each value loc + scale z as
        Generator.normal makes it."""
        row = self.noise_row
        if row == NOISE_BLOCK:
            on = self.noise_scales != 0
            z = self.rng.standard_normal((NOISE_BLOCK, int(on.sum())))
            self.noise_block[:, on] = 0.0 + self.noise_scales[on] * z
            row = 0
        if row >= 0:
            self.noise_row = row + 1
        return row

    def _realisable_state(self, d: mujoco.MjData) -> np.ndarray:
        """x from the realisable sensors (and the attitude's error against the truth, for the figure)."""
        x = self._from_readings(d)
        error = x[self.platform_pos] - euler(*self.sd[self.platform_quat].tolist())  # the truth, for the figure
        self.estimation_sq += error * error
        return x

    def _from_readings(self, d: mujoco.MjData) -> np.ndarray:
        """x as read ("sensors": the gimbal rates by the pick-offs' first difference), or the Kalman
        filter's estimate ("estimator")."""
        reading = self.reading = self.sensors.read(d)
        if self.filter_design is not None:
            # The model's rate states are the attitude angles' derivatives: the rate gyro's body rates turned
            # into them (at the cone's 50 mrad the two differ by angle x rate, 8e-3 rad/s).
            y = np.concatenate(
                [
                    {
                        "pickoffs": reading.pickoffs,
                        "encoders": reading.platform_attitude,
                        "platform_rate": euler_rates(reading.platform_attitude, reading.platform_rate),
                    }[row]
                    for row in self.filter_design.rows
                ]
            )
            # The filter follows the deviation from the reference, which the programmed control drives
            # and the correction alone corrects: the readings' reference is that of their own time.
            measured_at = self.bound.time - self.delay_periods * self.ctrl_dt
            y = y - self.filter_design.C @ self._reference_state(measured_at)
            if self.filter is None:  # started from the first readings, the gimbals' rates at rest
                x0 = np.zeros(14)
                x0[self.gyro_pos] = reading.pickoffs
                x0[self.platform_pos] = reading.platform_attitude[self.platform_axis]
                x0[7 + self.platform_pos] = euler_rates(reading.platform_attitude, reading.platform_rate)
                x0 -= self._reference_state(measured_at)
                self.filter = KalmanFilter(self.filter_design, x0, self.delay_periods)
            return self.filter.step(y, self.last_correction) + self._reference_state(self.bound.time)
        x = np.empty(14)
        x[self.gyro_pos] = reading.pickoffs
        last = reading.pickoffs if self.last_pickoffs is None else self.last_pickoffs
        x[7 + self.gyro_pos] = (reading.pickoffs - last) / self.ctrl_dt
        self.last_pickoffs = reading.pickoffs
        x[self.platform_pos] = reading.platform_attitude[self.platform_axis]
        x[7 + self.platform_pos] = euler_rates(reading.platform_attitude, reading.platform_rate)
        return x

    def _reference_state(self, t: float) -> np.ndarray:
        """x_p at time t: the reference's platform angles and rates, the gyros at their null (before
        t = 0, the reference at t = 0)."""
        if self.cone is None:
            return self.x_p_at_rest
        ref, ref_rate, _ = self.reference(max(t, 0.0))
        return self._state_of_reference(ref, ref_rate)

    def _state_of_reference(self, ref: np.ndarray, ref_rate: np.ndarray) -> np.ndarray:
        """x_p of the reference's platform angles and rates, the gyros at their null."""
        x_p = np.zeros(14)
        x_p[self.platform_pos] = ref[self.platform_axis]
        x_p[7 + self.platform_pos] = ref_rate[self.platform_axis]
        return x_p

    def _measured_base_into_model(self) -> None:
        """The free base from the base IMU alone: its integrated attitude; its rate gyro's rate and that
        rate's derivative by difference (body axes, as the free joint's); its accelerometer's specific force f,
        turned to the world, plus gravity: the linear acceleration a = R f + g of the mount's centre of
        mass, where the IMU is."""
        qpos, qvel, qacc = self.ff_arrays[:3]
        r, q, v = self.reading, self.free_q, self.free_v
        qpos[q + 3 : q + 7] = self.sensors.base_quat
        qvel[v + 3 : v + 6] = r.base_rate
        mujoco.mju_rotVecQuat(self.linear_acc, r.base_accel, self.sensors.base_quat)
        qacc[v : v + 3] = self.linear_acc + self.gravity
        qacc[v + 3 : v + 6] = r.base_angacc
        qvel[self.spin_dofs] = self.spin_rates

    def _feedforward_inputs(self, ref: np.ndarray, ref_rate: np.ndarray, ref_acc: np.ndarray) -> None:
        """The state mj_inverse reads for the desired motion on the current base motion: the run's own
        (ideal sensors: gyromj.kernels.feedforward_inputs), or the free base the base IMU's readings drive."""
        if self.reading is None:
            kernels.feedforward_inputs(self.sd, *self.inverse_args, ref, ref_rate, ref_acc)
            return
        self._measured_base_into_model()
        qpos, qvel, qacc = self.ff_arrays[:3]
        r = self.reading
        a = self.platform_axis  # small angles: joint = inertial - base, about the same axis
        qpos[self.ff_platform_q] = ref[a] - r.base_attitude[a]
        qvel[self.ff_platform_v] = ref_rate[a] - r.base_rate[a]
        qacc[self.ff_platform_v] = ref_acc[a] - r.base_angacc[a]
        qpos[self.ff_gyro_q] = 0.0  # the gyros held at their null, at rest in the platform
        qvel[self.ff_gyro_v] = 0.0
        qacc[self.ff_gyro_v] = 0.0
        np.divide(qvel[self.motor_dofs], self.friction_velocity, out=self.tanh_arg)

    def feedforward(self, d: mujoco.MjData, ref: np.ndarray, ref_rate: np.ndarray, ref_acc: np.ndarray) -> np.ndarray:
        """u_p: the motor torques mj_inverse finds for the desired motion on the current base motion, plus,
        with the friction feedforward, the bearings' Coulomb friction along the desired relative motion,
        smoothed near rest (into self.u_p)."""
        if d is not self.bound:
            self._bind(d)
        self._feedforward_inputs(ref, ref_rate, ref_acc)
        self._inverse()
        return self.u_p

    def _inverse(self) -> None:
        """mj_inverse on the feedforward model, and the friction feedforward's tanh of its joint rates."""
        mujoco.mj_inverse(self.ff_model, self.ff_data)
        if self.friction is not None:
            np.tanh(self.tanh_arg, out=self.friction_tanh)  # numpy's tanh: the one the figures were made with

    def __call__(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        self.before_step(d)

    def before_step(self, d: mujoco.MjData) -> None:
        """Set d.ctrl of the seven correction motors for this control period (a run component)."""
        if d is not self.bound:
            self._bind(d)
        if self.cone is None:
            ref = ref_rate = ref_acc = self.at_rest
            x_p = self.x_p_at_rest
        else:
            ref, ref_rate, ref_acc = self.reference(d.time)
            x_p = self._state_of_reference(ref, ref_rate)
        if self.sensors is None:  # the ideal sensors: the state and the inverse's input in one call
            x = self.x
            kernels.ideal_inputs(self.sd, *self.state_args, self._noise_row(), self.feedforward_on,
                                 *self.inverse_args, ref, ref_rate, ref_acc)  # fmt: skip
            if self.feedforward_on:
                self._inverse()
        else:
            x = self.measured_state(d)
            if self.feedforward_on:
                self.feedforward(d, ref, ref_rate, ref_acc)
        u_k = self.u_k
        kernels.command(
            self.ff_qfrc,
            self.motor_dofs,
            self.friction_of_motor,
            self.friction_tanh,
            self.minus_K,
            x,
            x_p,
            self.switches,
            self.u_p,
            u_k,
            self.d_ctrl,
            self.motor_ids,
            d.time,
            self.ctrl_dt,
            self.limits,
            self.platform_pos,
            self.figures,
            self.peak_command,
            self.saturated,
        )
        if self.filter is not None:
            self.last_correction = u_k.copy()  # the filter's model input of the next period
        if self.cone is not None:  # (at rest the record's reference stays the zeros it was made with)
            record = self.scene.control
            record.reference[:3], record.reference[3:] = ref, ref_rate

    @property
    def periods(self) -> int:
        return int(self.figures[kernels.PERIODS])

    @property
    def itae(self) -> float:
        """integral of t |e| dt, rad s^2"""
        return float(self.figures[kernels.ITAE])

    @property
    def excess(self) -> float:
        """integral of sum_k max(0, |u_k| / u_max,k - 1) dt, s"""
        return float(self.figures[kernels.EXCESS])

    def summary(self) -> ControlFigures:
        """The control figures of the run."""
        n = max(self.periods, 1)
        figures = self.figures
        initial_error, last_unsettled = figures[kernels.INITIAL_ERROR], float(figures[kernels.LAST_UNSETTLED])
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
            max_abs_torque_nm={a: float(v) for a, v in zip(CORRECTION_MOTORS, self.peak_command)},
            saturation_fraction={a: float(v / n) for a, v in zip(CORRECTION_MOTORS, self.saturated)},
            # the largest attitude error after 0.5 s over the cone's half-angle (None without a cone)
            tracking_error_rel=float(figures[kernels.TRACKING_PEAK]) / self.cone[0] if self.cone is not None else None,
            state_source=self.state_source,
            estimation_rms_error_rad=self._estimation_error(),
        )

    def _estimation_error(self) -> dict[str, float] | None:
        """rms of the platform attitude the controller used minus the true one, per inertial axis and
        their norm [rad]."""
        if not self.periods:
            return None
        rms = np.sqrt(self.estimation_sq / self.periods)
        names = ("roll", "pitch", "yaw")
        out = {names[a]: float(rms[i]) for i, a in enumerate(self.axis_order)}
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
