"""The control period (gyromj.controllers.period): each compiled function against its own interpreted run
on random inputs (property-based), and each step against the law it stands for — the Euler angles of a
rotation, the kinematic equations of their rates, the base's motion taken out of the platform's, u_k = -K x*
(eq. 5.4), u = u_p + u_k (Fig. 11)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from gyromj.controllers import period
from gyromj.controllers.feedback import PLATFORM_AXES, PlatformController
from gyromj.model import build, set_platform_attitude
from gyromj.names import CORRECTION_MOTORS

from helpers import scenario

# The compiled code may fuse a multiply and an add (FMA) where the interpreter rounds twice, and LLVM's sin,
# cos and tan may differ from the C library's in the last ulp: a few ulps an operation, which 1/cos(pitch)
# multiplies near gimbal lock together with the value itself. Relative 1e-12 holds that with room (the
# largest difference measured here is 0 on x86-64 without FMA contraction) and catches any changed operation,
# which moves a result by far more than 1e-12 of itself.
RTOL = 1e-12

finite = st.floats(-10.0, 10.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)
# pitch up to 1e-6 rad from gimbal lock, and body rates up to 1e3 rad/s (a rotor's order)
pitch = st.one_of(
    st.floats(-1.5, 1.5), st.floats(math.pi / 2 - 1e-3, math.pi / 2 - 1e-6), st.floats(-math.pi / 2 + 1e-6, -1.5)
)
rate = st.floats(-1e3, 1e3, allow_nan=False)
unit_quat = hnp.arrays(np.float64, 4, elements=st.floats(-1, 1)).filter(lambda q: np.linalg.norm(q) > 1e-3)


def close(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.allclose(a, b, rtol=RTOL, atol=RTOL * max(1.0, float(np.abs(b).max(initial=0.0))))


# ---- compiled against interpreted, on random inputs ----------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(q=unit_quat)
def test_euler_compiled_is_its_interpreted_self(q):
    q = q / np.linalg.norm(q)
    assert close(period.euler(*q.tolist()), period.euler.py_func(*q.tolist()))


@settings(max_examples=300, deadline=None)
@given(roll=angle, pitch=pitch, wx=rate, wy=rate, wz=rate)
def test_euler_rates_compiled_is_its_interpreted_self_near_gimbal_lock_and_at_large_rates(roll, pitch, wx, wy, wz):
    assert close(period.euler_rates(roll, pitch, wx, wy, wz), period.euler_rates.py_func(roll, pitch, wx, wy, wz))


@settings(max_examples=200, deadline=None)
@given(q=unit_quat, v=hnp.arrays(np.float64, 3, elements=finite))
def test_rotation_compiled_is_its_interpreted_self(q, v):
    q = q / np.linalg.norm(q)
    got, expected = np.empty(3), np.empty(3)
    period.rotate_by_inverse(got, v, q)
    period.rotate_by_inverse.py_func(expected, v, q)
    assert close(got, expected)


def _random_period(rng: np.random.Generator, near_lock: bool = False):
    """A Layout, Design, Work, the run's and the feedforward model's Frames, sensordata, noise and a reference
    of random values (the layout a permutation of places, the quaternions unit)."""
    layout, design, work, run, sd = period.example(model_size=20)
    layout = layout._replace(
        motor_dofs=rng.permutation(20)[:7].astype(np.int64),
        motor_ids=rng.permutation(9)[:7].astype(np.int64),
        platform_axis=rng.permutation(3).astype(np.int64),
    )
    gx = np.array([0, 1, 2, 3], dtype=np.int64)  # gimbal angles at 0-3, their rates at 7-10
    layout = layout._replace(gimbal_x=np.concatenate([gx, gx + 7]), platform_x=np.array([4, 5, 6], dtype=np.int64))
    design = design._replace(
        minus_K=rng.normal(size=(7, 14)),
        limits=rng.uniform(0.5, 2.0, 7),
        friction=rng.uniform(0, 1, 7),
        friction_velocity=float(rng.uniform(0.01, 0.1)),
        dt=1e-3,
        feedforward=bool(rng.integers(2)),
        friction_feedforward=bool(rng.integers(2)),
        correction=bool(rng.integers(2)),
        cone=bool(rng.integers(2)),
        angle_bias=float(rng.normal() * 1e-3) if rng.integers(2) else 0.0,
        rate_bias=float(rng.normal() * 1e-3) if rng.integers(2) else 0.0,
        angle_noise=bool(rng.integers(2)),
        rate_noise=bool(rng.integers(2)),
    )
    sd = rng.normal(size=sd.shape)
    for at in (layout.platform_quat, layout.base_quat):
        q = rng.normal(size=4)
        if near_lock:  # pitch within 1e-6..1e-3 of 90 degrees: (w y - z x) close to 1/2
            half = (math.pi / 2 - 10 ** rng.uniform(-6, -3)) / 2
            q = np.array([math.cos(half), 0.0, math.sin(half), 0.0]) + rng.normal(size=4) * 1e-9
        sd[at : at + 4] = q / np.linalg.norm(q)
    sd[layout.platform_gyro : layout.platform_gyro + 3] *= 300.0  # large rates
    run = period.Frame(*(rng.normal(size=a.shape) for a in run))
    ff = period.Frame(*(np.zeros_like(a) for a in run))
    return layout, design, work, run, ff, sd, rng.normal(size=14) * 1e-4, rng.normal(size=(3, 3))


def _copy_work(work: period.Work) -> period.Work:
    return period.Work(*(a.copy() for a in work))


@pytest.mark.parametrize("near_lock", [False, True])
def test_a_whole_period_compiled_is_its_interpreted_self_on_random_inputs(near_lock):
    rng = np.random.default_rng(7 + near_lock)
    for _ in range(300):
        layout, design, work, run, ff, sd, noise, reference = _random_period(rng, near_lock)
        qfrc = rng.normal(size=20)
        work.friction_tanh[:] = np.tanh(rng.normal(size=7))
        outputs = []
        for ideal_inputs, command in (
            (period.ideal_inputs, period.command),
            (period.ideal_inputs.py_func, period.command.py_func),
        ):
            w, f, ctrl = _copy_work(work), period.Frame(*(a.copy() for a in ff)), np.zeros(9)
            ideal_inputs(sd, noise, run, f, reference, layout, design, w)
            command(qfrc, ctrl, reference, 0.7, layout, design, w)
            outputs.append((w, f, ctrl))
        # and as a run calls them: the compiled entry points on the packed records (period.pack)
        packed = (period.pack(layout), period.pack(design), period.pack(_copy_work(work)))
        w, f, ctrl = period.unpacked(packed[2], period.Work), period.Frame(*(a.copy() for a in ff)), np.zeros(9)
        period.ideal_inputs_packed(sd, noise, run, f, reference, *packed)
        period.command_packed(qfrc, ctrl, reference, 0.7, *packed)
        outputs.append((w, f, ctrl))
        (w1, f1, c1), (w2, f2, c2), (w3, f3, c3) = outputs
        for a, b, c in zip((*w1, *f1, c1), (*w2, *f2, c2), (*w3, *f3, c3)):
            assert close(a, b) and close(c, b)


# ---- each step against its law ----------------------------------------------------------------------


def _quat_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """The unit quaternion of yaw about z, then pitch about the new y, then roll about the new x (MuJoCo)."""
    out, q = np.array([1.0, 0, 0, 0]), np.empty(4)
    for axis, a in (((0, 0, 1), yaw), ((0, 1, 0), pitch), ((1, 0, 0), roll)):
        mujoco.mju_axisAngle2Quat(q, np.array(axis, dtype=float), a)
        mujoco.mju_mulQuat(out, out.copy(), q)
    return out


@settings(max_examples=300, deadline=None)
@given(roll=angle, pitch=st.floats(-1.55, 1.55), yaw=angle)
def test_the_euler_angles_of_a_z_y_x_rotation_are_its_angles(roll, pitch, yaw):
    # the quaternion MuJoCo composes from the three elementary rotations gives them back (z-y-x, rad);
    # atan2 and asin of products of unit components: 1e-9 rad holds their rounding near pitch 1.55 (the
    # asin's derivative 1/cos is 48 there)
    got = np.array(period.euler(*_quat_zyx(roll, pitch, yaw).tolist()))
    wrapped = (got - np.array([roll, pitch, yaw]) + np.pi) % (2 * np.pi) - np.pi  # (+pi and -pi are one angle)
    assert np.abs(wrapped).max() < 1e-9


@settings(max_examples=300, deadline=None)
@given(roll=angle, pitch=st.floats(-1.4, 1.4), yaw=angle, w=hnp.arrays(np.float64, 3, elements=st.floats(-5, 5)))
def test_the_euler_rates_are_the_angles_derivative_along_a_body_rate(roll, pitch, yaw, w):
    # the kinematic law: a body turning at body rate w for +-h (MuJoCo's quaternion integration) has Euler
    # angles whose centred difference is the rates; O(h^2 |w|^3) error with h = 1e-6: 1e-8 rad/s holds it
    # (1/cos(1.4) = 5.9 amplifies the rounding of the angles, 1e-16 / 1e-6 each)
    h = 1e-6
    q0 = _quat_zyx(roll, pitch, yaw)
    ends = []
    for sign in (1.0, -1.0):
        q = q0.copy()
        mujoco.mju_quatIntegrate(q, sign * w, h)
        ends.append(np.array(period.euler(*q.tolist())))
    diff = (ends[0] - ends[1] + np.pi) % (2 * np.pi) - np.pi
    assert np.asarray(period.euler_rates(roll, pitch, *w.tolist())) == pytest.approx(diff / (2 * h), abs=1e-6)


@settings(max_examples=200, deadline=None)
@given(q=unit_quat, v=hnp.arrays(np.float64, 3, elements=finite))
def test_the_base_rotation_takes_a_world_vector_into_the_bodys_axes(q, v):
    # R(q)^T v with MuJoCo's own rotation matrix (the reference); the operations differ: 1e-14 of |v|
    q = q / np.linalg.norm(q)
    mat, got = np.empty(9), np.empty(3)
    mujoco.mju_quat2Mat(mat, q)
    period.rotate_by_inverse(got, v, q)
    assert got == pytest.approx(mat.reshape(3, 3).T @ v, abs=1e-14 * max(1.0, np.linalg.norm(v)))


@pytest.fixture(scope="module")
def moving_scene():
    """The battlefield's scene (its ideal sensors without noise or bias) at a small attitude of the platform,
    every joint moving."""
    clean = ("control.angle_noise=0", "control.rate_noise=0", "control.angle_bias=0", "control.rate_bias=0")
    scene = build(scenario(*clean, name="battlefield"))
    d = scene.make_data()
    rng = np.random.default_rng(3)
    set_platform_attitude(scene.model, d, [0.02, -0.03, 0.015])
    d.qvel[:] += rng.normal(size=scene.model.nv) * 0.01
    for j in ("pedestal_pitch", "pedestal_tilt"):  # off its mounts' equilibrium: the springs accelerate it
        d.qpos[scene.model.joint(j).qposadr[0]] += 0.003
    mujoco.mj_forward(scene.model, d)
    return scene, d


def _body_angular_velocity(m, d, body: str) -> np.ndarray:
    """The body's angular velocity in the world frame [rad/s]."""
    out = np.empty(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, m.body(body).id, out, 0)
    return out[:3]


