"""Every writing command against what may lie at its output: an existing file, --force, a hard link, a
symbolic link, a full disk (ENOSPC) and a failing one (EIO) injected where the output is flushed, and a
read-only folder. The rule (gyromj.outputs): nothing is replaced without --force, and with it only by a
complete output; a failed command leaves what was there as it was, and no temporary file behind.
"""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gyromj.cli import EXIT_BAD_INPUT, EXIT_WRITE_FAILED, main

QUICK = ["--duration", "0.05"]
OLD = b"the user's own file, not an output of this command"


@pytest.fixture(scope="module")
def input_log(tmp_path_factory) -> Path:
    """A run's log, the input of plot (made once for the module)."""
    log = tmp_path_factory.mktemp("input") / "input.mcap"
    assert main(["run", "rest", *QUICK, "--out", str(log)]) == 0
    return log


# command name -> (argv for an output at TARGET, the output's name, whether it is a folder)
COMMANDS = {
    "run --out": (lambda t, log: ["run", "rest", *QUICK, "--out", t], "out.mcap", False),
    "run --summary-json": (lambda t, log: ["run", "rest", *QUICK, "--no-log", "--summary-json", t], "s.json", False),
    "run --record-pedestal": (lambda t, log: ["run", "rest", *QUICK, "--no-log", "--record-pedestal", t], "p.npz",
                              False),
    "export-mjcf": (lambda t, log: ["export-mjcf", "rest", t], "scene.xml", False),
    "linearize --out": (lambda t, log: ["linearize", "rest", "--out", t], "model.npz", False),
    "linearize --bode": (lambda t, log: ["linearize", "rest", "--bode", t], "bode", True),
    "plot": (lambda t, log: ["plot", str(log), "--out", t], "figures", True),
}  # fmt: skip


def _valid(path: Path) -> bool:
    """Whether the output at path is a complete one of its kind (not the old content)."""
    if path.is_dir():
        return any(p.suffix == ".png" and p.read_bytes().startswith(b"\x89PNG") for p in path.iterdir())
    data = path.read_bytes()
    if path.suffix == ".mcap":
        return data.startswith(b"\x89MCAP0\r\n") and data.endswith(b"\x89MCAP0\r\n")
    if path.suffix == ".npz":
        with np.load(path) as arrays:
            return len(arrays.files) > 0
    return data != OLD and len(data) > 0


def _existing(target: Path, folder: bool) -> Path:
    """What lies at the target before the command: the user's file (in the folder, for a folder output)."""
    if folder:
        target.mkdir()
        (target / "notes.txt").write_bytes(OLD)
        return target / "notes.txt"
    target.write_bytes(OLD)
    return target


def _temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob("*") if p.name.startswith(".") or p.name.endswith(".tmp"))


