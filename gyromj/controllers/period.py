"""The control period's arithmetic, written once (paper §5): sensors -> state, Euler angles and rates,
the inverse-dynamics feedforward's inputs, the LQR correction, the command and its running figures.

Each step is a plain function on floats and numpy arrays, with the quantities named. numba compiles these
same functions (:func:`gyromj.compiled.njit`): the compiled path *is* this code, and its interpreted run
(``fn.py_func``) is the readable reference that tests/test_period.py holds it to on random inputs; the
physics tests hold the functions to closed-form laws (tests/test_period.py, tests/test_control.py).
Both the ideal-sensor loop and the realisable one (gyromj.controllers.feedback) call them.

The period's state x is in the order of ``SUBSYSTEM_JOINTS``: the seven joints' angles, then their rates
[rad, rad/s]; u in the order of ``CORRECTION_MOTORS`` [N m]. A reference is a (3, 3) array: the desired
inertial platform [roll, pitch, yaw] [rad], their rates [rad/s] and accelerations [rad/s^2] by row.

The kernels take a few structured arguments, named tuples of arrays that a run fills once:
:class:`Layout` (where each quantity lives), :class:`Design` (the controller's constants), :class:`Work`
(what a period writes, and the running figures) and :class:`Frame` (the state ``mj_inverse`` reads).
Adding a quantity is one field here and its use.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from gyromj.compiled import njit, warm_up_with
from gyromj.rotations import euler as _euler

# The running figures in Work.figures, in order: periods, ITAE [rad s^2], excess [s], initial error [rad]
# (nan: none yet), last unsettled time [s], tracking peak [rad].
PERIODS, ITAE, EXCESS, INITIAL_ERROR, LAST_UNSETTLED, TRACKING_PEAK = range(6)
GIMBALS = 4  # the gyros' gimbal joints in x: angles at Layout.gimbal_x[:4], rates at Layout.gimbal_x[4:]
RATE = 7  # a joint's rate sits 7 places after its angle in x


class Layout(NamedTuple):
    """Where the period reads and writes (int64 addresses, resolved once a run).

    gimbal_sensors (8,): sensordata addresses of the gyro gimbals' angle sensors, then their rate sensors;
    gimbal_x (8,): their places in x. platform_x (3,): the platform joints' angles' places in x;
    platform_axis (3,): the inertial axis (0 x, 1 y, 2 z) each turns about. platform_quat, platform_gyro,
    base_quat, base_gyro, base_angacc: sensordata addresses of the platform's attitude quaternion and rate
    gyro (body axes), and the base's attitude, rate gyro and angular acceleration (world axes).
    platform_q, platform_v (3,), gyro_q, gyro_v (4,): the feedforward model's qpos and dof addresses of the
    platform's and the gimbals' joints; motor_dofs (7,): the dof each motor drives there; motor_ids (7,):
    the motors' actuator ids in the run's model."""

    gimbal_sensors: np.ndarray
    gimbal_x: np.ndarray
    platform_x: np.ndarray
    platform_axis: np.ndarray
    platform_quat: int
    platform_gyro: int
    base_quat: int
    base_gyro: int
    base_angacc: int
    platform_q: np.ndarray
    platform_v: np.ndarray
    gyro_q: np.ndarray
    gyro_v: np.ndarray
    motor_dofs: np.ndarray
    motor_ids: np.ndarray


class Design(NamedTuple):
    """The controller's constants. minus_K (7, 14): -K of u_k = -K x* (eq. 5.4); limits (7,): each motor's
    torque limit [N m]; friction (7,): the Coulomb friction loss on each motor's joint [N m];
    friction_velocity: the rate at which tanh(v / v_s) smooths it [rad/s]; dt: the control period [s];
    feedforward, friction_feedforward, correction, cone: whether u_p, its friction term, u_k and the cone
    reference are on; angle_bias, rate_bias [rad, rad/s]: added to every ideal angle and rate; angle_noise,
    rate_noise: whether the ideal sensors' noise is added."""

    minus_K: np.ndarray
    limits: np.ndarray
    friction: np.ndarray
    friction_velocity: float
    dt: float
    feedforward: bool
    friction_feedforward: bool
    correction: bool
    cone: bool
    angle_bias: float
    rate_bias: float
    angle_noise: bool
    rate_noise: bool


