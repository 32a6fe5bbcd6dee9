"""Nothing a user has is lost: one test per way it was lost before (overwrites, --force too early, two
writers, paths from data, late failures, a full disk, a busy port, damaged inputs, unclear messages)."""

from __future__ import annotations

import json
import os
import resource
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gyromj.cli import EXIT_BAD_INPUT, EXIT_WRITE_FAILED, main
from gyromj.logread import scan

GYROMJ = str(Path(sys.executable).with_name("gyromj"))
QUICK = ["--duration", "0.05"]


def one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _start(tmp_path: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [GYROMJ, "run", "rest", "--set", "sim.ctrl_dt=0.002", *args],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # as a terminal starts it
    )


def _wait_for(path: Path, proc: subprocess.Popen, seconds: float = 0.5) -> None:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        try:
            if path.exists() and scan(path).duration_s > seconds:
                return
        except ValueError:
            pass
        time.sleep(0.2)
    raise AssertionError(f"{path} never held {seconds} s")


def test_force_replaces_only_on_success(tmp_path, capsys):
    old = tmp_path / "old.mcap"
    old.write_bytes(b"a good old log")
    # bad input with --force: refused before anything is written
    assert main(["run", "rest", *QUICK, "--out", str(old), "--force", "--set", "pedestal.mass=-1"]) == EXIT_BAD_INPUT
    assert old.read_bytes() == b"a good old log"
    capsys.readouterr()
    # interrupted with --force: the old log stays, the closed new one is kept beside it
    proc = _start(tmp_path, "--duration", "60", "--out", str(old), "--force")
    _wait_for(tmp_path / "old.mcap.partial", proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert old.read_bytes() == b"a good old log"
    kept = scan(tmp_path / "old.mcap.partial")
    assert kept.closed and json.loads(kept.metadata["gyromj.summary"]["interrupted"]) is True
    assert "log interrupted: " + str(tmp_path / "old.mcap.partial") in err
    # a complete run with --force replaces it
    (tmp_path / "old.mcap.partial").unlink()
    assert main(["run", "rest", *QUICK, "--out", str(old), "--force"]) == 0
    assert scan(old).closed


def test_an_interrupted_run_with_force_replaces_no_summary_and_no_recording(tmp_path):
    # Ctrl-C of a run with --force: the user's summary and recording stay; the interrupted run's land beside
    summary, record = tmp_path / "summary.json", tmp_path / "pedestal.npz"
    summary.write_text("the user's summary")
    record.write_bytes(b"the user's recording")
    out = tmp_path / "run.mcap"
    proc = _start(tmp_path, "--duration", "60", "--out", str(out), "--force",
                  "--summary-json", str(summary), "--record-pedestal", str(record))  # fmt: skip
    _wait_for(tmp_path / "run.mcap.partial", proc)
    proc.send_signal(signal.SIGINT)
    stdout, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert summary.read_text() == "the user's summary" and record.read_bytes() == b"the user's recording"
    kept = json.loads((tmp_path / "summary.json.partial").read_text())
    assert kept["interrupted"] is True and kept["sim_time_s"] > 0.5
    assert len(np.load(tmp_path / "pedestal.npz.partial")["t"]) > 0
    assert f"summary written to {tmp_path / 'summary.json.partial'}" in stdout  # where it is, truly
    assert f"pedestal motion recorded to {tmp_path / 'pedestal.npz.partial'}" in stdout


def test_a_recording_replaced_with_force_is_a_new_file_not_the_old_one_rewritten(tmp_path, capsys):
    record, other_name = tmp_path / "pedestal.npz", tmp_path / "same-file-other-name.npz"
    record.write_bytes(b"the user's recording")
    os.link(record, other_name)  # one file, two names: writing in place would change both
    assert main(["run", "rest", *QUICK, "--record-pedestal", str(record), "--force", "--no-log"]) == 0
    assert other_name.read_bytes() == b"the user's recording"
    assert len(np.load(record)["t"]) > 0


def test_a_folder_output_with_force_keeps_every_file_it_did_not_write(tmp_path, capsys):
    folder = tmp_path / "figures"
    folder.mkdir()
    log = folder / "run.mcap"  # the input log, lying in the output folder
    assert main(["run", "rest", *QUICK, "--out", str(log)]) == 0
    (folder / "notes.txt").write_text("the user's notes")
    capsys.readouterr()
    assert main(["plot", str(log), "--out", str(folder), "--force"]) == 0
    # and says what else the folder holds, so that an old file is not taken for a new one (silent before)
    assert "also holds 2 files this command did not write, kept as they were (notes.txt, run.mcap)" in (
        capsys.readouterr().err
    )
    assert main(["linearize", "--bode", str(folder), "--force"]) == 0
    assert (folder / "notes.txt").read_text() == "the user's notes" and scan(log).closed
    written = sorted(p for p in folder.iterdir() if p.suffix == ".png")
    assert written  # the outputs did land there
    written[0].write_bytes(b"an output of an earlier run")  # a file of an output's name: replaced
    assert main(["plot", str(log), "--out", str(folder), "--force"]) == 0
    assert written[0].read_bytes().startswith(b"\x89PNG")
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left behind
    # a folder where an output goes: refused before any file is moved, in one line; nothing changed
    before = {p.name: p.read_bytes() for p in written[1:]}
    written[0].unlink()
    written[0].mkdir()
    capsys.readouterr()
    assert main(["plot", str(log), "--out", str(folder), "--force"]) == EXIT_WRITE_FAILED
    assert "is a folder where this command writes a file" in one_line(capsys.readouterr().err)
    assert {p.name: p.read_bytes() for p in written[1:]} == before


def test_a_file_that_appears_meanwhile_is_kept_and_so_is_the_new_one_where_the_message_says(tmp_path):
    from gyromj.outputs import Appeared, replacing

    target = tmp_path / "out.txt"
    with pytest.raises(Appeared) as caught:
        with replacing(target) as temporary:
            temporary.write_text("new")
            target.write_text("appeared meanwhile")
    assert target.read_text() == "appeared meanwhile"
    kept = Path(str(caught.value).rsplit("kept as ", 1)[1])
    assert kept.read_text() == "new"


def test_two_outputs_of_one_command_may_not_share_a_path(tmp_path, capsys):
    same = tmp_path / "x.mcap"
    assert main(["run", "rest", *QUICK, "--out", str(same), "--summary-json", str(same)]) == EXIT_BAD_INPUT
    assert "give each output its own file" in one_line(capsys.readouterr().err)
    assert not same.exists()


def test_a_second_run_of_the_same_log_is_refused_while_the_first_writes(tmp_path):
    out = tmp_path / "shared.mcap"
    first = _start(tmp_path, "--duration", "60", "--out", str(out))
    try:
        _wait_for(tmp_path / "shared.mcap.partial", first)
        second = subprocess.run([GYROMJ, "run", "rest", *QUICK, "--out", str(out)], capture_output=True, text=True)
        assert second.returncode == EXIT_BAD_INPUT
        assert "another run is writing it" in one_line(second.stderr)
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=60)
    assert first.returncode == 130 and scan(out).closed  # the first run's log is whole


