"""The control period's arithmetic, compiled (numba): one call per component per period.

After each ``mj_step`` the interpreter runs on cold caches, and numpy's cost per call on a handful of
numbers (1-5 us in the loop, ``gyromj bench --breakdown``) outweighs the arithmetic many times over: a
compiled call that does a component's whole period costs about as much as one numpy call. Each kernel does
the same floating-point operations in the same order as the numpy it replaced (``np.dot`` is the same BLAS
call), so a run's figures are the same bit for bit (tests/test_assembly.py against the recorded summaries,
tests/test_kernels.py against the numpy). What numba would compute differently stays in numpy: ``tanh``
(numpy's own vectorised one rounds differently from the C library's) and the cone's sin and cos. The
road's fade-in takes the C library's cos, which numpy's matches on this project's machines
(tests/test_road.py tells where it does not).

Compiled once per machine and cached beside this file (numba's cache: a user-wide folder where this one is
read-only, or ``NUMBA_CACHE_DIR``; with none writable, compiled in each process, said once on stderr).
:func:`warm_up` loads them before a run's clock starts. ``NUMBA_DISABLE_JIT=1`` runs the same code as plain
Python.
"""

from __future__ import annotations

import math
import os
import sys

import numba
import numpy as np

NO_CACHE = (
    "gyromj: numba finds no writable folder to cache the compiled kernels in (set NUMBA_CACHE_DIR to one); "
    "they are compiled in each process (about 6 s)"
)
_no_cache_said = False


def njit(fn):
    """numba.njit(fn), cached on disk where a folder can be written (numba refuses cache=True where none
    can: a read-only install and home), else compiled in each process."""
    global _no_cache_said
    try:
        return numba.njit(cache=True)(fn)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        if not _no_cache_said:
            print(NO_CACHE, file=sys.stderr)
            _no_cache_said = True
        return numba.njit(fn)


# ---------------------------------------------------------------------------------------------------
# The platform controller (gyromj.controllers.feedback)