class Work(NamedTuple):
    """What a period writes (in place). x, x_p (14,): the state and the reference's; base_angacc (3,): the
    base's angular acceleration in its own axes; tanh_arg, friction_tanh (7,): each motor joint's desired
    rate over friction_velocity, and its tanh; u_p, u_k (7,): the programmed and corrective torques [N m];
    figures (6,): the running figures (indices above); peak_command, saturated (7,): each motor's largest
    |u| [N m] and periods over its limit; estimation_sq (3,): the squared error the ideal sensors' bias and
    noise added to the platform's attitude, summed [rad^2]."""

    x: np.ndarray
    x_p: np.ndarray
    base_angacc: np.ndarray
    tanh_arg: np.ndarray
    friction_tanh: np.ndarray
    u_p: np.ndarray
    u_k: np.ndarray
    figures: np.ndarray
    peak_command: np.ndarray
    saturated: np.ndarray
    estimation_sq: np.ndarray


class Frame(NamedTuple):
    """The arrays of an MjData that mj_inverse reads (not ctrl: the inverse gives the whole generalised force)."""

    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray


def frame(d) -> Frame:
    """The Frame of MjData d (views: writing them writes d)."""
    return Frame(d.qpos, d.qvel, d.qacc, d.mocap_pos, d.mocap_quat)


def new_work() -> Work:
    """A run's Work, zeroed, with no initial error yet."""
    w = Work(*(np.zeros(n) for n in (14, 14, 3, 7, 7, 7, 7, 6, 7, 7, 3)))
    w.figures[INITIAL_ERROR] = np.nan
    return w


def pack(values: tuple) -> np.ndarray:
    """A Layout, Design or Work as a one-element record array with the same fields, which the run hands the
    compiled entry points (:func:`ideal_inputs_packed`, :func:`command_packed`): a call unboxes it as one
    pointer where a named tuple is unboxed field by field (Layout, Design and Work: 0.24 against 1.17 us a
    call, measured; as a record *scalar*, 8.8 us). :func:`unpacked` gives the tuple of its fields' views."""
    fields = [(name, np.asarray(v).dtype, np.shape(v)) for name, v in zip(values._fields, values)]
    packed = np.zeros(1, dtype=np.dtype(fields, align=True)).view(np.recarray)  # (fields by name in Python too)
    for name, v in zip(values._fields, values):
        packed[name][0] = v
    return packed


def unpacked(packed: np.ndarray, kind: type) -> tuple:
    """The named tuple (kind) of a packed record's fields: its arrays are views (writing one writes the
    record); a scalar field is a copy (Layout's and Design's are constants of the run)."""
    return kind(*(packed[name][0] for name in kind._fields))


# ---------------------------------------------------------------------------------------------------
# Kinematics


# z-y-x Euler angles of a unit quaternion: gyromj.rotations.euler, compiled.
euler = njit(_euler)


@njit
def euler_rates(roll: float, pitch: float, wx: float, wy: float, wz: float) -> tuple[float, float, float]:
    """The z-y-x Euler angles' rates [roll, pitch, yaw] of a body at (roll, pitch) turning at body rate
    (wx, wy, wz) [rad/s]: the kinematic equations d(phi, theta, psi)/dt = E(phi, theta)^-1 omega_body, with
    phi' = wx + (sin phi wy + cos phi wz) tan theta, theta' = cos phi wy - sin phi wz,
    psi' = (sin phi wy + cos phi wz) / cos theta (singular at theta = +-pi/2, gimbal lock)."""
    s, c = math.sin(roll), math.cos(roll)
    across = s * wy + c * wz  # the body rate's part about the yawed, pitched frame's z
    return wx + across * math.tan(pitch), c * wy - s * wz, across / math.cos(pitch)


@njit
def rotate_by_inverse(out: np.ndarray, v: np.ndarray, q: np.ndarray) -> None:
    """out = v turned by the inverse of unit quaternion q (a world vector into q's body axes): MuJoCo's
    mju_negQuat then mju_rotVecQuat, operation for operation (engine_util_spatial.c)."""
    w, x, y, z = q[0], -q[1], -q[2], -q[3]
    if v[0] == 0 and v[1] == 0 and v[2] == 0:
        out[0] = out[1] = out[2] = 0.0
    elif w == 1 and x == 0 and y == 0 and z == 0:
        out[0], out[1], out[2] = v[0], v[1], v[2]
    else:
        t0 = w * v[0] + y * v[2] - z * v[1]
        t1 = w * v[1] + z * v[0] - x * v[2]
        t2 = w * v[2] + x * v[1] - y * v[0]
        out[0] = v[0] + 2 * (y * t2 - z * t1)
        out[1] = v[1] + 2 * (z * t0 - x * t2)
        out[2] = v[2] + 2 * (x * t1 - y * t0)


