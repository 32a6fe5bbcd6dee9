"""The controller in closed loop: the paper's release and conical-scan results, modes, sensors, the
linearize and tune commands."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.io import loadmat

import gyromj
from gyromj.cli import EXIT_BAD_INPUT, main
from gyromj.controllers.feedback import PlatformController
from gyromj.model import build
from gyromj.names import CORRECTION_MOTORS

from helpers import scenario


def summary(name: str, *overrides: str) -> dict:
    return gyromj.run(scenario(*overrides, name=name)).summary.to_dict()


@pytest.fixture(scope="module")
def release_runs():
    return {w: summary("release", f"control.weights='{w}'") for w in ("initial", "optimized")}


def test_release_settles_three_times_faster_with_optimized_weights(release_runs):
    initial, optimized = release_runs["initial"], release_runs["optimized"]
    assert optimized["settled"]
    # The initial weights leave the platform short of 2 % within the 5 s run (friction holds it): their
    # settling time is unmeasured (null, with the reason), and longer than the run.
    assert initial["settling_time_s"] is None and not initial["settled"]
    assert "not settled" in initial["unmeasured"]["settling_time_s"]
    assert optimized["settling_time_s"] <= initial["sim_time_s"] / 3  # the target; measured 0.29 s
    assert all(v == 0.0 for v in optimized["saturation_fraction"].values())
    limits = {"platform": 5.0, "gyro": 0.5}  # the motors' limits; measured peaks 2.65 and 0.27 N m
    for motor, peak in optimized["max_abs_torque_nm"].items():
        assert peak <= limits[motor.split("_")[0].rstrip("12")]  # unclipped command within the limit
    assert set(optimized["max_abs_torque_nm"]) == set(CORRECTION_MOTORS)
    for key in ("platform_rms_error_rad", "settling_time_s", "saturation_fraction", "lqr_spectral_radius"):
        assert key in optimized


def test_conical_scan_tracks_the_cone():
    nominal = summary("conical-scan")
    mismatched = summary("conical-scan-mismatch")
    # the design targets (docs/design.md): after the first 0.5 s, below 2 % of the half-angle (measured
    # 0.43 %), and below 5 % with every inertia of the controller's model 10 % off (measured 0.46 %)
    assert nominal["tracking_error_rel"] < 0.02
    assert mismatched["tracking_error_rel"] < 0.05


def test_modes_switch_the_two_terms():
    s = scenario("duration=0.05", name="release")
    for mode, ff_zero, corr_zero in (("none", True, True), ("feedforward", False, True), ("correction", True, False)):
        scene = build(s.model_copy(update={"control": s.control.model_copy(update={"mode": mode})}))
        d = scene.make_data()
        if mode == "none":
            assert gyromj.run(scene.scenario, scene=scene).summary.to_dict().get("control_mode") is None
            continue
        controller = PlatformController(scene)
        controller(scene.model, d)
        assert np.all(controller.record.feedforward == 0) == ff_zero
        assert np.all(controller.record.correction == 0) == corr_zero


def test_the_controller_reads_sensors_with_their_noise_and_bias():
    clean = scenario("control.angle_noise=0.0", "control.rate_noise=0.0", name="release")
    noisy = scenario("control.angle_noise=2e-4", "control.rate_noise=3e-3", "control.angle_bias=1e-3",
                     "control.rate_bias=-2e-3", name="release")  # fmt: skip
    truth = PlatformController(build(clean))
    reader = PlatformController(build(noisy))
    d = reader.scene.make_data()
    x_true = truth.measured_state(d)
    errors = np.array([reader.measured_state(d) - x_true for _ in range(4000)])
    # 4000 draws per state: the sample mean is within 5 sigma / sqrt(4000) of the bias, the sample std within
    # 5 % of sigma (its relative standard error is 1 / sqrt(2 N) = 1.1 %)
    for cols, sigma, bias in ((slice(0, 7), 2e-4, 1e-3), (slice(7, 14), 3e-3, -2e-3)):
        e = errors[:, cols]
        np.testing.assert_allclose(e.mean(axis=0), bias, atol=5 * sigma / np.sqrt(len(e)))
        np.testing.assert_allclose(e.std(axis=0, ddof=1), sigma, rtol=0.05)
    # white: consecutive draws are uncorrelated (|r| < 5 / sqrt(N))
    r = np.corrcoef(errors[:-1, 0], errors[1:, 0])[0, 1]
    assert abs(r) < 5 / np.sqrt(len(errors))


def test_bad_control_settings_are_clear_errors(tmp_path, capsys):
    assert main(["run", "bump", "--no-log", "--set", "control.mode=fast"]) == EXIT_BAD_INPUT
    assert "control.mode" in capsys.readouterr().err
    assert main(["run", "bump", "--no-log", "--set", "control.mode=both", "--set", "control.weights=optimized"]) == 2
    assert "no optimized weights for scenario 'bump'" in capsys.readouterr().err
    # a misspelt name is refused whatever the mode (here none: no LQR would read it)
    assert main(["run", "rest", "--no-log", "--duration", "0.01", "--set", "control.weights=optimised"]) == 2
    assert "control.weights must be initial, optimized or the path of a weights file" in capsys.readouterr().err
    broken = tmp_path / "w.toml"
    broken.write_text("q = [1, 2]\nr = [1]\n")
    assert main(["run", "release", "--no-log", "--duration", "0.01", "--set", f"control.weights='{broken}'"]) == 2
    assert "q must have 14 entries" in capsys.readouterr().err


def test_linearize_exports_the_model_with_names_and_prints_the_poles(tmp_path, capsys):
    assert main(["linearize", "rest", "--out", str(tmp_path / "m.npz"), "--bode", str(tmp_path / "bode")]) == 0
    printed = capsys.readouterr().out
    assert "closed-loop poles sampled at 0.001 s" in printed and "194.4 Hz" in printed
    data = np.load(tmp_path / "m.npz")
    assert data["A"].shape == (14, 14) and data["B"].shape == (14, 7) and data["E"].shape == (14, 9)
    assert list(data["input_names"]) == list(CORRECTION_MOTORS)
    assert "platform_pitch_rate" in list(data["state_names"]) and "pedestal_tilt_acc" in list(data["disturbance_names"])
    assert sorted(p.name for p in (tmp_path / "bode").glob("*.png")) == [
        "rejection_platform_pitch.png", "rejection_platform_roll.png"
    ]  # fmt: skip
    assert main(["linearize", "rest", "--out", str(tmp_path / "m.mat")]) == 0
    mat = loadmat(tmp_path / "m.mat")
    np.testing.assert_array_equal(mat["A"], data["A"])  # the same float64 in both files: exact
    assert main(["linearize", "rest", "--out", str(tmp_path / "m.csv")]) == EXIT_BAD_INPUT
    assert main(["linearize", "release", "--bode", str(tmp_path / "b2")]) == EXIT_BAD_INPUT
    assert "fixed base" in capsys.readouterr().err


def test_tune_writes_weights_a_scenario_can_name(tmp_path, capsys):
    out = tmp_path / "w.weights.toml"
    args = ["tune", "release", "--duration", "0.3", "--evaluations", "3", "--out", str(out)]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "initial weights: cost" in printed and "unseen seed 1" in printed
    assert printed.count("  evaluation ") == 3  # --evaluations is the whole budget, the start included
    assert main(["run", "release", "--no-log", "--duration", "0.1", "--set", f"control.weights='{out}'"]) == 0
    assert main(["tune", "rest"]) == EXIT_BAD_INPUT  # no LQR in that scenario
    assert "tuning needs the LQR" in capsys.readouterr().err


def test_corrective_control_lowers_the_error_under_pedestal_excitation_tenfold():
    runs = {
        mode: summary("pedestal-excitation", "duration=3.0", f"control.mode='{mode}'")
        for mode in ("feedforward", "both")
    }
    ratio = runs["feedforward"]["platform_rms_error_rad"] / runs["both"]["platform_rms_error_rad"]
    assert ratio >= 10.0  # the target, at least 20 dB, same seed; measured 16.2 (24.2 dB)
    # the drive replays the recording: its acceleration figures are the recording's over the same span
    from gyromj.excitation import load_recording
    from gyromj.scenario import load

    e = load("pedestal-excitation").excitation
    recording = load_recording(e.recording, e.recording_start, 3.0)
    span = recording["t"] < 3.0
    # the drive follows the recording through its drift correction: measured 0.74 % (pitch) and 0.20 %
    # (tilt) off the recording's figures; 3 % is 4x
    reached = runs["both"]["pedestal_acc_std_rad_s2"]
    assert reached["pitch"] == pytest.approx(recording["pitch_acc"][span].std(), rel=0.03)
    assert reached["tilt"] == pytest.approx(recording["tilt_acc"][span].std(), rel=0.03)


def test_synthetic_pedestal_drive_reaches_the_paper_figures():
    # the paper's figures within 5 %: 40 random sinusoids per axis over 2 s (seed 0) and the drift correction;
    # measured 0.4 % (pitch) and 3.3 % (tilt), the tilt's the sampling spread of one seed's 2 s
    reached = summary(
        "pedestal-excitation", "duration=2.0", "excitation.source='synthetic'", "control.mode='feedforward'"
    )["pedestal_acc_std_rad_s2"]
    assert reached["pitch"] == pytest.approx(11.5348, rel=0.05)
    assert reached["tilt"] == pytest.approx(7.9355, rel=0.05)


def test_recording_errors_name_the_field(tmp_path):
    from gyromj.scenario import ConfigError

    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not an npz")
    for value, message in ((str(tmp_path / "missing.npz"), "does not exist"), (str(bad), "not a pedestal recording")):
        with pytest.raises(ConfigError, match=f"excitation.recording.*{message}"):
            summary("pedestal-excitation", "duration=0.1", f"excitation.recording='{value}'")
    with pytest.raises(ConfigError, match="covers"):
        summary("pedestal-excitation", "duration=30.0")


def test_the_bundled_optimized_weights_beat_the_initial_ones_on_an_unseen_seed():
    from gyromj.controllers.feedback import load_weights, state_limits
    from gyromj.controllers.lqr import initial_weights
    from gyromj.tuning import evaluate

    s = scenario("duration=2.0", name="release")  # the tuner's evaluation length; seed 0 trained
    scene = build(s.model_copy(update={"control": s.control.model_copy(update={"weights": "optimized"})}))
    q, r, _ = load_weights(scene)
    q0, r0 = initial_weights(*state_limits(scene))
    unseen = 7
    # measured 0.00072 against 0.041 (57x); the bound asks for the tuning's order of magnitude, 10x
    assert evaluate(s, q, r, unseen).cost < evaluate(s, q0, r0, unseen).cost / 10


def test_the_bundled_recording_comes_from_the_current_launcher_vibration():
    # a stale recording cannot stand: the parameters it was recorded with are those of today's scenario
    import json

    import numpy as np

    from gyromj.scenario import load, scenario_dir

    with np.load(scenario_dir() / "launcher-vibration.pedestal.npz") as data:
        meta = json.loads(str(data["meta"]))
    current = load("launcher-vibration").flat()
    assert meta["scenario"] == "launcher-vibration" and meta["seed"] == 0
    physical = ("vehicle.", "road.", "pedestal.", "turret.", "missiles.", "platform.", "gyro1.", "gyro2.", "sim.")
    recorded = {k: v for k, v in meta["parameters"].items() if k.startswith(physical) and k != "sim.progress"}
    assert recorded == {k: current[k] for k in recorded}


def test_feedforward_torques_match_the_closed_forms_at_the_start_of_a_cone():
    # At t = 0 the cone a (0, sin wt, cos wt) asks yaw acceleration -w^2 a and pitch rate a w, with the
    # gyros held at their null. Closed forms: gyro 1's rotor (along x, momentum H) pitched at q = a w needs
    # its outer torquer (about z) to supply -H q; the platform's yaw motor carries that torquer's reaction
    # on top of M_yy (-w^2 a); the pitch motor only overcomes the bearing's viscous damping at q.
    s = scenario("control.mode='feedforward'", "control.friction_feedforward=false", name="conical-scan")
    scene = build(s)
    controller = PlatformController(scene)
    controller.before_step(scene.make_data())
    u = dict(zip(CORRECTION_MOTORS, controller.record.feedforward))
    a, w = s.control.cone_half_angle, 2 * np.pi * s.control.cone_frequency
    h = s.gyro1.rotor_polar_inertia * s.gyro1.spin_rate
    m = controller.ff_model
    inertia = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, controller.ff_data, inertia)
    yaw = m.joint("platform_yaw").dofadr[0]
    assert u["gyro1_outer"] == pytest.approx(-h * a * w, rel=1e-2)  # 0.4 % measured: the frames' coupling
    # the yaw motor's closed form holds to the frames' coupling: measured 1.5e-10 relative; 7x margin
    assert u["platform_yaw"] == pytest.approx(-inertia[yaw, yaw] * w**2 * a - h * a * w, rel=1e-9)
    # the pitch motor overcomes the bearing's damping and carries the inner torquer's reaction: the rest of
    # its command is that torquer's, to 4.4e-5 of it (measured; 1e-3 allows it)
    rest = u["platform_pitch"] - s.platform.bearing_damping * a * w
    assert rest == pytest.approx(u["gyro1_inner"], rel=1e-3)
    # the inner torquer has next to nothing to do: the frames' coupling at round-off, which moves with where
    # the platform stands (6e-11 N m at a pedestal CoM 0.35 m up, 5.7e-10 at 0.197 m), against 0.089 N m
    # (1.6e8x); 1e7 leaves 16x
    assert abs(u["gyro1_outer"]) > 1e7 * abs(u["gyro1_inner"])


def test_the_free_base_feedforward_carries_the_rotors_momentum():
    # The realisable loop's programmed control runs mj_inverse on the platform alone on a free base, whose
    # rotors it sets to their commanded speed: at the cone's start gyro 1's rotor (momentum H along x)
    # pitched at q = a w needs its outer torquer to supply -H q, as in the ideal loop (the closed form above).
    # The base IMU reads the base at rest to its noise (navigation grade: 1e-6 rad/s against a w = 0.16
    # rad/s); 1 % holds the frames' coupling (0.4 % measured in the ideal loop).
    s = scenario(
        "control.mode='feedforward'", "control.friction_feedforward=false", "control.state_source='sensors'",
        name="conical-scan",
    )  # fmt: skip
    scene = build(s)
    controller = PlatformController(scene)
    controller.before_step(scene.make_data())
    u = dict(zip(CORRECTION_MOTORS, controller.record.feedforward))
    a, w = s.control.cone_half_angle, 2 * np.pi * s.control.cone_frequency
    h = s.gyro1.rotor_polar_inertia * s.gyro1.spin_rate
    assert u["gyro1_outer"] == pytest.approx(-h * a * w, rel=1e-2)


def test_what_the_controller_decides_is_its_record_read_by_the_logs_and_the_statistics(tmp_path):
    # The controller emits its period's decisions as its own record (no mailbox on the scene); the run's
    # composition hands that record to every part that reads it, and a run without a controller gives
    # them zeros. A period of the conical scan writes a nonzero reference and feedforward into it.
    from gyromj.assembly import assemble
    from gyromj.mcaplog import LogOptions, McapLog

    scene = build(scenario("control.mode='feedforward'", name="conical-scan"))
    assert not hasattr(scene, "control")
    with McapLog(scene, LogOptions(tmp_path / "a.mcap", "")) as log:
        parts = assemble(scene, observers=[log])
        (controller,) = [p for p in parts if isinstance(p, PlatformController)]
        readers = [p for p in parts if callable(getattr(p, "read_control", None))]
        assert {type(p).__name__ for p in readers} >= {"Stabilisation", "McapLog"}
        for p in readers:
            controls = [log.signals.control, log.tree.control] if p is log else [p.control]
            assert all(c is controller.record for c in controls), type(p).__name__
        d = scene.make_data()
        mujoco.mj_forward(scene.model, d)
        d.time = 0.01
        controller.before_step(d)
        assert np.any(controller.record.reference[:3] != 0) and np.any(controller.record.feedforward != 0)
        log.abort()
    quiet = build(scenario(name="bump"))
    (stabilisation,) = [p for p in assemble(quiet) if type(p).__name__ == "Stabilisation"]
    assert not np.any(stabilisation.control.reference) and not np.any(stabilisation.control.feedforward)


def test_the_bode_plots_phase_is_the_time_domain_lag_of_the_closed_loop():
    # linearize --bode drew the magnitude only (a newcomer's finding); its phase now comes from the same
    # complex ratio. Reference: the linear closed loop integrated in time (scipy's lsim) under a base
    # rate sin(wt) at 2 and 8 Hz; after the transient (the slowest closed-loop pole is -1.25 /s: 12 s,
    # fitted over the last second), the platform's inertial rate is |H| sin(wt + arg H), by least squares.
    from scipy.signal import lsim

    from gyromj.controllers.feedback import load_weights
    from gyromj.controllers.linearize import closed_loop_with_base, controlled_subsystem
    from gyromj.controllers.lqr import design
    from gyromj.model import build
    from gyromj.plots import disturbance_rejection

    scene = build(scenario(name="rest"))
    lin = controlled_subsystem(scene)
    q, r, _ = load_weights(scene)
    gains = design(lin.A, lin.B, q, r, scene.scenario.sim.ctrl_dt, scene.scenario.control.design)
    loop = closed_loop_with_base(lin, gains.K)
    col = list(loop["base"]).index("pedestal_pitch")
    row = lin.state_names.index("platform_pitch_rate")
    n = loop["A_cl"].shape[0]
    b = np.column_stack([loop["G_angle"][:, col], loop["G_rate"][:, col], loop["G_acc"][:, col]])
    t = np.arange(0.0, 12.0, 5e-5)
    late = t > 11.0
    for f in (2.0, 8.0):
        w = 2 * np.pi * f
        h = disturbance_rejection(lin, gains, np.array([f]), "pedestal_pitch", "platform_pitch")[0]
        rate = np.sin(w * t)
        inputs = np.column_stack([-np.cos(w * t) / w, rate, w * np.cos(w * t)])  # angle, rate, acceleration
        _, _, x = lsim((loop["A_cl"], b, np.eye(n), np.zeros((n, 3))), inputs, t)
        y = x[late, row] + rate[late]
        fit, *_ = np.linalg.lstsq(np.column_stack([np.sin(w * t[late]), np.cos(w * t[late])]), y, rcond=None)
        measured = complex(fit[0], fit[1])  # a sin + b cos = |H| sin(wt + arg H): H = a + i b
        # lsim's error is O((w dt)^2): measured 4e-5 in magnitude and 3e-4 rad in phase at 8 Hz
        assert abs(measured) == pytest.approx(abs(h), rel=1e-3)
        assert np.angle(measured) == pytest.approx(np.angle(h), abs=1e-3)
    assert abs(np.angle(h)) > 0.1  # (a phase worth testing: 8 Hz lags the base by more than 0.1 rad)