@njit
def euler(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a unit quaternion: gyromj.rotations.euler."""
    return (
        math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
        math.asin(min(1.0, max(-1.0, 2 * (w * y - z * x)))),
        math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)),
    )


@njit
def euler_rates(roll: float, pitch: float, wx: float, wy: float, wz: float) -> tuple[float, float, float]:
    """The z-y-x Euler angles' rates: gyromj.controllers.feedback.euler_rates."""
    s, c, tan = math.sin(roll), math.cos(roll), math.tan(pitch)
    return (wx + (s * wy + c * wz) * tan, c * wy - s * wz, (s * wy + c * wz) / math.cos(pitch))


@njit
def rotate_by_inverse(out: np.ndarray, v: np.ndarray, q: np.ndarray) -> None:
    """out = v turned by the inverse of unit quaternion q: mju_negQuat then mju_rotVecQuat, operation for
    operation (MuJoCo's engine_util_spatial.c)."""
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


@njit
def copy(source: np.ndarray, target: np.ndarray) -> None:
    """target[:] = source, element by element (1-d)."""
    for i in range(source.shape[0]):
        target[i] = source[i]


@njit
def ideal_state(
    sd: np.ndarray,
    direct_sensor: np.ndarray,
    direct_x: np.ndarray,
    platform_x: np.ndarray,
    quat_at: int,
    gyro_at: int,
    errors: np.ndarray,
    noise: np.ndarray,
    x: np.ndarray,
    estimation_sq: np.ndarray,
    row: int,
) -> None:
    """x (angles of SUBSYSTEM_JOINTS, then rates) from the ideal sensors: the gyro gimbals' angle and rate
    sensors read directly; the platform's attitude quaternion (at quat_at) as roll, pitch, yaw and its rate
    gyro (at gyro_at) as those angles' rates. errors: the angle bias, the rate bias, and whether angle and
    rate noise are on; the noise, noise[row] (7 angles, then 7 rates). What they added to the platform's
    attitude is squared into estimation_sq."""
    for i in range(direct_x.shape[0]):
        x[direct_x[i]] = sd[direct_sensor[i]]
    roll, pitch, yaw = euler(sd[quat_at], sd[quat_at + 1], sd[quat_at + 2], sd[quat_at + 3])
    x[platform_x[0]], x[platform_x[1]], x[platform_x[2]] = roll, pitch, yaw
    r0, r1, r2 = euler_rates(roll, pitch, sd[gyro_at], sd[gyro_at + 1], sd[gyro_at + 2])
    x[7 + platform_x[0]], x[7 + platform_x[1]], x[7 + platform_x[2]] = r0, r1, r2
    angle_bias, rate_bias, angle_noise, rate_noise = errors[0], errors[1], errors[2], errors[3]
    if angle_bias:
        for i in range(7):
            x[i] += angle_bias
    if rate_bias:
        for i in range(7, 14):
            x[i] += rate_bias
    if angle_noise:
        for i in range(7):
            x[i] += noise[row, i]
    if rate_noise:
        for i in range(7, 14):
            x[i] += noise[row, i]
    if angle_bias or angle_noise:
        angles = (roll, pitch, yaw)
        for k in range(3):
            added = x[platform_x[k]] - angles[k]
            estimation_sq[k] += added * added


@njit
def feedforward_inputs(
    sd: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    qacc: np.ndarray,
    mocap_pos: np.ndarray,
    mocap_quat: np.ndarray,
    ff_qpos: np.ndarray,
    ff_qvel: np.ndarray,
    ff_qacc: np.ndarray,
    ff_mocap_pos: np.ndarray,
    ff_mocap_quat: np.ndarray,
    base_at: np.ndarray,
    desired_at: np.ndarray,
    axis: np.ndarray,
    motor_dofs: np.ndarray,
    friction_velocity: float,
    base_angacc: np.ndarray,
    tanh_arg: np.ndarray,
    ref: np.ndarray,
    ref_rate: np.ndarray,
    ref_acc: np.ndarray,
) -> None:
    """The state mj_inverse reads, for the desired motion on the current base motion: the run's state
    copied, then the platform's joints at the reference (inertial angles, rates, accelerations) less the base's
    motion about the same axes (small angles), the gyros held at their null. base_at: the base's attitude
    quaternion, rate gyro and angular acceleration (world axes, turned here into the base's) in sd;
    desired_at: the platform's qpos and dof addresses, then the gyros'. tanh_arg: each motor joint's
    desired rate over friction_velocity (the friction feedforward's argument)."""
    copy(qpos, ff_qpos)
    copy(qvel, ff_qvel)
    copy(qacc, ff_qacc)
    copy(mocap_pos.ravel(), ff_mocap_pos.ravel())
    copy(mocap_quat.ravel(), ff_mocap_quat.ravel())
    q, g, a = base_at[0], base_at[1], base_at[2]
    rotate_by_inverse(base_angacc, sd[a : a + 3], sd[q : q + 4])
    base = euler(sd[q], sd[q + 1], sd[q + 2], sd[q + 3])
    for k in range(3):
        j = axis[k]
        ff_qpos[desired_at[k]] = ref[j] - base[j]
        ff_qvel[desired_at[3 + k]] = ref_rate[j] - sd[g + j]
        ff_qacc[desired_at[3 + k]] = ref_acc[j] - base_angacc[j]
    for k in range(4):
        ff_qpos[desired_at[6 + k]] = 0.0
        ff_qvel[desired_at[10 + k]] = 0.0
        ff_qacc[desired_at[10 + k]] = 0.0
    for k in range(motor_dofs.shape[0]):
        tanh_arg[k] = ff_qvel[motor_dofs[k]] / friction_velocity


@njit
def ideal_inputs(
    sd: np.ndarray,
    direct_sensor: np.ndarray,
    direct_x: np.ndarray,
    platform_x: np.ndarray,
    quat_at: int,
    gyro_at: int,
    errors: np.ndarray,
    noise: np.ndarray,
    x: np.ndarray,
    estimation_sq: np.ndarray,
    row: int,
    feedforward: bool,
    qpos: np.ndarray,
    qvel: np.ndarray,
    qacc: np.ndarray,
    mocap_pos: np.ndarray,
    mocap_quat: np.ndarray,
    ff_qpos: np.ndarray,
    ff_qvel: np.ndarray,
    ff_qacc: np.ndarray,
    ff_mocap_pos: np.ndarray,
    ff_mocap_quat: np.ndarray,
    base_at: np.ndarray,
    desired_at: np.ndarray,
    axis: np.ndarray,
    motor_dofs: np.ndarray,
    friction_velocity: float,
    base_angacc: np.ndarray,
    tanh_arg: np.ndarray,
    ref: np.ndarray,
    ref_rate: np.ndarray,
    ref_acc: np.ndarray,
) -> None:
    """A period's ideal_state, then (with feedforward) its feedforward_inputs, in one call (their
    parameters in their order, sd once)."""
    ideal_state(sd, direct_sensor, direct_x, platform_x, quat_at, gyro_at, errors, noise, x, estimation_sq, row)
    if feedforward:
        feedforward_inputs(sd, qpos, qvel, qacc, mocap_pos, mocap_quat, ff_qpos, ff_qvel, ff_qacc, ff_mocap_pos,
                           ff_mocap_quat, base_at, desired_at, axis, motor_dofs, friction_velocity, base_angacc,
                           tanh_arg, ref, ref_rate, ref_acc)  # fmt: skip


# The controller's running figures, in order: periods, ITAE [rad s^2], excess [s], initial error [rad] (nan:
# none yet), last unsettled time [s], tracking peak [rad].
PERIODS, ITAE, EXCESS, INITIAL_ERROR, LAST_UNSETTLED, TRACKING_PEAK = range(6)


@njit
def command(
    qfrc_inverse: np.ndarray,
    motor_dofs: np.ndarray,
    friction: np.ndarray,
    friction_tanh: np.ndarray,
    minus_K: np.ndarray,
    x: np.ndarray,
    x_p: np.ndarray,
    switches: np.ndarray,
    u_p: np.ndarray,
    u_k: np.ndarray,
    ctrl: np.ndarray,
    motor_ids: np.ndarray,
    t: float,
    dt: float,
    limits: np.ndarray,
    platform_x: np.ndarray,
    figures: np.ndarray,
    peak_command: np.ndarray,
    saturated: np.ndarray,
) -> None:
    """u = u_p + u_k into ctrl[motor_ids], and the period into the running figures. switches: feedforward,
    friction feedforward, correction, cone reference (each on or off). u_p: the inverse's generalised force
    on the motors' joints, plus friction times friction_tanh; u_k = (-K) (x - x_p)."""
    n = motor_dofs.shape[0]
    for k in range(n):
        u_p[k] = 0.0
        u_k[k] = 0.0
    if switches[0]:
        for k in range(n):
            u_p[k] = qfrc_inverse[motor_dofs[k]]
        if switches[1]:
            for k in range(n):
                u_p[k] = u_p[k] + friction[k] * friction_tanh[k]
    if switches[2]:
        error = np.empty(x.shape[0])
        for i in range(x.shape[0]):
            error[i] = x[i] - x_p[i]
        copy(np.dot(minus_K, error), u_k)
    for k in range(n):
        ctrl[motor_ids[k]] = u_p[k] + u_k[k]
    account(t, dt, switches[3], u_p, u_k, limits, x, x_p, platform_x, figures, peak_command, saturated)


@njit
def account(
    t: float,
    dt: float,
    cone: bool,
    u_p: np.ndarray,
    u_k: np.ndarray,
    limits: np.ndarray,
    x: np.ndarray,
    x_p: np.ndarray,
    platform_x: np.ndarray,
    figures: np.ndarray,
    peak_command: np.ndarray,
    saturated: np.ndarray,
) -> None:
    """One period into the controller's running figures (see the indices above): each motor's peak command
    and saturated periods; the attitude error's ITAE, settling (2 % of the first error) and, after 0.5 s of
    a cone, its peak; the commands' excess over their limits."""
    figures[PERIODS] += 1
    excess = 0.0
    for k in range(u_p.shape[0]):
        magnitude = abs(u_p[k] + u_k[k])
        peak_command[k] = max(peak_command[k], magnitude)
        if magnitude > limits[k]:
            saturated[k] += 1
        excess += max(magnitude / limits[k] - 1.0, 0.0)
    error = np.empty(3)
    for k in range(3):
        error[k] = x[platform_x[k]] - x_p[platform_x[k]]
    norm = math.sqrt(np.dot(error, error))
    largest = max(abs(error[0]), abs(error[1]), abs(error[2]))
    if math.isnan(figures[INITIAL_ERROR]):
        figures[INITIAL_ERROR] = largest
    figures[ITAE] += t * norm * dt
    figures[EXCESS] += excess * dt
    if figures[INITIAL_ERROR] > 0 and largest > 0.02 * figures[INITIAL_ERROR]:
        figures[LAST_UNSETTLED] = t + dt
    if cone and t >= 0.5:
        figures[TRACKING_PEAK] = max(figures[TRACKING_PEAK], norm)


# ---------------------------------------------------------------------------------------------------
# The road (gyromj.components.RoadDriver) and the run's bookkeeping


@njit
def road_followers(
    xpos: np.ndarray,
    wheels: np.ndarray,
    left: np.ndarray,
    travelled: float,
    start: float,
    spacing: float,
    fade_in: float,
    left_track: np.ndarray,
    right_track: np.ndarray,
    mocap_pos: np.ndarray,
    mocap: np.ndarray,
) -> None:
    """Each road follower under its wheel (mocap_pos[mocap[i]] at xpos[wheels[i]]'s x, y) at the height of
    an ISO 8608 road at distance travelled + x: gyromj.road.RoadProfile.height, operation for operation.
    The profile starts at start (the front axle at t = 0), linear between the grid's points spacing
    apart, and rises over fade_in by 1/2 - 1/2 cos(pi u / fade_in) (0: a step at start)."""
    n = wheels.shape[0]
    u = np.empty(n)
    z = np.empty(n)
    count = left_track.shape[0]
    for i in range(n):
        s = travelled + xpos[wheels[i], 0]
        u[i] = max(s - start, 0.0)
        track = left_track if left[i] else right_track
        position = u[i] / spacing
        i0 = math.floor(position)
        frac = position - i0
        z0 = track[i0 % count]
        z[i] = z0 + frac * (track[(i0 + 1) % count] - z0)
        if fade_in == 0 and not s >= start:
            z[i] = 0.0
    if fade_in > 0 and u.min() < fade_in:
        for i in range(n):
            z[i] = z[i] * (0.5 - 0.5 * math.cos(math.pi * min(max(u[i] / fade_in, 0.0), 1.0)))
    for i in range(n):
        mocap_pos[mocap[i], 0] = xpos[wheels[i], 0]
        mocap_pos[mocap[i], 1] = xpos[wheels[i], 1]
        mocap_pos[mocap[i], 2] = z[i]


@njit
def running_peaks(
    qpos: np.ndarray, qadr: np.ndarray, reference: np.ndarray, angle: np.ndarray, force: np.ndarray, torque: np.ndarray
) -> None:
    """angle = max(angle, |qpos[qadr] - reference|), torque = max(torque, |force|), element by element."""
    for i in range(qadr.shape[0]):
        angle[i] = max(angle[i], abs(qpos[qadr[i]] - reference[i]))
    for i in range(force.shape[0]):
        torque[i] = max(torque[i], abs(force[i]))


@njit
def new_fatal_warning(counts: np.ndarray, seen: np.ndarray, fatal: np.ndarray, qvel: np.ndarray) -> int:
    """The first of the fatal MuJoCo warnings raised since seen (its index), -2 if the velocities are not
    finite, -1 if neither."""
    for w in fatal:
        if counts[w] > seen[w]:
            return w
    for v in qvel:
        if not math.isfinite(v):
            return -2
    return -1


@njit
def timed_row(t: float, sd: np.ndarray, index: np.ndarray, rows: np.ndarray, i: int) -> None:
    """rows[i] = t, then sd[index] (gyromj.statistics.LauncherVibration's row)."""
    rows[i, 0] = t
    for k in range(index.shape[0]):
        rows[i, 1 + k] = sd[index[k]]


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


@njit
def transform_row(
    t: float,
    xpos: np.ndarray,
    xquat: np.ndarray,
    xmat: np.ndarray,
    qpos: np.ndarray,
    q_index: np.ndarray,
    sd: np.ndarray,
    attitude_at: int,
    reference: np.ndarray,
    site_xpos: np.ndarray,
    sites: np.ndarray,
    rows: np.ndarray,
    i: int,
) -> None:
    """gyromj.foxscene.TransformTree's rows[i]: t, every body's xpos, xquat and xmat, qpos[q_index], the
    attitude quaternion sd[attitude_at:attitude_at + 4], reference[:3], then site_xpos[sites]."""
    n = 0
    rows[i, n] = t
    n += 1
    for source in (xpos, xquat, xmat):
        for b in range(source.shape[0]):
            for k in range(source.shape[1]):
                rows[i, n] = source[b, k]
                n += 1
    for a in q_index:
        rows[i, n] = qpos[a]
        n += 1
    for k in range(4):
        rows[i, n] = sd[attitude_at + k]
        n += 1
    for k in range(3):
        rows[i, n] = reference[k]
        n += 1
    for site in sites:
        for k in range(3):
            rows[i, n] = site_xpos[site, k]
            n += 1


# ---------------------------------------------------------------------------------------------------
# Loading them before a run


def _warm_up_calls() -> list:
    """Each kernel a run calls from Python, with arguments of the types the run passes (C-contiguous
    float64 and int64 arrays, MuJoCo's int32 warning counters, Python floats, ints and bools), so that the
    code loaded is the code the run uses (tests/test_kernels.py checks one signature each after a run)."""
    f, i, b = (lambda *shape: np.zeros(shape)), (lambda n: np.zeros(n, dtype=np.int64)), np.zeros(4, dtype=bool)
    sd = f(8)
    sd[0] = 1.0  # a unit quaternion
    state = (sd, i(1), i(1), i(3), 0, 4, f(4), f(1, 14), f(14), f(3), -1)
    inverse = (f(2), f(2), f(2), f(1, 3), f(1, 4)) * 2 + (i(3), i(14), i(3), i(1), 1.0, f(3), f(1), f(3), f(3), f(3))
    order = (f(2), i(1), f(1), f(1), f(1, 14), f(14), f(14), b, f(1), f(1), f(1), i(1), 0.0, 1.0, f(1) + 1, i(3))
    road = (f(1, 3), i(1), b[:1].copy(), 0.0, 0.0, 1.0, 0.0, f(1), f(1), f(1, 3), i(1))
    # (MuJoCo's warning counters are a strided view of its warning structs)
    warnings = (np.zeros(4, dtype=np.int32)[::2], np.zeros(2, dtype=np.int32), i(1), f(1))
    frames = (0.0, f(1, 3), f(1, 4), f(1, 9), f(1), i(1), sd, 0, f(3), f(1, 3), i(1), f(1, 28), 0)
    return [
        (ideal_inputs, (*state, True, *inverse)),
        (command, (*order, f(6), f(1), f(1))),
        (road_followers, road),
        (running_peaks, (f(1), i(1), f(1), f(1), f(1), f(1))),
        (new_fatal_warning, warnings),
        (timed_row, (0.0, f(1), i(1), f(1, 2), 0)),
        (stabilisation_row, (sd, i(1), f(3), i(1), f(1, 9), i(1), f(1, 14), 0)),
        (transform_row, frames),
    ]


WARMED = ()  # the kernels warm_up loads (filled by it)


def compiled_already(kernels) -> bool:
    """Whether numba's cache holds an index for each of kernels (a first run on a machine compiles them)."""
    try:
        return all(os.path.exists(k._cache._cache_file._index_path) for k in kernels)
    except AttributeError:  # no cache (NUMBA_DISABLE_JIT, or none writable), or another numba's internals
        return True


def warm_up() -> None:
    """Load (on a machine's first run: compile, saying so on stderr) every kernel a run calls, so that a
    run's clock and its first periods do not count it."""
    global WARMED
    if WARMED:
        return
    calls = _warm_up_calls()
    if not compiled_already([kernel for kernel, _ in calls]):
        print("gyromj: compiling the control period's kernels, once for this machine (about 6 s)", file=sys.stderr)
    for kernel, args in calls:
        kernel(*args)
    WARMED = tuple(k for k, _ in calls)