def test_the_ideal_state_is_the_platforms_attitude_and_its_derivative_and_the_gimbals_joints(moving_scene):
    scene, d = moving_scene
    m = scene.model
    controller = PlatformController(scene)
    x = controller.measured_state(d).copy()
    layout = controller.layout
    # the gimbals: their joints' angles and rates (the ideal sensors read them)
    for k, j in enumerate(("gyro1_inner", "gyro1_outer", "gyro2_outer", "gyro2_inner")):
        assert x[layout.gimbal_x[k]] == pytest.approx(d.qpos[m.joint(j).qposadr[0]], abs=1e-12)
        assert x[layout.gimbal_x[4 + k]] == pytest.approx(d.qvel[m.joint(j).dofadr[0]], abs=1e-12)
    # the platform: the Euler angles of its body's world orientation, and their rates as the centred
    # difference along the state's motion (mj_integratePos): O(h^2) with h = 1e-7 s; 1e-6 rad/s
    platform = m.body("platform").id
    assert np.asarray(period.euler(*d.xquat[platform].tolist())) == pytest.approx(x[[4, 5, 6]], abs=1e-6)
    h, ends = 1e-7, []
    for sign in (1.0, -1.0):
        e = mujoco.MjData(m)
        e.qpos[:] = d.qpos
        mujoco.mj_integratePos(m, e.qpos, d.qvel, sign * h)
        mujoco.mj_kinematics(m, e)
        ends.append(np.array(period.euler(*e.xquat[platform].tolist())))
    assert x[[11, 12, 13]] == pytest.approx((ends[0] - ends[1]) / (2 * h), abs=1e-6)