def test_a_killed_runs_partial_log_is_not_replaced_without_force(tmp_path, capsys):
    out = tmp_path / "k.mcap"
    proc = _start(tmp_path, "--duration", "60", "--out", str(out))
    _wait_for(tmp_path / "k.mcap.partial", proc)
    proc.kill()
    proc.communicate(timeout=30)
    left = (tmp_path / "k.mcap.partial").read_bytes()
    assert main(["run", "rest", *QUICK, "--out", str(out)]) == EXIT_BAD_INPUT
    assert "left by a run that was killed" in one_line(capsys.readouterr().err)
    assert (tmp_path / "k.mcap.partial").read_bytes() == left


def test_names_from_data_are_never_paths(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for name in ("../evil", "/tmp/evil", "a/b", ".hidden", ""):
        assert main(["run", "rest", *QUICK, "--set", f"name='{name}'"]) == EXIT_BAD_INPUT
        assert "name must be a scenario name" in one_line(capsys.readouterr().err)
    scenario = tmp_path / "s.toml"
    scenario.write_text('name = "../../escape"\nduration = 0.05\n')
    assert main(["run", str(scenario)]) == EXIT_BAD_INPUT
    assert "name must be" in one_line(capsys.readouterr().err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


@pytest.mark.skipif(not hasattr(resource, "RLIMIT_FSIZE"), reason="needs RLIMIT_FSIZE to simulate a full disk")
def test_a_full_disk_gets_one_line_and_keeps_what_was_written(tmp_path):
    summary = tmp_path / "summary.json"

    def small_disk():  # writes beyond 300 kB fail as on a full disk (EFBIG instead of ENOSPC)
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (300_000, 300_000))

    proc = subprocess.run(
        # at the control rate the 300 kB fill within a simulated second, before the first progress line
        [GYROMJ, "run", "rest", "--duration", "5", "--signal-rate", "1000", "--out", "full.mcap",
         "--summary-json", str(summary)],
        cwd=tmp_path, capture_output=True, text=True, preexec_fn=small_disk, timeout=300,
    )  # fmt: skip
    assert proc.returncode == EXIT_WRITE_FAILED
    line = one_line(proc.stderr)
    assert "could not be written" in line and "full.mcap.partial" in line
    assert not (tmp_path / "full.mcap").exists()
    assert scan(tmp_path / "full.mcap.partial").message_counts["/platform/state"] > 0  # what was written
    assert not summary.exists()


def test_a_busy_live_port_fails_before_any_log(tmp_path, capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        out = tmp_path / "live.mcap"
        assert main(["run", "rest", *QUICK, "--live", "--live-port", str(port), "--out", str(out)]) == EXIT_BAD_INPUT
        assert f"--live-port {port}" in one_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []


def test_damaged_inputs_get_one_line_naming_the_file(tmp_path, capsys):
    recording = tmp_path / "bad.npz"
    recording.write_bytes(b"PK\x03\x04 not really a zip")
    args = ["run", "pedestal-excitation", *QUICK, "--no-log", "--set", f"excitation.recording='{recording}'"]
    assert main(args) == EXIT_BAD_INPUT
    assert "bad.npz" in one_line(capsys.readouterr().err)
    nan = tmp_path / "nan.npz"
    np.savez(nan, t=np.arange(3.0), pitch_angle=np.full(3, np.nan), tilt_angle=np.zeros(3), pitch_rate=np.zeros(3),
             tilt_rate=np.zeros(3))  # fmt: skip
    assert main([*args[:-1], f"excitation.recording='{nan}'"]) == EXIT_BAD_INPUT
    assert "must be finite" in one_line(capsys.readouterr().err)
    binary = tmp_path / "latin1.toml"
    binary.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    assert main(["params", str(binary)]) == EXIT_BAD_INPUT
    line = one_line(capsys.readouterr().err)
    assert "latin1.toml" in line and "not UTF-8" in line


def test_a_damaged_payload_in_a_log_is_named(tmp_path, capsys):
    from mcap.reader import make_reader
    from mcap.writer import Writer

    log = tmp_path / "good.mcap"
    assert main(["run", "rest", *QUICK, "--out", str(log)]) == 0
    capsys.readouterr()
    damaged = tmp_path / "damaged.mcap"
    with log.open("rb") as source, damaged.open("wb") as sink:  # the same log, one payload garbled
        writer = Writer(sink)
        writer.start()
        schemas, channels, garbled = {}, {}, False
        for schema, channel, message in make_reader(source).iter_messages():
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(channel.topic, channel.message_encoding,
                                                               schemas[schema.id])  # fmt: skip
            data = message.data
            if channel.topic == "/platform/state" and not garbled:
                data, garbled = b"\xff\xff\xff\xff", True  # not a protobuf message
            writer.add_message(channels[channel.id], message.log_time, data, message.publish_time)
        writer.finish()
    assert main(["plot", str(damaged), "--out", str(tmp_path / "figs")]) == EXIT_BAD_INPUT
    line = one_line(capsys.readouterr().err)
    assert "damaged.mcap" in line and "/platform/state" in line and "cannot be decoded" in line
    assert not (tmp_path / "figs").exists()  # no half-drawn folder


def test_an_output_in_a_file_is_reported_as_such(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert main(["run", "rest", *QUICK, "--no-log", "--summary-json", str(afile / "s.json")]) == EXIT_BAD_INPUT
    assert "is a file, not a folder" in one_line(capsys.readouterr().err)
    assert afile.read_text() == "x"
    assert os.listdir(tmp_path) == ["afile"]


def test_an_option_that_came_from_a_flag_is_named_as_that_flag(capsys):
    assert main(["run", "rest", "--duration", "-1"]) == EXIT_BAD_INPUT
    assert one_line(capsys.readouterr().err).startswith("gyromj run: --duration -1: duration must be")
    assert main(["params", "release", "--set", 'platform.inertia=["a", 2, 3]']) == EXIT_BAD_INPUT
    assert "--set platform.inertia=" in one_line(capsys.readouterr().err)  # an item of the list


def test_a_failed_control_off_companion_is_null_with_its_reason():
    import gyromj
    from gyromj.statistics import StabilisationFigures
    from gyromj.study import CONTROL_OFF, merge
    from gyromj.summary import RunSummary

    s = gyromj.load_scenario("battlefield")
    stabilisation = StabilisationFigures(1e-4, 2e-4, 0.01, {"1": -30.0}, 9, (1.0,), (-30.0,))
    primary = RunSummary("battlefield", 0, 1.0, 1.0, 1.0, 10, False, parts=(stabilisation,))
    merged = merge(s, primary, {CONTROL_OFF: (None, "PhysicsError: boom", None)}).to_dict()
    assert merged["isolation_db_control_off"] is None and merged["platform_rms_error_rad_control_off"] is None
    assert "boom" in merged["unmeasured"]["platform_rms_error_rad_control_off"]


def test_plot_never_replaces_its_input_log_even_with_force(tmp_path, capsys):
    # a log named like one of plot's figures, in the output folder: --force replaced the input with a PNG
    folder = tmp_path / "figures"
    folder.mkdir()
    log = folder / "platform.png"
    assert main(["run", "rest", *QUICK, "--out", str(tmp_path / "run.mcap")]) == 0
    (tmp_path / "run.mcap").rename(log)
    before = log.read_bytes()
    capsys.readouterr()
    assert main(["plot", str(log), "--out", str(folder), "--force"]) == EXIT_WRITE_FAILED
    assert "is this command's input, which it does not replace" in one_line(capsys.readouterr().err)
    assert log.read_bytes() == before and scan(log).closed


@pytest.mark.parametrize("flag,name", [("--summary-json", "s.json"), ("--out", "r.mcap")])
def test_a_dangling_link_at_an_output_is_refused_before_the_run(tmp_path, capsys, flag, name):
    # the link was there before the run, yet the run ended "appeared while this command ran" (exit 2
    # after the whole simulation); refused at once now, and --force replaces the link, not what it names
    link = tmp_path / name
    link.symlink_to(tmp_path / "nowhere" / name)
    argv = ["run", "rest", *QUICK, flag, str(link)] + (["--no-log"] if flag != "--out" else [])
    assert main(argv) == EXIT_BAD_INPUT
    assert "which does not exist; pass --force to replace the link itself" in one_line(capsys.readouterr().err)
    assert link.is_symlink()
    assert main([*argv, "--force"]) == 0
    assert not link.is_symlink() and link.is_file() and not (tmp_path / "nowhere").exists()