# ---------------------------------------------------------------------------------------------------
# Sensors -> state


@njit
def platform_state(attitude: np.ndarray, body_rate: np.ndarray, layout: Layout, x: np.ndarray) -> None:
    """The platform's part of x from its attitude (inertial roll, pitch, yaw [rad]) and rate gyro (body
    axes [rad/s]): each platform joint's angle, and its rate as the Euler angles' rate about its axis (the
    linear model's rate states are the angles' derivatives)."""
    rates = euler_rates(attitude[0], attitude[1], body_rate[0], body_rate[1], body_rate[2])
    for k in range(3):
        axis = layout.platform_axis[k]
        x[layout.platform_x[k]] = attitude[axis]
        x[RATE + layout.platform_x[k]] = rates[axis]


@njit
def ideal_state(sd: np.ndarray, noise: np.ndarray, layout: Layout, design: Design, work: Work) -> None:
    """work.x from the ideal sensors in sensordata sd: the gyro gimbals' angle and rate sensors read
    directly; the platform's attitude quaternion as roll, pitch, yaw and its rate gyro as those angles'
    rates; then each angle plus angle_bias and each rate plus rate_bias, and, where on, noise (14,: 7 angles,
    then 7 rates). What bias and noise added to the platform's attitude is squared into work.estimation_sq."""
    x = work.x
    for i in range(layout.gimbal_x.shape[0]):
        x[layout.gimbal_x[i]] = sd[layout.gimbal_sensors[i]]
    q = layout.platform_quat
    attitude = np.array(euler(sd[q], sd[q + 1], sd[q + 2], sd[q + 3]))
    platform_state(attitude, sd[layout.platform_gyro : layout.platform_gyro + 3], layout, x)
    if design.angle_bias:
        for i in range(RATE):
            x[i] += design.angle_bias
    if design.rate_bias:
        for i in range(RATE, 2 * RATE):
            x[i] += design.rate_bias
    if design.angle_noise:
        for i in range(RATE):
            x[i] += noise[i]
    if design.rate_noise:
        for i in range(RATE, 2 * RATE):
            x[i] += noise[i]
    if design.angle_bias or design.angle_noise:
        for k in range(3):
            added = x[layout.platform_x[k]] - attitude[layout.platform_axis[k]]
            work.estimation_sq[k] += added * added


@njit
def readings_state(
    pickoffs: np.ndarray, last_pickoffs: np.ndarray, attitude: np.ndarray, body_rate: np.ndarray, layout: Layout,
    design: Design, x: np.ndarray,
) -> None:  # fmt: skip
    """x from the realisable sensors read raw: the gimbals' pick-offs (4,) and their rates by the first
    difference with last period's (last_pickoffs); the platform's attitude from its encoders and the base's
    IMU (inertial roll, pitch, yaw) and its rate gyro (body axes)."""
    for i in range(GIMBALS):
        x[layout.gimbal_x[i]] = pickoffs[i]
        x[layout.gimbal_x[GIMBALS + i]] = (pickoffs[i] - last_pickoffs[i]) / design.dt
    platform_state(attitude, body_rate, layout, x)


@njit
def reference_state(reference: np.ndarray, layout: Layout, x_p: np.ndarray) -> None:
    """x_p of a reference: the platform's joints at the reference's inertial angles and rates about their
    axes, the gyros' gimbals at their null."""
    for i in range(x_p.shape[0]):
        x_p[i] = 0.0
    for k in range(3):
        axis = layout.platform_axis[k]
        x_p[layout.platform_x[k]] = reference[0, axis]
        x_p[RATE + layout.platform_x[k]] = reference[1, axis]


# ---------------------------------------------------------------------------------------------------
# The programmed control's inputs: the desired motion on the current base motion


@njit
def desired_joints(
    reference: np.ndarray, base_angle: np.ndarray, base_rate: np.ndarray, base_acc: np.ndarray, layout: Layout,
    ff: Frame,
) -> None:  # fmt: skip
    """The feedforward model's joints at the desired motion: each platform joint at the reference's inertial
    angle, rate and acceleration about its axis less the base's (small angles: joint = inertial - base,
    about the same axis; base_acc in the base's axes); the gyros' gimbals held at their null, at rest."""
    for k in range(3):
        axis = layout.platform_axis[k]
        ff.qpos[layout.platform_q[k]] = reference[0, axis] - base_angle[axis]
        ff.qvel[layout.platform_v[k]] = reference[1, axis] - base_rate[axis]
        ff.qacc[layout.platform_v[k]] = reference[2, axis] - base_acc[axis]
    for k in range(GIMBALS):
        ff.qpos[layout.gyro_q[k]] = 0.0
        ff.qvel[layout.gyro_v[k]] = 0.0
        ff.qacc[layout.gyro_v[k]] = 0.0