def test_the_feedforward_asks_the_platform_for_the_references_inertial_acceleration(moving_scene):
    # With the base turning and accelerating, the joints mj_inverse is given must give the platform the
    # reference's inertial angular acceleration (the base's motion taken out). The platform's world angular
    # acceleration is measured as the centred difference of its angular velocity along the inverse's state
    # (qpos, qvel, qacc). The small-angle model (joint = inertial - base, about the same axis) leaves the
    # base's attitude (a few mrad) turning the reference's 6 rad/s^2 and the joints' axes: measured 0.038
    # rad/s^2; 0.1 holds it, against the base's 24 rad/s^2 that a wrong sign or axis would misplace.
    scene, d = moving_scene
    controller = PlatformController(scene)
    controller.before_step(d)  # binds the controller's views of d
    reference = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [2.0, -3.0, 5.0]])
    controller.feedforward(d, reference)
    ff_model, ff = controller.ff_model, controller.ff_data
    base_acc = d.sensordata[controller.layout.base_angacc : controller.layout.base_angacc + 3]
    # the base does accelerate (24 and 14 rad/s^2 here): a wrong sign or axis of its part is off by twice that
    assert np.abs(base_acc).max() > 10.0
    h, omega = 1e-6, []
    for sign in (1.0, -1.0):
        e = mujoco.MjData(ff_model)
        e.qpos[:] = ff.qpos
        mujoco.mj_integratePos(ff_model, e.qpos, ff.qvel, sign * h)
        e.qvel[:] = ff.qvel + sign * h * ff.qacc
        mujoco.mj_kinematics(ff_model, e)
        mujoco.mj_comPos(ff_model, e)
        mujoco.mj_comVel(ff_model, e)
        omega.append(_body_angular_velocity(ff_model, e, "platform"))
    acc_world = (omega[0] - omega[1]) / (2 * h)
    assert np.asarray(period.euler(*ff.xquat[ff_model.body("platform").id].tolist())) == pytest.approx(
        reference[0], abs=2e-3
    )  # the platform stands at the reference (the joints' small-angle sum)
    assert acc_world == pytest.approx(reference[2], abs=0.1)


