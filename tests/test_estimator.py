"""The realisable sensors and the Kalman filter (control.state_source, [sensors]; docs/design.md)."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest

from gyromj.cli import main
from gyromj.controllers.estimator import KalmanFilter, design_filter
from gyromj.controllers.feedback import PlatformController
from gyromj.controllers.linearize import SUBSYSTEM_JOINTS, controlled_subsystem
from gyromj.errors import ConfigError
from gyromj.model import build, sensor_slice
from gyromj.parameters import SENSOR_GRADES
from gyromj.sensors import SensorSuite

from helpers import scenario

PERFECT = [
    "sensors.grade=perfect",
    "sensors.base_grade=perfect",
    "sensors.pickoff_noise=0",
    "sensors.pickoff_resolution=0",
    "sensors.encoder_resolution=0",
    "sensors.delay=0",
]


def test_the_filters_error_covariance_is_the_riccati_solution():
    # The linear model itself, driven by the filter's own noise model (torques of sigma
    # platform/gyro_torque_noise held over each period, measurement noise of covariance R) and closed by
    # the LQR on the estimate: the error covariance of the running filter must be the DARE's a-posteriori
    # P. 400 trajectories over 3 s after 1 s of transient (the slowest error mode decays by 0.977 a
    # period, so 1 s leaves e^-23 of the start); the sample variance of the slowest states has about
    # 1/sqrt(400 x 35) = 0.9 % standard error, so the 10 % is ~10 sigma.
    s = scenario("control.state_source=estimator", "control.mode=both")
    scene = build(s)
    controller = PlatformController(scene)
    design = controller.filter_design
    lin = controller.linearization
    rng = np.random.default_rng(7)
    batch, warm, steps = 400, 1000, 3000
    sigma = np.array([s.sensors.platform_torque_noise if n.startswith("platform") else s.sensors.gyro_torque_noise
                      for n in lin.input_names])  # fmt: skip
    r_sd = np.sqrt(np.diag(design.R))
    x = np.zeros((14, batch))
    kf = KalmanFilter(design, np.zeros((14, batch)), delay_periods=0)
    u = np.zeros((7, batch))
    second = np.zeros((14, 14))
    for k in range(warm + steps):
        x = design.Ad @ x + design.Bd @ (u + sigma[:, None] * rng.standard_normal((7, batch)))
        y = design.C @ x + r_sd[:, None] * rng.standard_normal((len(r_sd), batch))
        estimate = kf.step(y, u)
        u = -controller.gains.K @ estimate
        if k >= warm:
            error = x - estimate
            second += error @ error.T
    covariance = second / (steps * batch)
    ratio = np.diag(covariance) / np.diag(design.P_post)
    assert np.all(np.abs(ratio - 1) < 0.10), dict(zip(lin.state_names, ratio.round(3)))


def test_a_delayed_filter_carries_its_estimate_to_now():
    # With a delay of n periods, the filter updates the estimate of n periods ago and predicts it to now
    # through the inputs since. On a noise-free linear trajectory from rest, driven by random torques, every
    # estimate is the true state now (to round-off, 1e-9 of the state's size); had it used the wrong
    # inputs, or the measurement as of now, it would be off by the motion of n periods.
    s = scenario("control.state_source=estimator")
    design = PlatformController(build(s)).filter_design
    rng = np.random.default_rng(3)
    for n in (0, 1, 3):
        x = np.zeros(14)
        history = [x.copy()] * (n + 1)  # at rest before t = 0
        kf = KalmanFilter(design, x, delay_periods=n)
        u_last = np.zeros(7)
        worst, size = 0.0, 0.0
        for _ in range(200):
            estimate = kf.step(design.C @ history[-1 - n], u_last)
            worst, size = max(worst, float(np.abs(estimate - x).max())), max(size, float(np.abs(x).max()))
            u_last = 0.01 * rng.standard_normal(7)
            x = design.Ad @ x + design.Bd @ u_last
            history.append(x.copy())
        assert worst < 1e-9 * size, (n, worst, size)
        one_period = float(np.abs(np.diff(np.array(history), axis=0)).max())
        assert one_period > 1e3 * worst  # what a wrong bookkeeping would have missed by


def test_the_filter_is_told_the_corrective_torque_the_motors_were_commanded():
    # The filter's model x+ = Ad x + Bd u (the linearised subsystem about the reference) is driven by the
    # corrective torque u_k: what each motor was commanded beyond the programmed control, ctrl - u_p (the
    # paper's u = u_p + u_k). A filter told another input would predict another motion.
    s = scenario("control.state_source=estimator", "control.mode=both", name="battlefield")
    scene = build(s)
    m, d = scene.model, scene.make_data()
    controller = PlatformController(scene)
    motors = controller.layout.motor_ids
    steps = round(s.sim.ctrl_dt / m.opt.timestep)
    told = 0.0
    for _ in range(60):
        controller.before_step(d)
        commanded = d.ctrl[motors] - controller.record.feedforward
        assert controller.last_correction == pytest.approx(commanded, rel=1e-12, abs=1e-15)
        told = max(told, float(np.abs(commanded).max()))
        for _ in range(steps):
            mujoco.mj_step(m, d)
    assert told > 1e-4  # the correction did act: a wrong input would have been seen


def test_the_free_base_is_given_the_mounts_acceleration_from_its_accelerometer():
    # An accelerometer reads the specific force f = R^T (a - g) (mount axes), so the free base's linear
    # acceleration is a = R f + g. The launcher at rest, perfect sensors: f is gravity's reaction, 9.81 m/s^2
    # upward, and a is zero but for the start's residual settling (measured 2.6e-5 m/s^2 along x; 1e-3
    # holds it, 2e4 times below the 2 g that a wrong sign of either term gives the free base).
    s = scenario("control.state_source=estimator", "control.mode=both", *PERFECT)
    scene = build(s)
    d = scene.make_data()
    mujoco.mj_forward(scene.model, d)
    controller = PlatformController(scene)
    controller.before_step(d)
    f = controller.reading.base_accel
    assert np.linalg.norm(f) == pytest.approx(9.81, rel=1e-3)
    v = controller.free_v
    assert controller.ff_data.qacc[v : v + 3] == pytest.approx(np.zeros(3), abs=1e-3)


def test_the_filters_reference_is_the_cone_at_the_readings_own_time():
    # The filter follows the deviation from the commanded cone: yaw a cos(w t), pitch a sin(w t) [rad] (on
    # the cone at yaw = a at t = 0), and their rates -a w sin(w t), a w cos(w t) [rad/s] (the conical scan,
    # paper Figs. 19-20); before t = 0, the cone's start. A reference of another time (a delay's bookkeeping
    # slipped) is off by a w dt.
    s = scenario("control.state_source=estimator", name="conical-scan")
    controller = PlatformController(build(s))
    a, w = s.control.cone_half_angle, 2 * math.pi * s.control.cone_frequency
    yaw, pitch = (SUBSYSTEM_JOINTS.index(j) for j in ("platform_yaw", "platform_pitch"))
    rate = len(SUBSYSTEM_JOINTS)
    for t in np.random.default_rng(5).uniform(0.0, 4.0, 50):
        x_p = controller._reference_state(t)
        assert x_p[[yaw, pitch]] == pytest.approx([a * math.cos(w * t), a * math.sin(w * t)], abs=1e-15)
        assert x_p[[rate + yaw, rate + pitch]] == pytest.approx(
            [-a * w * math.sin(w * t), a * w * math.cos(w * t)], abs=1e-15
        )
    assert controller._reference_state(-0.02).tolist() == controller._reference_state(0.0).tolist()


@pytest.mark.parametrize(
    ("measure", "blind"),
    [
        ('["pickoffs", "platform_rate"]', "platform_roll"),  # the rotors' direction in space is not seen
        ('["encoders", "platform_rate"]', "gyro1_inner"),  # nor the gimbals without their pick-offs
    ],
)
def test_a_sensor_set_that_cannot_see_the_state_is_refused(measure, blind, capsys):
    s = scenario("control.state_source=estimator", f"sensors.measure={measure}")
    with pytest.raises(ConfigError, match=f"cannot see .*{blind}"):
        design_filter(controlled_subsystem(build(s)), s.sensors, s.sim.ctrl_dt)
    code = main(["run", "rest", "--no-log", "--set", "control.mode=both", "--set", "control.state_source=estimator",
                 "--set", f"sensors.measure={measure}"])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "sensors.measure" in err[0] and blind in err[0], err


def _run(tmp_path, scenario_name, name, *sets):
    path = tmp_path / f"{name}.json"
    args = ["run", scenario_name, "--duration", "3", "--no-log", "--summary-json", str(path)]
    for item in ("study.control_off_baseline=false", "control.angle_noise=0", "control.rate_noise=0", *sets):
        args += ["--set", item]
    assert main(args) == 0
    return json.loads(path.read_text())


@pytest.mark.parametrize(
    ("scenario_name", "within", "estimate_within"), [("battlefield", 0.01, 0.01), ("conical-scan", 0.15, 0.5)]
)
def test_perfect_undelayed_sensors_through_the_filter_reproduce_the_ideal_loop(
    tmp_path, scenario_name, within, estimate_within
):
    # The realisable loop with perfect instruments: the filter's estimate from pick-offs, encoders and rate
    # gyros, and the programmed control from the base IMU alone (the platform on a free base driven by its
    # integrated attitude, rate, differenced rate and specific force), against the ideal sensors and the
    # simulation's own launcher state. On the move, the figure: within 1 % (measured 0.06 % on 3 s).
    # On the commanded 50 mrad cone the filter (following the deviation from the reference) leans on its
    # linear model's prediction, which lacks what the cone's programmed control does beyond it: its pitch
    # estimate is 20 microrad off with perfect instruments and the platform's error 0.0628 against 0.0687
    # mrad, 8.6 % (measured on 3 s; 4.8 % with the friction feedforward off); 15 % holds that.
    ideal = _run(tmp_path, scenario_name, "ideal")
    estimated = _run(tmp_path, scenario_name, "estimator", "control.state_source=estimator", *PERFECT)
    assert estimated["state_source"] == "estimator"
    assert estimated["platform_rms_error_rad"] == pytest.approx(ideal["platform_rms_error_rad"], rel=within)
    # the filter's attitude is its own estimate, not the truth: nonzero, yet below the error it controls
    # (measured: 0.2 % of it on the move, 32 % on the cone, as above)
    error = estimated["estimation_rms_error_rad"]["total"]
    assert 0 < error < estimate_within * estimated["platform_rms_error_rad"]
    assert ideal["estimation_rms_error_rad"]["total"] == 0.0  # the ideal sensors without noise are the truth


def test_rate_gyro_noise_bias_and_pickoff_quantisation_follow_the_specification():
    # At rest (the platform held by nothing but its bearings, no control): the rate gyros' readings
    # scatter by ARW / sqrt(dt) about their bias, and every pick-off is a whole number of resolution steps.
    s = scenario("control.state_source=sensors", "sensors.grade=tactical", "sensors.delay=0")
    scene = build(s)
    m, d = scene.model, scene.make_data()
    suite = SensorSuite(scene)
    rates, pickoffs = [], []
    for _ in range(4000):
        mujoco.mj_forward(m, d)
        reading = suite.read(d)
        rates.append(reading.platform_rate - d.sensordata[sensor_slice(m, "platform_imu_gyro")])
        pickoffs.append(reading.pickoffs)
        mujoco.mj_step(m, d, nstep=s.steps_per_control)
    rates = np.array(rates)
    expected = SENSOR_GRADES["tactical"]["arw"] / math.sqrt(s.sim.ctrl_dt)
    # the std of 4000 normal samples has 1.1 % standard error: 5 % is 4.5 sigma
    assert rates.std(axis=0) == pytest.approx([expected] * 3, rel=0.05)
    # the mean is the run's bias, to the noise's standard error (4 sigma)
    np.testing.assert_allclose(rates.mean(axis=0), suite.gyro_bias[:3], atol=4 * expected / math.sqrt(4000))
    steps = np.array(pickoffs) / s.sensors.pickoff_resolution
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)


def test_the_engine_delays_each_reading_by_the_sensor_delay():
    # A free platform turned at a constant rate: the sensed encoder angle is the ideal one of `delay`
    # earlier (MuJoCo's history buffer, read at time - delay).
    s = scenario("control.state_source=sensors", "sensors.delay=0.002", "platform.bearing_friction=0",
                 "platform.bearing_damping=0")  # fmt: skip
    scene = build(s)
    m, d = scene.model, scene.make_data()
    d.joint("platform_yaw").qvel = 0.5
    ideal, sensed = [], []
    for _ in range(20):
        mujoco.mj_step(m, d, nstep=s.steps_per_control)
        mujoco.mj_forward(m, d)
        ideal.append(float(d.sensor("platform_yaw_angle").data[0]))
        sensed.append(float(d.sensor("sensed_platform_yaw_angle").data[0]))
    # two periods later: the reading of step k equals the ideal one of step k - 2 (1e-9 rad: the rate
    # drifts by the gyros' coupling over 2 ms)
    np.testing.assert_allclose(sensed[5:], ideal[3:-2], atol=1e-9)


def test_gyro_drift_is_the_precession_of_a_steady_torque(tmp_path):
    # A constant torquer torque M on gyro 1's inner gimbal, nothing else (platform on a fixed base,
    # friction off): its rotor precesses at M / H about the outer axis, so its spin axis drifts by
    # M / H x 60 rad/min. The figure comes from the rotors' axes in space at the run's start and end.
    torque = 0.005  # N m
    s = scenario("duration=1.0", "platform.bearing_friction=0", "gyro1.gimbal_friction=0", "gyro1.gimbal_damping=0")
    from gyromj.study import run

    def hold(model, data):
        data.actuator("gyro1_inner").ctrl = torque

    result = run(s, controller=hold)
    drift = result.summary.to_dict()["gyro_drift_rad_per_min"]
    h = s.gyro1.rotor_polar_inertia * s.gyro1.spin_rate
    # the nutation's start-up and ripple over 1 s (about 190 periods): measured -7e-4 relative; 1 % is 14x
    assert drift["gyro1"] == pytest.approx(torque / h * 60, rel=0.01)
    # gyro 2 feels only the platform's small reaction: measured 0.18 % of gyro 1's drift
    assert drift["gyro2"] < 0.01 * drift["gyro1"]


@pytest.mark.parametrize(("rate", "acceleration"), [(0.3, 0.0), (0.0, 5.0), (0.2, -3.0)])
def test_the_free_base_model_gives_the_full_scenes_inverse_dynamics(rate, acceleration):
    # The realisable loop's programmed control runs mj_inverse on the platform alone on a free base; the
    # ideal one on the whole scene. With the base's true motion in both (the pedestal tilting about its
    # centre of mass at the given rate [rad/s] and acceleration [rad/s^2], the platform held inertially
    # still, the gyros at their null), the seven motor torques must agree: the same bodies, the same
    # poses, only the launcher replaced by its motion (round-off of 1e-9 N m).
    import dataclasses

    s = scenario("control.state_source=estimator", "control.friction_feedforward=false", name="battlefield")
    scene = build(s)
    realisable = PlatformController(scene)
    ideal_s = s.model_copy(update={"control": s.control.model_copy(update={"state_source": "ideal"})})
    ideal = PlatformController(dataclasses.replace(scene, scenario=ideal_s))
    m, d = scene.model, scene.make_data()
    tilt = m.joint("pedestal_tilt").dofadr[0]
    d.qvel[tilt] = rate
    mujoco.mj_forward(m, d)
    d.qacc[:] = 0.0
    d.qacc[tilt] = acceleration
    ideal._bind(d)
    realisable._bind(d)
    for mine, theirs in zip(ideal.ff_frame, ideal.run_frame):
        mine[:] = theirs
    qpos, qvel, qacc = ideal.ff_frame[:3]
    lay = ideal.layout
    # the platform still in space: its roll joint turns back what the pedestal's tilt turns
    qvel[lay.platform_v], qacc[lay.platform_v] = [-rate, 0.0, 0.0], [-acceleration, 0.0, 0.0]
    qvel[lay.gyro_v] = qacc[lay.gyro_v] = 0.0
    mujoco.mj_inverse(ideal.ff_model, ideal.ff_data)
    full = ideal.qfrc_inverse[lay.motor_dofs].copy()

    fq, fv, fa = realisable.ff_frame[:3]
    free_lay = realisable.layout
    fq[:] = fv[:] = fa[:] = 0.0
    base = m.body("pedestal").id
    fq[realisable.free_q + 3 : realisable.free_q + 7] = d.xquat[base]
    fv[realisable.free_v + 3 : realisable.free_v + 6] = [rate, 0.0, 0.0]  # body axes: the tilt is about x
    fa[realisable.free_v + 3 : realisable.free_v + 6] = [acceleration, 0.0, 0.0]  # the centre of mass at rest
    fq[free_lay.platform_q] = qpos[lay.platform_q]
    fv[free_lay.platform_v], fa[free_lay.platform_v] = qvel[lay.platform_v], qacc[lay.platform_v]
    fv[realisable.spin_dofs] = qvel[[m.joint(j).dofadr[0] for j in ("gyro1_spin", "gyro2_spin")]]
    mujoco.mj_inverse(realisable.ff_model, realisable.ff_data)
    free = realisable.qfrc_inverse[free_lay.motor_dofs]
    assert np.abs(full).max() > 1e-3  # the motion asks for torque: the comparison is not of zeros
    np.testing.assert_allclose(free, full, atol=1e-9)


@pytest.mark.parametrize(("name", "overrides", "reason"), [
    ("conical-scan", ["duration=0.05"], "commanded along a cone"),  # (decided before the run's length)
    ("release", ["duration=0.05"], "starts away from its held attitude"),
    ("rest", ["duration=0.3"], "shorter than 1 s"),
])  # fmt: skip
def test_no_drift_is_reported_where_the_rotors_turn_by_design_or_the_run_is_too_short(name, overrides, reason):
    # a conical scan's rotors turn with the platform by design: it read as 2e3 mrad/min of "drift"; a 0.3 s
    # run's per-minute figure is its nutation's wobble x 200. Now null, with the reason (unmeasured is null)
    from gyromj.study import run

    summary = run(scenario(*overrides, name=name)).summary.to_dict()
    assert summary["gyro_drift_rad_per_min"] is None
    assert reason in summary["unmeasured"]["gyro_drift_rad_per_min"]