@njit
def friction_arguments(ff: Frame, layout: Layout, design: Design, work: Work) -> None:
    """work.tanh_arg: each motor joint's desired rate over friction_velocity (the friction feedforward's
    argument; its tanh is numpy's, taken by the caller)."""
    for k in range(layout.motor_dofs.shape[0]):
        work.tanh_arg[k] = ff.qvel[layout.motor_dofs[k]] / design.friction_velocity


@njit
def copy(source: np.ndarray, target: np.ndarray) -> None:
    """target[:] = source, element by element (1-d; numba's slice assignment compiles slowly)."""
    for i in range(source.shape[0]):
        target[i] = source[i]


@njit
def feedforward_inputs(
    sd: np.ndarray, run: Frame, ff: Frame, reference: np.ndarray, layout: Layout, design: Design, work: Work
) -> None:
    """The state mj_inverse reads, for the desired motion on the run's current base motion: the run's state
    copied, the base's angular acceleration (world axes in sd) turned into the base's axes, then
    :func:`desired_joints` against the base's attitude and rate gyro, and :func:`friction_arguments`."""
    copy(run.qpos, ff.qpos)
    copy(run.qvel, ff.qvel)
    copy(run.qacc, ff.qacc)
    copy(run.mocap_pos.ravel(), ff.mocap_pos.ravel())
    copy(run.mocap_quat.ravel(), ff.mocap_quat.ravel())
    q, a = layout.base_quat, layout.base_angacc
    rotate_by_inverse(work.base_angacc, sd[a : a + 3], sd[q : q + 4])
    base_angle = np.array(euler(sd[q], sd[q + 1], sd[q + 2], sd[q + 3]))
    desired_joints(reference, base_angle, sd[layout.base_gyro : layout.base_gyro + 3], work.base_angacc, layout, ff)
    friction_arguments(ff, layout, design, work)


@njit
def ideal_inputs(
    sd: np.ndarray, noise: np.ndarray, run: Frame, ff: Frame, reference: np.ndarray, layout: Layout, design: Design,
    work: Work,
) -> None:  # fmt: skip
    """A period's ideal_state, then (with the feedforward on) its feedforward_inputs, in one call."""
    ideal_state(sd, noise, layout, design, work)
    if design.feedforward:
        feedforward_inputs(sd, run, ff, reference, layout, design, work)


@njit
def ideal_inputs_packed(
    sd: np.ndarray, noise: np.ndarray, run: Frame, ff: Frame, reference: np.ndarray, layout: np.ndarray,
    design: np.ndarray, work: np.ndarray,
) -> None:  # fmt: skip
    """:func:`ideal_inputs`, given Layout, Design and Work packed (:func:`pack`): the run's entry point."""
    ideal_inputs(sd, noise, run, ff, reference, layout[0], design[0], work[0])


# ---------------------------------------------------------------------------------------------------
# The command: u = u_p + u_k, and the period's figures


@njit
def correction(minus_K: np.ndarray, x: np.ndarray, x_p: np.ndarray, u_k: np.ndarray) -> None:
    """u_k = -K x*, x* = x - x_p (eq. 5.4)."""
    error = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        error[i] = x[i] - x_p[i]
    copy(np.dot(minus_K, error), u_k)