def test_the_feedforward_asks_the_platform_for_the_references_inertial_rate(moving_scene):
    # The joints' rates mj_inverse is given make the platform turn at the reference's inertial rate, the
    # base's turning taken out. Measured against the platform body's world angular velocity: the small-angle
    # model leaves 1.2e-3 rad/s (the attitude of a few 10 mrad turning 0.5 rad/s); 0.01 holds it, against
    # the base's 0.037 rad/s, which a wrong sign or axis of its part misplaces by 0.07.
    scene, d = moving_scene
    controller = PlatformController(scene)
    controller.before_step(d)
    base_rate = d.sensordata[controller.layout.base_gyro : controller.layout.base_gyro + 3]
    assert np.abs(base_rate).max() > 0.03  # the base does turn
    reference = np.array([[0.0, 0.0, 0.0], [0.5, -0.4, 0.3], [0.0, 0.0, 0.0]])
    controller.feedforward(d, reference)
    ff_model, e = controller.ff_model, mujoco.MjData(controller.ff_model)
    e.qpos[:], e.qvel[:] = controller.ff_data.qpos, controller.ff_data.qvel
    mujoco.mj_kinematics(ff_model, e)
    mujoco.mj_comPos(ff_model, e)
    mujoco.mj_comVel(ff_model, e)
    assert _body_angular_velocity(ff_model, e, "platform") == pytest.approx(reference[1], abs=0.01)


