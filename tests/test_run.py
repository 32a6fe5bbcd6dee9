"""The headless run and the command line: determinism, summary keys, bad input, divergence."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import gyromj
from gyromj.cli import EXIT_BAD_INPUT, EXIT_DIVERGED, main

from helpers import scenario


def trajectory(s: gyromj.Scenario) -> np.ndarray:
    states = []
    gyromj.run(s, observers=[lambda scene, d: states.append(np.concatenate([d.qpos, d.qvel]))])
    return np.array(states)


def test_same_scenario_and_seed_give_identical_trajectories():
    s = scenario("duration=0.3", name="bump")
    a, b = trajectory(s), trajectory(s)
    assert a.shape == (300, a.shape[1])
    assert np.array_equal(a, b)  # bit for bit


def test_different_seeds_give_different_trajectories_where_the_scenario_is_random():
    # release draws sensor noise from its seed; the same seed twice is bit for bit the same
    a = trajectory(scenario("duration=0.1", "seed=1", name="release"))
    b = trajectory(scenario("duration=0.1", "seed=2", name="release"))
    assert np.array_equal(a, trajectory(scenario("duration=0.1", "seed=1", name="release")))
    assert not np.array_equal(a, b)


def test_summary_json_has_the_stable_keys(tmp_path, capsys):
    out = tmp_path / "summary.json"
    assert main(["run", "bump", "--duration", "0.2", "--seed", "7", "--summary-json", str(out)]) == 0
    summary = json.loads(out.read_text())
    for key in ("scenario", "seed", "sim_time_s", "wall_time_s", "realtime_factor", "peak_angle_rad", "peak_torque_nm"):
        assert key in summary
    assert summary["scenario"] == "bump" and summary["seed"] == 7
    assert summary["sim_time_s"] == pytest.approx(0.2)  # round-off of the step count
    printed = capsys.readouterr().out
    assert "real time" in printed and "peak joint angles" in printed
    table = (Path(__file__).resolve().parents[1] / "docs" / "summary.md").read_text()
    undocumented = [key for key in summary if f"`{key}`" not in table]
    assert undocumented == []  # every key of the JSON is in the documented table


def test_the_bump_moves_the_launcher_and_a_flat_road_does_not():
    bump = gyromj.run(scenario("duration=1.0", name="bump")).summary.to_dict()["peak_angle_rad"]
    rest = gyromj.run(scenario("duration=1.0", "vehicle.speed=10.0", name="rest")).summary.to_dict()["peak_angle_rad"]
    # a 5 cm bump under one axle of a 4 m wheelbase pitches a rigid chassis 12.5 mrad; through the
    # suspension the peak is 3.8 mrad (measured): 1 mrad is well below it, and far above a flat road's
    assert bump["vehicle_pitch"] > 1e-3
    # starts at the static equilibrium, nothing to excite: measured 2.3e-7 rad (the equilibrium's residual)
    assert rest["vehicle_pitch"] < 1e-6


BAD_INPUTS = [
    (["--set", "pedestal.mass=-3"], ["pedestal.mass", "greater than 0", "-3"]),
    (["--set", "pedestal.mas=3"], ["unknown key", "pedestal.mas"]),
    (["--set", "pedestal.mass=abc"], ["pedestal.mass", "valid number", "'abc'"]),
    (["--set", "turret.mount_stiffness=[1e6, 1e6, 0, 1e6]"], ["turret.mount_stiffness[2]", "greater than 0", "0"]),
    (["--set", "turret.mount_stiffness=1e6"], ["turret.mount_stiffness", "must be a list ([a, b, ...])", "1000000.0"]),
    (["--set", "turret.mount_stiffness=[1e6, 1e6]"], ["turret.mount_stiffness", "must have at least 4 items", "[N/m]"]),
    (["--set", "sim.timestep=0"], ["sim.timestep", "greater than or equal to 0.000001", "0"]),
    (["--set", "sim.ctrl_dt=0.00015"], ["sim.ctrl_dt", "whole multiple", "0.00015"]),
    (["--set", "sim.integrator=Euler"], ["sim.integrator", "'RK4' or 'implicit'", "'Euler'", "diverge"]),
    (["--set", "novalue"], ["--set", "key=value", "'novalue'"]),
    (["--set", "pedestal.mass="], ["--set pedestal.mass", "empty"]),
    (["--duration", "-1"], ["duration", "greater than 0", "-1"]),
    (["--seed", "-2"], ["seed", "greater than or equal to 0", "-2"]),
]


@pytest.mark.parametrize(("args", "expected"), BAD_INPUTS, ids=[a[-1] for a, _ in BAD_INPUTS])
def test_bad_input_gets_one_clear_line_and_exit_2(args, expected, capsys):
    assert main(["run", "rest", *args]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    for fragment in expected:
        assert fragment in err


def test_unknown_scenario_and_malformed_toml(tmp_path, capsys):
    assert main(["run", "no-such-scenario"]) == EXIT_BAD_INPUT
    assert "unknown scenario 'no-such-scenario'" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = [\n")
    assert main(["run", str(bad)]) == EXIT_BAD_INPUT
    assert "not valid TOML" in capsys.readouterr().err
    wrong_type = tmp_path / "wrong.toml"
    wrong_type.write_text('duration = "long"\n')
    assert main(["run", str(wrong_type)]) == EXIT_BAD_INPUT
    assert "duration must be a valid number [s], got 'long'" in capsys.readouterr().err


def test_summary_json_into_a_missing_folder_is_refused(tmp_path, capsys):
    assert main(["run", "rest", "--summary-json", str(tmp_path / "nope" / "s.json")]) == EXIT_BAD_INPUT
    assert "does not exist" in capsys.readouterr().err


def test_diverging_physics_stops_with_exit_3_naming_the_warning(capsys):
    # A 5 ms RK4 step on tyres a thousand times too stiff: h omega far beyond RK4's stability limit.
    args = ["--set", "sim.timestep=0.005", "--set", "sim.ctrl_dt=0.005", "--set", "vehicle.tyre_stiffness=1e12"]
    assert main(["run", "rest", *args]) == EXIT_DIVERGED
    err = capsys.readouterr().err
    assert "mjWARN_BAD" in err and "t = " in err


def test_console_script_never_shows_a_traceback():
    exe = Path(sys.executable).with_name("gyromj")
    done = subprocess.run([str(exe), "run", "--set", "pedestal.mass=-1"], capture_output=True, text=True)
    assert done.returncode == EXIT_BAD_INPUT
    assert "Traceback" not in done.stderr and "pedestal.mass" in done.stderr
    listed = subprocess.run([str(exe), "scenarios"], capture_output=True, text=True, check=True).stdout
    assert all(b.name in listed for b in gyromj.bundled_scenarios())


def test_view_without_a_display_says_so(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", "rest"]) == EXIT_BAD_INPUT
    assert "no display" in capsys.readouterr().err


def test_the_console_names_the_control_that_acted(capsys):
    # feedforward only: the programmed control alone, no LQR (its gains are designed but never applied)
    for mode, said, unsaid in (("feedforward", "control feedforward only (programmed control, no LQR", "LQR, weights"),
                               ("both", "control both (discrete LQR, weights", "feedforward only")):  # fmt: skip
        assert main(["run", "release", "--duration", "0.05", "--no-log", "--set", f"control.mode={mode}"]) == 0
        out = capsys.readouterr().out
        assert said in out and unsaid not in out, out


def test_a_paced_run_keeps_to_its_rate_of_simulated_time(tmp_path):
    # --rate R: R simulated seconds per wall-clock second at most (a live viewer's real time at 1). The pacer
    # waits before each control period, so the loop cannot end before (duration - one period) / R, less a
    # millisecond between the pacer's clock and the summary's. A lower bound only: how far above it the run
    # ends depends on the machine.
    period = 1e-3  # the bundled scenarios' control period [s]
    for rate, duration in ((1.0, 0.4), (0.5, 0.2)):
        out = tmp_path / f"paced-{rate}.json"
        argv = ["run", "bump", "--duration", str(duration), "--no-log", "--rate", str(rate), "--summary-json", str(out)]
        assert main(argv) == 0
        assert json.loads(out.read_text())["wall_time_s"] >= (duration - period) / rate - 1e-3
    assert main(["run", "bump", "--duration", "0.01", "--no-log", "--rate", "-1"]) == 2
    import socket  # --live is paced in real time unless told otherwise

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    out = tmp_path / "live.json"
    argv = ["run", "bump", "--duration", "0.3", "--live", "--live-port", str(port), "--out", str(tmp_path / "l.mcap")]
    assert main([*argv, "--summary-json", str(out)]) == 0
    assert json.loads(out.read_text())["wall_time_s"] >= 0.3 - period - 1e-3


def test_peak_platform_angles_are_measured_from_level():
    # A run at rest showed 4.29 mrad of platform pitch as its "peak": the gimbal angle that holds the platform
    # level on the launcher's static pose (the pedestal's sag). The peaks are of the motion from level now:
    # at rest, round-off of a platform that does not move; released from 35 mrad on a fixed base (where
    # the gimbal angles are the z-y-x Euler angles), the release itself (the loop does not overshoot it).
    from gyromj.model import build
    from gyromj.names import PLATFORM_JOINTS
    from gyromj.study import run

    rest = scenario("duration=0.3", name="rest")
    scene = build(rest)
    held = [scene.make_data().joint(j).qpos[0] for j in PLATFORM_JOINTS]
    assert max(abs(a) for a in held) > 1e-3  # the static pose's gimbal angles: what the peak showed before
    peaks = run(rest, scene=scene).summary.to_dict()["peak_angle_rad"]
    assert max(peaks[j] for j in PLATFORM_JOINTS) < 1e-6  # the platform holds level: measured 1.4e-9 rad
    release = scenario("duration=0.5", name="release")
    peaks = run(release).summary.to_dict()["peak_angle_rad"]
    for joint, start in zip(("platform_yaw", "platform_pitch", "platform_roll"), release.platform.initial_angles):
        # the initial displacement is the peak, read after the first step, which has moved it by 6.5e-6 of it
        assert peaks[joint] == pytest.approx(start, rel=1e-4), joint


def test_a_diverged_run_leaves_no_mujoco_log_and_prints_no_raw_warning(tmp_path, monkeypatch, capsys):
    # MuJoCo's default handler printed "WARNING: Nan, Inf or huge value ..." and wrote MUJOCO_LOG.TXT into
    # the user's folder; gyromj hears the warnings now (its error names the one that ended the run)
    monkeypatch.chdir(tmp_path)
    stiff = "pedestal.mount_stiffness=[1e15, 1e15, 1e15, 1e15]"  # a step the explicit integrator cannot take
    argv = ["run", "bump", "--duration", "0.05", "--no-log", "--summary-json", "s.json", "--set", stiff]
    assert main(argv) == 3
    err = capsys.readouterr().err
    assert "physics diverged" in err and "mjWARN_BADQACC" in err
    assert "WARNING: Nan" not in err and "MuJoCo warned" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no MUJOCO_LOG.TXT, no summary of a broken run