@pytest.fixture
def place(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    monkeypatch.chdir(tmp_path)
    return out


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_an_existing_output_is_refused_without_force_and_replaced_with_it(place, input_log, command, capsys):
    make, name, folder = COMMANDS[command]
    target = place / name
    user = _existing(target, folder)
    argv = make(str(target), input_log)
    assert main(argv) == EXIT_BAD_INPUT
    assert user.read_bytes() == OLD
    assert main([*argv, "--force"]) == 0, capsys.readouterr().err
    assert _valid(target)
    if folder:  # a folder output moves its files in: the user's file is left as it was
        assert user.read_bytes() == OLD
    assert _temporaries(place) == []


@pytest.mark.parametrize("command", sorted(c for c in COMMANDS if not COMMANDS[c][2]))
def test_force_replaces_a_hard_link_or_a_symbolic_link_not_the_file_they_name(place, input_log, command):
    make, name, _ = COMMANDS[command]
    elsewhere = place.parent / "elsewhere"
    elsewhere.write_bytes(OLD)
    log = input_log
    for kind in ("hard", "symbolic"):
        target = place / f"{kind}-{name}"
        (os.link if kind == "hard" else os.symlink)(elsewhere, target)
        assert main([*make(str(target), log), "--force"]) == 0
        assert elsewhere.read_bytes() == OLD, kind  # the other name, or the link's file, keeps its content
        assert not target.is_symlink() and _valid(target), kind


@pytest.mark.slow  # 14 commands run in full (about 30 s): CI's second step runs them
@pytest.mark.parametrize("failure", [errno.ENOSPC, errno.EIO])
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_disk_that_fails_as_the_output_is_flushed_loses_nothing(
    place, input_log, command, failure, monkeypatch, capsys
):
    # fsync is where a full or failing disk shows (the data was buffered): the command exits 4 in one
    # line, the existing output (replaced only with --force) is as it was, and no temporary is left
    make, name, folder = COMMANDS[command]
    target = place / name
    user = _existing(target, folder)
    argv = [*make(str(target), input_log), "--force"]
    before = {p.name: p.read_bytes() for p in place.rglob("*") if p.is_file()}

    def failing(fd):
        raise OSError(failure, os.strerror(failure))

    monkeypatch.setattr(os, "fsync", failing)
    capsys.readouterr()
    status = main(argv)
    err = capsys.readouterr().err
    assert status == EXIT_WRITE_FAILED, err
    assert os.strerror(failure) in err and "Traceback" not in err
    assert [line for line in err.splitlines() if line.startswith("gyromj ")] == [err.splitlines()[-1]]
    assert user.read_bytes() == OLD
    after = {p.name: p.read_bytes() for p in place.rglob("*") if p.is_file() and not p.name.endswith(".partial")}
    assert {k: v for k, v in after.items() if k in before} == before  # nothing that was there changed
    # a folder's new files that could not be moved in are kept, in the temporary folder the message names
    assert all(name in err for name in _temporaries(place)), err


# root writes into a read-only folder (CAP_DAC_OVERRIDE): its command runs without that capability
AS_A_USER = ["setpriv", "--bounding-set=-dac_override,-dac_read_search"] if os.geteuid() == 0 else []


@pytest.mark.skipif(AS_A_USER and not shutil.which("setpriv"), reason="root, and no setpriv to drop its capability")
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_read_only_folder_is_refused_before_any_work(place, input_log, command):
    make, name, _ = COMMANDS[command]
    log = input_log
    place.chmod(0o555)
    try:
        done = subprocess.run([*AS_A_USER, sys.executable, "-m", "gyromj", *make(str(place / name), log)],
                              capture_output=True, text=True, timeout=300)  # fmt: skip
        assert done.returncode == EXIT_BAD_INPUT, done.stderr
        assert "is not writable" in done.stderr and "Traceback" not in done.stderr
        assert list(place.iterdir()) == []
    finally:
        place.chmod(0o755)


def _terminal_like() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)  # as a terminal starts a command (a background job ignores it)
    os.setpgrp()


@pytest.mark.slow  # four runs interrupted (about 20 s): CI's second step runs them
@pytest.mark.parametrize("after_s", [0.3, 1.0, 2.0, 3.5])
def test_ctrl_c_at_any_moment_with_force_replaces_nothing_unless_the_run_completed(place, after_s):
    # at start-up, mid-run or as it ends: an interrupted run's outputs land as FILE.partial beside the
    # user's files, which stay as they were; a run that completed first replaced them (it was asked to)
    import signal
    import time

    outputs = {name: place / name for name in ("r.mcap", "s.json", "p.npz")}
    for path in outputs.values():
        path.write_bytes(OLD)
    argv = [sys.executable, "-m", "gyromj", "run", "rest", "--duration", "1.5", "--force", "--out",
            str(outputs["r.mcap"]), "--summary-json", str(outputs["s.json"]), "--record-pedestal",
            str(outputs["p.npz"])]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=place,
                            preexec_fn=_terminal_like)  # fmt: skip
    time.sleep(after_s)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    # (-2: the signal came while Python itself started, before any of gyromj ran: README, "What an
    # interruption or a kill loses")
    assert proc.returncode in (0, 130, -2), err
    assert "Traceback" not in err
    completed = proc.returncode == 0 or "after the run completed; its outputs are complete" in err
    for path in outputs.values():
        if completed:  # (a signal as the run ended interrupts no part of it)
            assert _valid(path), (path, err)
        else:
            assert path.read_bytes() == OLD, (path, err)
    assert _temporaries(place) == []