@njit
def account(t: float, layout: Layout, design: Design, work: Work) -> None:
    """One period into the running figures: each motor's peak command and saturated periods; the platform
    attitude error's ITAE (integral of t |e| dt), settling (when it last exceeded 2 % of its first value)
    and, after 0.5 s of a cone, its peak; the commands' excess over their limits (integral of
    sum_k max(0, |u_k| / u_max,k - 1) dt)."""
    figures, dt = work.figures, design.dt
    figures[PERIODS] += 1
    excess = 0.0
    for k in range(work.u_p.shape[0]):
        magnitude = abs(work.u_p[k] + work.u_k[k])
        work.peak_command[k] = max(work.peak_command[k], magnitude)
        if magnitude > design.limits[k]:
            work.saturated[k] += 1
        excess += max(magnitude / design.limits[k] - 1.0, 0.0)
    error = np.empty(3)
    for k in range(3):
        error[k] = work.x[layout.platform_x[k]] - work.x_p[layout.platform_x[k]]
    norm = math.sqrt(np.dot(error, error))
    largest = max(abs(error[0]), abs(error[1]), abs(error[2]))
    if math.isnan(figures[INITIAL_ERROR]):
        figures[INITIAL_ERROR] = largest
    figures[ITAE] += t * norm * dt
    figures[EXCESS] += excess * dt
    if figures[INITIAL_ERROR] > 0 and largest > 0.02 * figures[INITIAL_ERROR]:
        figures[LAST_UNSETTLED] = t + dt
    if design.cone and t >= 0.5:
        figures[TRACKING_PEAK] = max(figures[TRACKING_PEAK], norm)


@njit
def command(
    qfrc_inverse: np.ndarray, ctrl: np.ndarray, reference: np.ndarray, t: float, layout: Layout, design: Design,
    work: Work,
) -> None:  # fmt: skip
    """u = u_p + u_k into ctrl[motor_ids], and the period into the running figures. u_p: the inverse's
    generalised force on the motors' joints (the programmed control, Fig. 10) plus friction times
    friction_tanh; u_k = -K (x - x_p) (eq. 5.4), x_p the reference's state. Unclipped: MuJoCo clips each
    motor to its range."""
    reference_state(reference, layout, work.x_p)
    u_p, u_k = work.u_p, work.u_k
    for k in range(u_p.shape[0]):
        u_p[k] = 0.0
        u_k[k] = 0.0
    if design.feedforward:
        for k in range(u_p.shape[0]):
            u_p[k] = qfrc_inverse[layout.motor_dofs[k]]
        if design.friction_feedforward:
            for k in range(u_p.shape[0]):
                u_p[k] = u_p[k] + design.friction[k] * work.friction_tanh[k]
    if design.correction:
        correction(design.minus_K, work.x, work.x_p, u_k)
    for k in range(u_p.shape[0]):
        ctrl[layout.motor_ids[k]] = u_p[k] + u_k[k]
    account(t, layout, design, work)


@njit
def command_packed(
    qfrc_inverse: np.ndarray, ctrl: np.ndarray, reference: np.ndarray, t: float, layout: np.ndarray,
    design: np.ndarray, work: np.ndarray,
) -> None:  # fmt: skip
    """:func:`command`, given Layout, Design and Work packed (:func:`pack`): the run's entry point."""
    command(qfrc_inverse, ctrl, reference, t, layout[0], design[0], work[0])


# ---------------------------------------------------------------------------------------------------
# Arguments of a run's types, for gyromj.compiled.warm_up


def example(model_size: int = 20) -> tuple[Layout, Design, Work, Frame, np.ndarray]:
    """A Layout, Design, Work, Frame and sensordata of the types a run passes (any values in range)."""
    i = lambda *values: np.array(values, dtype=np.int64)  # noqa: E731
    layout = Layout(i(*range(8)), i(0, 1, 2, 3, 7, 8, 9, 10), i(4, 5, 6), i(2, 1, 0), 8, 12, 15, 19, 22,
                    i(0, 1, 2), i(0, 1, 2), i(3, 4, 5, 6), i(3, 4, 5, 6), i(*range(7)), i(*range(7)))  # fmt: skip
    design = Design(np.zeros((7, 14)), np.ones(7), np.zeros(7), 1.0, 1e-3, True, True, True, False, 0.0, 0.0, False,
                    False)  # fmt: skip
    sd = np.zeros(26)
    sd[8] = sd[15] = 1.0  # unit quaternions
    run = Frame(np.zeros(model_size), np.zeros(model_size), np.zeros(model_size), np.zeros((1, 3)), np.zeros((1, 4)))
    return layout, design, new_work(), run, sd


def _ideal_inputs_args() -> tuple:
    layout, design, work, run, sd = example()
    ff = Frame(*(a.copy() for a in run))
    return sd, np.zeros(14), run, ff, np.zeros((3, 3)), pack(layout), pack(design), pack(work)


def _command_args() -> tuple:
    layout, design, work, run, sd = example()
    return np.zeros(20), np.zeros(7), np.zeros((3, 3)), 0.0, pack(layout), pack(design), pack(work)


warm_up_with(_ideal_inputs_args)(ideal_inputs_packed)
warm_up_with(_command_args)(command_packed)
