"""MCAP logs: round trip against the simulation's state, schemas, the transform tree, one clock,
reproducibility, and the behaviour on Ctrl-C, SIGTERM, SIGKILL, truncated files and bad paths."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
from google.protobuf.json_format import MessageToDict
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from scipy.spatial.transform import Rotation

import gyromj
from gyromj.cli import EXIT_BAD_INPUT, main
from gyromj.logread import message_class, scan
from gyromj.mcaplog import EPOCH_NS, FLUSH_EVERY_S, LogOptions, McapLog
from gyromj.model import build
from gyromj.names import CORRECTION_MOTORS

from helpers import scenario

GYROMJ = str(Path(sys.executable).with_name("gyromj"))
REPO = Path(__file__).resolve().parents[1]


def logged_run(path: Path, *overrides: str, name: str = "bump"):
    """A short logged run; returns the scene and, per control period, the raw state the log should hold."""
    s = scenario("duration=0.25", *overrides, name=name)
    scene = build(s)
    log = McapLog(scene, LogOptions(path, f"# test\nname = '{name}'\n", signal_every=1))  # every control period
    m = scene.model
    states = []

    class Record:  # each period's raw state, and the controller's record the log should hold
        def read_control(self, control):
            self.control = control

        def before_step(self, d):
            record(self.control, d)

    def record(control, d):
        states.append(
            {
                "time": d.time,
                "qpos": d.qpos.copy(),
                "qvel": d.qvel.copy(),
                "platform_quat": d.sensor("platform_attitude").data.copy(),
                "pedestal_angacc": d.sensor("pedestal_angacc").data.copy(),
                "force": d.actuator_force.copy(),
                "road": d.mocap_pos[:, 2].copy(),
                "feedforward": control.feedforward.copy(),
                "correction": control.correction.copy(),
            }
        )

    result = gyromj.run(s, scene=scene, observers=[log, Record()])
    log.close(result.summary.to_dict())
    return scene, m, states


@pytest.fixture(scope="module")
def bump_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "bump.mcap"
    scene, m, states = logged_run(path)
    return path, scene, m, states


def messages(path: Path):
    with path.open("rb") as f:
        reader = make_reader(f)
        yield from reader.iter_messages(log_time_order=True)


def test_round_trip_matches_the_simulation_state(bump_log):
    path, scene, m, states = bump_log
    by_time = {EPOCH_NS + round(st["time"] * 1e9): st for st in states}
    seen = 0
    classes = {}
    for schema, channel, message in messages(path):
        if not schema.name.startswith("gyromj."):
            continue
        st = by_time[message.log_time]
        cls = classes.setdefault(schema.id, message_class(schema))
        body = MessageToDict(
            cls.FromString(message.data), preserving_proto_field_name=True, always_print_fields_with_no_presence=True
        )
        q, v = st["qpos"], st["qvel"]
        if channel.topic == "/platform/state":
            roll, pitch, yaw = Rotation.from_quat(st["platform_quat"], scalar_first=True).as_euler("ZYX")[::-1]
            assert body["roll"] == pytest.approx(roll, abs=1e-12)
            assert body["pitch"] == pytest.approx(pitch, abs=1e-12)
            assert body["yaw"] == pytest.approx(yaw, abs=1e-12)
            assert body["gimbal"]["pitch"] == q[m.joint("platform_pitch").qposadr[0]]
            assert body["gimbal"]["roll_rate"] == v[m.joint("platform_roll").dofadr[0]]
        elif channel.topic == "/gyros/state":
            assert body["gyro1_inner"] == q[m.joint("gyro1_inner").qposadr[0]]
            assert body["gyro2_spin_rate"] == v[m.joint("gyro2_spin").dofadr[0]]
        elif channel.topic == "/motors/torque":
            assert body["platform_roll"]["applied"] == st["force"][m.actuator("platform_roll").id]
            k = CORRECTION_MOTORS.index("gyro2_inner")
            assert body["gyro2_inner"]["feedforward"] == st["feedforward"][k]
            assert body["gyro2_inner"]["correction"] == st["correction"][k]
            assert body["platform_pitch"]["command"] == pytest.approx(
                st["feedforward"][1] + st["correction"][1], abs=1e-15
            )
        elif channel.topic == "/launcher/state":
            assert body["pedestal"]["pitch"] == q[m.joint("pedestal_pitch").qposadr[0]]
            assert body["pedestal"]["pitch_acc"] == st["pedestal_angacc"][1]
            assert body["missiles"]["missile_3"] == q[m.joint("missile_3_rail").qposadr[0]]
            assert body["road"]["rl"] == st["road"][m.body("road_rl").mocapid[0]]
        seen += 1
    assert seen == 4 * len(states)


def test_every_message_decodes_against_its_schema_and_keeps_one_clock(bump_log):
    path = bump_log[0]
    names = {}
    for schema, channel, message in messages(path):
        names[channel.topic] = schema.name
        assert message.publish_time == message.log_time  # one clock: simulation time
        assert message.log_time >= EPOCH_NS
        assert schema.encoding == "protobuf" and channel.message_encoding == "protobuf"
        decoded = message_class(schema).FromString(message.data)  # raises on bytes that do not match
        if schema.name == "foxglove.FrameTransforms":
            stamps = [t.timestamp for t in decoded.transforms]
        elif schema.name == "foxglove.SceneUpdate":
            stamps = [e.timestamp for e in decoded.entities]
        else:
            stamps = [decoded.timestamp]
        assert len({(s.seconds, s.nanos) for s in stamps}) == 1
        stamp = stamps[0].seconds * 10**9 + stamps[0].nanos
        assert stamp == message.log_time
    assert names["/tf"] == "foxglove.FrameTransforms"
    assert names["/scene"] == "foxglove.SceneUpdate"
    assert names["/platform/state"] == "gyromj.PlatformState"


def test_transform_tree_has_one_root_and_unit_quaternions(bump_log):
    path, scene, m, _ = bump_log
    tf_class = scene_entities = None
    for schema, channel, message in messages(path):
        if channel.topic == "/tf":
            tf_class = tf_class or message_class(schema)
            decoded = tf_class.FromString(message.data)
            parents = {}
            for t in decoded.transforms:
                assert t.child_frame_id not in parents, "a child with two parents"
                parents[t.child_frame_id] = t.parent_frame_id
                q = np.array([t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z])
                assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-9)
            roots = set(parents.values()) - set(parents)
            assert roots == {"world"}
            for name in ("vehicle", "pedestal", "platform", "gyro1_rotor", "turret_platform", "missile_4", "road"):
                assert name in parents
            frames = set(parents) | roots
        elif channel.topic == "/scene":
            scene_entities = message_class(schema).FromString(message.data).entities
    assert scene_entities, "no geometry"
    for entity in scene_entities:
        assert entity.frame_locked
        assert entity.frame_id in frames
    chain, frame = [], "gyro1_rotor"
    while frame != "world":
        frame = parents[frame]
        chain.append(frame)
    assert chain == [
        "gyro1_inner_frame",
        "gyro1_outer_frame",
        "platform",
        "inner_frame",
        "outer_frame",
        "pedestal",
        "vehicle",
        "world",
    ]


def test_log_is_reproducible_from_its_attachments_and_metadata(bump_log):
    path, scene, m, _ = bump_log
    info = scan(path)
    assert info.closed
    compiled = mujoco.MjModel.from_xml_string(info.attachments["scene.xml"].decode())
    assert (compiled.nv, compiled.nbody, compiled.nu) == (m.nv, m.nbody, m.nu)
    np.testing.assert_array_equal(compiled.body_mass, m.body_mass)
    assert "name = 'bump'" in info.attachments["scenario.toml"].decode()
    run = info.metadata["gyromj.run"]
    assert run["mujoco_version"] == mujoco.__version__ and run["seed"] == "0"
    assert {k: json.loads(v) for k, v in info.metadata["gyromj.parameters"].items()} == scene.scenario.flat()


def test_every_chunk_spans_at_most_one_simulated_second(tmp_path):
    path = tmp_path / "long.mcap"
    logged_run(path, "duration=2.5", "sim.ctrl_dt=0.005", name="rest")
    with path.open("rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) >= 3
    for chunk in chunks:  # ended every half second: with the writer's lag a kill loses less than 1 s
        assert chunk.message_end_time - chunk.message_start_time < FLUSH_EVERY_S * 1e9


def _start(tmp_path: Path, out: Path, duration: str = "60") -> subprocess.Popen:
    return subprocess.Popen(
        [GYROMJ, "run", "rest", "--duration", duration, "--out", str(out), "--set", "sim.ctrl_dt=0.002"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_data(out: Path, proc: subprocess.Popen, seconds: float = 1.2) -> None:
    """Wait until the log, written as FILE.partial while the run goes, holds more than ``seconds`` of
    simulated time (at least one flush)."""
    deadline = time.monotonic() + 120
    partial = out.with_name(out.name + ".partial")
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        assert not out.exists()  # the final name appears only once the log is closed
        if partial.exists() and partial.stat().st_size > 0 and scan(partial).duration_s > seconds:
            return
        time.sleep(0.3)
    raise AssertionError("no data in the log")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_closes_the_log_and_exits_non_zero(tmp_path, sig):
    out = tmp_path / "interrupted.mcap"
    proc = _start(tmp_path, out)
    _wait_for_data(out, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig
    assert f"interrupted by {signal.Signals(sig).name}" in err
    info = scan(out)
    assert info.closed
    assert info.duration_s > 1.2
    assert json.loads(info.metadata["gyromj.summary"]["interrupted"]) is True


def test_killed_run_leaves_a_readable_log_that_says_it_was_not_closed(tmp_path):
    out = tmp_path / "killed.mcap"
    proc = _start(tmp_path, out)
    _wait_for_data(out, proc, seconds=2.0)
    proc.kill()
    proc.communicate(timeout=30)
    assert not out.exists()  # never a half-written file under the final name
    out = out.with_name("killed.mcap.partial")
    info = scan(out)
    assert not info.closed
    assert info.duration_s >= 2.0 and info.message_counts["/platform/state"] > 0
    printed = subprocess.run([GYROMJ, "info", str(out)], capture_output=True, text=True)
    assert printed.returncode == 0 and "closed     NO" in printed.stdout and "Traceback" not in printed.stderr


def test_info_and_plot_on_truncated_and_foreign_files(bump_log, tmp_path, capsys):
    long_log = tmp_path / "long.mcap"
    logged_run(long_log, "duration=2.5", "sim.ctrl_dt=0.005", name="rest")
    data = long_log.read_bytes()
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(data[: int(len(data) * 0.7)])  # cuts the last chunks
    assert main(["info", str(truncated)]) == 0
    assert "closed     NO" in capsys.readouterr().out
    assert main(["plot", str(truncated), "--out", str(tmp_path / "figs")]) == 0
    assert len(list((tmp_path / "figs").glob("*.png"))) == 5
    head_only = tmp_path / "head.mcap"  # cut inside the first chunk: nothing to draw, and it says so
    head_only.write_bytes(bump_log[0].read_bytes()[:5000])
    assert main(["plot", str(head_only), "--out", str(tmp_path / "none")]) == EXIT_BAD_INPUT
    assert "no messages on" in capsys.readouterr().err
    foreign = tmp_path / "notes.mcap"
    foreign.write_text("not a log\n")
    for command in (["info", str(foreign)], ["plot", str(foreign), "--out", str(tmp_path / "x")]):
        assert main(command) == EXIT_BAD_INPUT
        assert "not an MCAP file" in capsys.readouterr().err
    assert main(["info", str(tmp_path / "missing.mcap")]) == EXIT_BAD_INPUT
    assert "does not exist" in capsys.readouterr().err


def test_plot_draws_the_papers_figures(bump_log, tmp_path, capsys):
    assert main(["plot", str(bump_log[0]), "--out", str(tmp_path / "figs")]) == 0
    names = sorted(p.name for p in (tmp_path / "figs").glob("*.png"))
    assert names == [
        "correction_moments.png",
        "gyros.png",
        "launcher_accelerations.png",
        "platform.png",
        "platform_path.png",
    ]
    assert all((tmp_path / "figs" / n).stat().st_size > 10_000 for n in names)


def test_output_paths_are_checked_and_logs_never_half_overwritten(tmp_path, capsys):
    args = ["run", "rest", "--duration", "0.05"]
    assert main([*args, "--out", str(tmp_path / "nope" / "a.mcap")]) == EXIT_BAD_INPUT
    assert "does not exist" in capsys.readouterr().err
    not_a_folder = tmp_path / "file"
    not_a_folder.write_text("x")
    assert main([*args, "--out", str(not_a_folder / "a.mcap")]) == EXIT_BAD_INPUT
    assert "not a folder" in capsys.readouterr().err
    existing = tmp_path / "old.mcap"
    existing.write_bytes(b"old log")
    assert main([*args, "--out", str(existing)]) == EXIT_BAD_INPUT
    assert "--force" in capsys.readouterr().err
    assert existing.read_bytes() == b"old log"
    assert main([*args, "--out", str(existing), "--force"]) == 0
    assert scan(existing).closed
    assert not (tmp_path / "old.mcap.partial").exists()
    assert main([*args, "--tf-rate", "30"]) == EXIT_BAD_INPUT
    assert "--tf-rate must be the control rate 1000 Hz divided by a whole number" in capsys.readouterr().err
    for bad in ("0", "nan", "1e5"):
        assert main([*args, "--magnify", bad, "--out", str(tmp_path / "m.mcap")]) == EXIT_BAD_INPUT
        assert "--magnify must be a number from 1 to 10000" in capsys.readouterr().err
    assert not (tmp_path / "m.mcap").exists()


def test_the_log_says_its_rates_and_magnification(tmp_path):
    # the defaults (50 Hz signals and transforms, x100) and a user's choice both land in gyromj.run
    default, chosen = tmp_path / "default.mcap", tmp_path / "chosen.mcap"
    assert main(["run", "rest", "--duration", "0.2", "--out", str(default)]) == 0
    args = ["--signal-rate", "1000", "--tf-rate", "100", "--magnify", "20"]
    assert main(["run", "rest", "--duration", "0.2", "--out", str(chosen), *args]) == 0
    for path, (signals, tf, magnification) in ((default, (50.0, 50.0, 100.0)), (chosen, (1000.0, 100.0, 20.0))):
        info = scan(path)
        run = info.metadata["gyromj.run"]
        assert (float(run["signal_rate_hz"]), float(run["tf_rate_hz"]), float(run["magnification"])) == (
            signals,
            tf,
            magnification,
        )
        # 0.2 s at the signal rate: one sample per period from t = 0 (the last period's sample included)
        assert info.message_counts["/platform/state"] == round(0.2 * signals), path


def test_default_log_goes_to_a_new_file_under_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "rest", "--duration", "0.05"]) == 0
    assert main(["run", "rest", "--duration", "0.05"]) == 0
    logs = sorted((tmp_path / "runs").glob("rest-*.mcap"))
    assert len(logs) == 2 and all(scan(p).closed for p in logs)


def test_live_serves_a_websocket_on_loopback(tmp_path):
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    s = scenario("duration=0.05")
    scene = build(s)
    log = McapLog(scene, LogOptions(tmp_path / "live.mcap", live=True, live_port=port))
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=5) as conn:
            conn.sendall(
                b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
                b"Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n"
            )
            assert conn.recv(1024).startswith(b"HTTP/1.1 101")
        gyromj.run(s, scene=scene, observers=[log])
    finally:
        log.close()
    assert scan(tmp_path / "live.mcap").closed


def test_layout_plots_only_fields_the_log_has(bump_log):
    from gyromj.logread import read_series

    layout = json.loads((REPO / "foxglove" / "gyromj-layout.json").read_text())
    _, series = read_series(bump_log[0], ["/platform/state", "/gyros/state", "/motors/torque", "/launcher/state"])
    panels = layout["configById"]
    assert any(key.startswith("3D!") for key in panels)
    for key, config in panels.items():
        for path in config.get("paths", []):
            topic, _, field = path["value"].partition(".")
            assert field in series[topic], f"{key}: {path['value']} is not in the log"


def test_run_restores_the_signal_handlers():
    # The run command installs its SIGINT/SIGTERM handlers only while it runs.
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    assert main(["run", "rest", "--duration", "0.01", "--no-log"]) == 0
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_the_committed_layout_is_the_one_gyromj_makes():
    # foxglove/gyromj-layout.json is written by scripts/make_layout.py from gyromj.foxlayout; an edit by
    # hand would be lost at the next make
    from gyromj.foxlayout import layout

    assert json.loads((REPO / "foxglove" / "gyromj-layout.json").read_text()) == layout()


def test_layout_titles_are_under_the_keys_the_viewers_read():
    # Foxglove and Lichtblick read a panel's title from foxglovePanelTitle / lichtblickPanelTitle; a
    # "title" key is ignored (every plot was headed "Plot")
    layout = json.loads((REPO / "foxglove" / "gyromj-layout.json").read_text())
    for key, config in layout["configById"].items():
        assert "title" not in config, key
        assert config.get("foxglovePanelTitle") and config["foxglovePanelTitle"] == config["lichtblickPanelTitle"], key


def test_the_magnified_twin_shows_each_deviation_times_the_magnification():
    # The twin's platform turns by MAGNIFICATION x the platform's inertial deviation from its reference
    # (a rotation angle), and each twin gyro gimbal by MAGNIFICATION x its joint angle, about the same
    # axes; the root holds the reference attitude at the platform's position.
    from gyromj.controllers.record import ControlRecord
    from gyromj.foxscene import TransformTree

    MAGNIFICATION = 30.0  # not the default, which must not be hard-wired
    from gyromj.model import set_platform_attitude

    scene = build(scenario(name="bump"))
    d = scene.make_data()
    yaw, pitch, roll = 1e-3, -2e-3, 0.5e-3
    set_platform_attitude(scene.model, d, (yaw, pitch, roll))
    d.qpos[scene.model.joint("gyro1_outer").qposadr[0]] = 2e-3
    mujoco.mj_kinematics(scene.model, d)
    mujoco.mj_sensorPos(scene.model, d)
    tree = TransformTree(scene, MAGNIFICATION)
    tree.read_control(ControlRecord(reference=np.array([roll, pitch, 0.0, 0, 0, 0])))  # differs in yaw only
    frames = {child: (parent, p, q) for parent, child, p, q in tree.frames(tree.snapshot(d))}
    parent, position, reference = frames["magnified"]
    assert parent == "world"
    np.testing.assert_allclose(position, d.xpos[scene.model.body("platform").id], atol=1e-15)  # copied
    expected = Rotation.from_euler("ZYX", [0.0, pitch, roll])
    assert (Rotation.from_quat(reference, scalar_first=True).inv() * expected).magnitude() < 1e-12  # round-off
    twin = Rotation.from_quat(frames["magnified_platform"][2], scalar_first=True).as_rotvec()
    # the deviation is a 1e-3 rad turn (the yaw) about the world's z seen from the reference; x100 it is
    # 0.1 rad about the same axis. The gimbals' set-up (fixed-point iteration to 1e-12) bounds the agreement
    deviation = (expected.inv() * Rotation.from_euler("ZYX", [yaw, pitch, roll])).as_rotvec()
    assert np.linalg.norm(deviation) == pytest.approx(yaw, rel=1e-6)  # a turn of the yaw's size
    np.testing.assert_allclose(twin, MAGNIFICATION * deviation, rtol=0, atol=1e-9)
    outer = Rotation.from_quat(frames["magnified_gyro1_outer_frame"][2], scalar_first=True).as_rotvec()
    axis = scene.model.joint("gyro1_outer").axis
    np.testing.assert_allclose(outer, MAGNIFICATION * 2e-3 * axis, atol=1e-12)  # round-off


def test_a_large_deviation_is_capped_in_the_twin_not_wrapped():
    # release starts 35 mrad off on each axis (61 mrad in all): x100 is 6.1 rad, past half a turn, which
    # would show as a small turn the other way; capped, the twin turns by MAGNIFIED_CAP_RAD the same way
    from gyromj.foxscene import MAGNIFIED_CAP_RAD, TransformTree
    from gyromj.model import set_platform_attitude

    scene = build(scenario(name="bump"))
    d = scene.make_data()
    angles = (0.035, 0.035, 0.035)  # yaw, pitch, roll
    set_platform_attitude(scene.model, d, angles)
    d.qpos[scene.model.joint("gyro2_inner").qposadr[0]] = -0.01  # x100: -1 rad, capped
    mujoco.mj_kinematics(scene.model, d)
    mujoco.mj_sensorPos(scene.model, d)
    tree = TransformTree(scene)
    frames = {child: q for _, child, _, q in tree.frames(tree.snapshot(d))}
    twin = Rotation.from_quat(frames["magnified_platform"], scalar_first=True).as_rotvec()
    true = Rotation.from_euler("ZYX", angles).as_rotvec()  # the reference is zero here
    np.testing.assert_allclose(twin, MAGNIFIED_CAP_RAD * true / np.linalg.norm(true), atol=1e-9)  # set-up
    inner = Rotation.from_quat(frames["magnified_gyro2_inner_frame"], scalar_first=True).as_rotvec()
    np.testing.assert_allclose(inner, -MAGNIFIED_CAP_RAD * scene.model.joint("gyro2_inner").axis, atol=1e-12)


def test_the_mount_frames_point_along_their_elements():
    # Each mount element's frame sits at its lower end, its z axis at the upper end: the coil drawn on
    # it stands where MuJoCo's tendon is.
    from gyromj.foxscene import TransformTree, mount_elements

    scene = build(scenario(name="bump"))
    d = scene.make_data()
    d.qpos[scene.model.joint("pedestal_pitch").qposadr[0]] += 0.02  # tilted, so that z is not trivially up
    mujoco.mj_kinematics(scene.model, d)
    tree = TransformTree(scene)
    frames = {child: (parent, p, q) for parent, child, p, q in tree.frames(tree.snapshot(d))}
    elements = mount_elements(scene.model)
    assert len(elements) == 8  # four under the pedestal, four under the turret
    for name, lower, upper in elements:
        parent, position, quat = frames[name]
        body = scene.model.body(parent).id
        rot = d.xmat[body].reshape(3, 3)
        np.testing.assert_allclose(d.xpos[body] + rot @ position, d.site_xpos[lower], atol=1e-12)
        z_world = rot @ Rotation.from_quat(quat, scalar_first=True).apply([0.0, 0.0, 1.0])
        along = d.site_xpos[upper] - d.site_xpos[lower]
        np.testing.assert_allclose(z_world, along / np.linalg.norm(along), atol=1e-12)  # round-off


def test_info_says_what_run_it_was(bump_log, capsys):
    # The control mode (a control-off companion's log says so), the physics step, and the span of the
    # messages beside the simulated time (the last sample is a signal period before the end).
    path, scene, _, _ = bump_log
    assert main(["info", str(path)]) == 0
    printed = capsys.readouterr().out
    s = scene.scenario
    assert f"control.mode {s.control.mode}" in printed
    assert f"physics step {s.sim.timestep * 1e3:.4g} ms" in printed
    assert "s of messages" in printed and "the run simulated" in printed


def test_info_shows_the_runs_results_from_the_summary_it_was_closed_with(tmp_path, capsys):
    # the headline figures, in the units it names, and an unmeasured one with its reason
    log, record = tmp_path / "r.mcap", tmp_path / "r.json"
    assert main(["run", "bump", "--duration", "0.3", "--out", str(log), "--summary-json", str(record)]) == 0
    summary = json.loads(record.read_text())
    capsys.readouterr()
    assert main(["info", str(log)]) == 0
    printed = capsys.readouterr().out
    rms, peak = 1e3 * summary["platform_rms_error_rad"], 1e3 * summary["platform_peak_error_rad"]
    assert f"platform inertial attitude error: rms {rms:.3g} mrad, peak {peak:.3g} mrad" in printed
    assert f"isolation [dB] not measured ({summary['unmeasured']['isolation_db']})" in printed
    assert f"pedestal_pitch {summary['sigma_accel_pedestal_pitch_rad_s2']:.3g}" in printed


_KEYS = {
    "gyromj.run": ["scenario", "seed", "gyromj_version", "signal_rate_hz", "tf_rate_hz", "ctrl_dt_s", "magnification",
                   "sim_timestep_s"],
    "gyromj.parameters": ["control.mode", "control.state_source"],
    "gyromj.summary": ["sim_time_s", "wall_time_s", "interrupted", "unmeasured", "platform_rms_error_rad",
                       "platform_peak_error_rad", "settling_time_s", "isolation_db", "tracking_error_rel",
                       "sigma_accel_pedestal_pitch_rad_s2", "control_mode"],
}  # fmt: skip
_CRAFTED = st.one_of(
    st.text(max_size=300),
    st.sampled_from(
        ["null", "true", "[1, 2]", '{"a": 1}', '"text"', "NaN", "1e400", "-0", "[" * 3000, "{}", "9" * 5000]
    ),
)


def _with_metadata(source: Path, target: Path, metadata: dict[str, dict[str, str]]) -> None:
    """A copy of a log's messages with the given metadata records in place of its own."""
    from mcap.writer import Writer

    with source.open("rb") as f, target.open("wb") as out:
        reader = make_reader(f)
        writer = Writer(out)
        writer.start()
        summary = reader.get_summary()
        schemas = {sid: writer.register_schema(sc.name, sc.encoding, sc.data) for sid, sc in summary.schemas.items()}
        channels = {cid: writer.register_channel(ch.topic, ch.message_encoding, schemas.get(ch.schema_id, 0))
                    for cid, ch in summary.channels.items()}  # fmt: skip
        for _, channel, message in reader.iter_messages():
            writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        for name, record in metadata.items():
            writer.add_metadata(name, record)
        writer.finish()


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])  # ~2 s each
@given(data=st.data())
def test_plot_draws_a_log_with_crafted_metadata_without_failing(bump_log, tmp_path_factory, data):
    # plot raised AttributeError or TypeError on a crafted summary (the hostile probe), and hung on a 5 MB
    # scenario name (the title was never cut); it draws what it can now
    metadata = {}
    for name, keys in _KEYS.items():
        chosen = data.draw(st.lists(st.sampled_from(keys), unique=True), label=name)
        metadata[name] = {k: data.draw(_CRAFTED, label=k) for k in chosen}
    metadata["gyromj.summary"]["isolation_curve_db"] = data.draw(st.sampled_from(
        ['"x"', "[1]", '{"frequency_hz": [1, 2], "isolation_db": [1]}', '{"frequency_hz": "a"}']))  # fmt: skip
    metadata["gyromj.run"]["scenario"] = "s" * data.draw(st.sampled_from([10, 5_000_000]))
    folder = tmp_path_factory.mktemp("crafted")
    _with_metadata(bump_log[0], folder / "crafted.mcap", metadata)
    assert main(["plot", str(folder / "crafted.mcap"), "--out", str(folder / "figures")]) == 0
    assert (folder / "figures" / "platform.png").is_file()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_info_reads_a_crafted_logs_metadata_without_failing(tmp_path, capsys, data):
    # A log from another program (or edited) may hold any text under gyromj's metadata names: info shows
    # what it can and never raises (a crafted log gave a traceback before).
    from mcap.writer import Writer

    path = tmp_path / "crafted.mcap"
    with path.open("wb") as f:
        writer = Writer(f)
        writer.start()
        for name, keys in _KEYS.items():
            chosen = data.draw(st.lists(st.sampled_from(keys), unique=True), label=name)
            writer.add_metadata(name, {k: data.draw(_CRAFTED, label=k) for k in chosen})
        writer.finish()
    assert main(["info", str(path)]) == 0
    assert "closed     yes" in capsys.readouterr().out


def test_plot_draws_the_isolation_curve_a_summary_holds(bump_log, tmp_path):
    # (the crafted cases above only refuse curves: a check that refused every curve would pass them)
    curve = {
        "frequency_hz": [1.0, 2.0, 5.0],
        "isolation_db": [-20.0, -25.0, -31.0],
        "control_off_db": [-5.0, -8.0, -9.0],
    }
    _with_metadata(bump_log[0], tmp_path / "c.mcap", {"gyromj.summary": {"isolation_curve_db": json.dumps(curve)}})
    assert main(["plot", str(tmp_path / "c.mcap"), "--out", str(tmp_path / "figures")]) == 0
    assert (tmp_path / "figures" / "isolation.png").read_bytes().startswith(b"\x89PNG")
    text = {"frequency_hz": ["1", "2"], "isolation_db": ["-20", "-25"]}  # numbers as text: not a curve gyromj writes
    _with_metadata(bump_log[0], tmp_path / "t.mcap", {"gyromj.summary": {"isolation_curve_db": json.dumps(text)}})
    assert main(["plot", str(tmp_path / "t.mcap"), "--out", str(tmp_path / "text")]) == 0
    assert not (tmp_path / "text" / "isolation.png").exists()