def test_the_friction_feedforward_is_the_friction_loss_along_the_desired_motion_smoothed_over_v_s():
    # Coulomb friction (MuJoCo's frictionloss F) opposes a joint's motion; the feedforward adds
    # F tanh(v / v_s) along the desired joint rate v: the whole loss, with the motion's sign, once |v| >> v_s
    # (tanh 20 = 1 - 8e-18), and the linear share F v / v_s well below it (tanh x = x (1 - x^2 / 3): 0.08 %
    # at x = 1/20, so 0.2 % holds it and a v_s misplaced by any factor fails)
    s = scenario("control.friction_feedforward=true", "control.angle_noise=0", "control.rate_noise=0",
                 "control.angle_bias=0", "control.rate_bias=0", name="battlefield")  # fmt: skip
    scene = build(s)
    d = scene.make_data()
    mujoco.mj_forward(scene.model, d)
    controller = PlatformController(scene)
    controller.before_step(d)
    v_s, layout = controller.design.friction_velocity, controller.layout
    base_rate = d.sensordata[layout.base_gyro : layout.base_gyro + 3]
    share = {"platform_roll": -20.0, "platform_pitch": 1 / 20, "platform_yaw": 0.0}  # v / v_s of each joint
    reference = np.zeros((3, 3))
    for joint, axis in PLATFORM_AXES.items():
        reference[1, axis] = base_rate[axis] + share[joint] * v_s  # joint rate = inertial - base
    controller.feedforward(d, reference)
    friction = controller.design.friction * controller.work.friction_tanh
    loss = scene.model.dof_frictionloss
    for k, joint in enumerate(CORRECTION_MOTORS):
        f = loss[scene.model.joint(joint).dofadr[0]]
        assert f > 0  # the model does have friction there, or the test would prove nothing
        if joint == "platform_roll":
            assert friction[k] == pytest.approx(-f, rel=1e-12)  # the whole loss, against the motion's sign
        elif joint == "platform_pitch":
            assert friction[k] == pytest.approx(f / 20, rel=2e-3)
        else:  # the yaw joint and the gyros' gimbals are held at rest: nothing to overcome
            assert friction[k] == pytest.approx(0.0, abs=1e-12 * f)


def test_the_command_is_the_feedforward_plus_minus_k_times_the_error():
    # u_k = -K (x - x_p) (eq. 5.4) with numpy's product, u_p the inverse's force on each motor's joint plus
    # the friction feedforward, ctrl[motor] = u_p + u_k, the other actuators untouched (np.dot is the same
    # BLAS call as numpy's @: equal to the last bit)
    rng = np.random.default_rng(1)
    for _ in range(200):
        layout, design, work, run, ff, sd, noise, reference = _random_period(rng)
        qfrc, ctrl = rng.normal(size=20), np.full(9, np.nan)
        work.x[:] = rng.normal(size=14)
        work.friction_tanh[:] = np.tanh(rng.normal(size=7))
        period.command(qfrc, ctrl, reference, 0.0, layout, design, work)
        x_p = np.zeros(14)
        x_p[layout.platform_x] = reference[0, layout.platform_axis]
        x_p[7 + layout.platform_x] = reference[1, layout.platform_axis]
        assert work.x_p.tolist() == x_p.tolist()
        u_p = qfrc[layout.motor_dofs] + (design.friction * work.friction_tanh if design.friction_feedforward else 0)
        expected_p = u_p if design.feedforward else np.zeros(7)
        expected_k = design.minus_K @ (work.x - x_p) if design.correction else np.zeros(7)
        assert work.u_p.tolist() == expected_p.tolist() and work.u_k.tolist() == expected_k.tolist()
        assert ctrl[layout.motor_ids].tolist() == (expected_p + expected_k).tolist()
        assert np.isnan(np.delete(ctrl, layout.motor_ids)).all()


def test_the_running_figures_meet_their_closed_forms():
    # an attitude error e(t) = e0 exp(-t / tau) along one axis, a command of twice the limit on one motor
    e0, tau, dt, periods = 0.01, 0.05, 1e-3, 1000
    layout, design, work, _, _ = period.example()
    design = design._replace(limits=np.full(7, 2.0), dt=dt, cone=True)
    for n in range(periods):
        t = n * dt
        work.x[layout.platform_x[1]] = e0 * math.exp(-t / tau)
        work.u_p[3] = 4.0 if n < 100 else 0.5
        period.account(t, layout, design, work)
    f = work.figures
    assert f[period.PERIODS] == periods
    assert f[period.INITIAL_ERROR] == e0
    # the last period above 2 % of e0 starts at tau ln 50 (s), rounded down to a period; it counts to its end
    assert f[period.LAST_UNSETTLED] == pytest.approx(math.floor(tau * math.log(50) / dt) * dt + dt, abs=1e-12)
    # ITAE: the sum of t e dt, against the integral of t e0 exp(-t/tau) over 1 s (left sums: O(dt) relative)
    integral = e0 * tau**2 * (1 - (1 + 1 / tau) * math.exp(-1 / tau))
    assert f[period.ITAE] == pytest.approx(integral, rel=dt / tau)
    assert f[period.EXCESS] == pytest.approx(100 * dt * (4.0 / 2.0 - 1.0), rel=1e-12)  # 100 periods at 2x
    assert work.saturated.tolist() == [0, 0, 0, 100, 0, 0, 0] and work.peak_command[3] == 4.0
    assert f[period.TRACKING_PEAK] == pytest.approx(e0 * math.exp(-0.5 / tau), rel=1e-12)  # from 0.5 s on


def test_the_raw_readings_state_is_the_pickoffs_their_difference_and_the_platforms_attitude():
    # the gimbal rates by the first difference of the pick-offs over the period; the platform's rates the
    # kinematic equations of its rate gyro's reading (tested above)
    layout, design, _, _, _ = period.example()
    rng = np.random.default_rng(5)
    pickoffs, last = rng.normal(size=4), rng.normal(size=4)
    attitude, body_rate = rng.normal(size=3) * 0.1, rng.normal(size=3)
    x = np.full(14, np.nan)
    period.readings_state(pickoffs, last, attitude, body_rate, layout, design, x)
    assert x[layout.gimbal_x[:4]].tolist() == pickoffs.tolist()
    assert x[layout.gimbal_x[4:]] == pytest.approx((pickoffs - last) / design.dt, rel=1e-15)
    rates = period.euler_rates(attitude[0], attitude[1], *body_rate.tolist())
    for k in range(3):
        axis = layout.platform_axis[k]
        assert x[layout.platform_x[k]] == attitude[axis] and x[7 + layout.platform_x[k]] == rates[axis]


def test_the_ideal_sensors_estimation_error_is_what_their_bias_and_noise_added():
    # the figure estimation_rms_error_rad of the ideal loop: per axis, the sum of (bias + noise)^2 over the
    # periods, whatever the attitude (a platform at 0.1-0.3 rad; x + b - x is b to the rounding of x + b)
    layout, design, work, _, sd = period.example()
    design = design._replace(angle_bias=1e-3, angle_noise=True)
    sd[layout.platform_quat : layout.platform_quat + 4] = _quat_zyx(0.1, -0.2, 0.3)
    noise = np.full(14, 2e-4)
    for _ in range(3):
        period.ideal_state(sd, noise, layout, design, work)
    assert work.estimation_sq == pytest.approx([3 * 1.2e-3**2] * 3, rel=1e-9)
