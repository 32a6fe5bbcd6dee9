"""Generated bad input for every field of the parameter set and bad options of every subcommand: one line
on stderr, the right exit status, no traceback, and every file already at an output path unchanged.

A few examples per test in the default run (each is a command line run in-process); ``pytest -m slow``
runs many more.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
import shlex
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import gyromj
from gyromj.cli import EXIT_BAD_INPUT, main
from gyromj.scenario import field_info

FIELDS = sorted(gyromj.load_scenario("battlefield").flat().items())
QUICK = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
MANY = settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def call(argv: list[str]) -> tuple[int, str, str]:
    """Run the command line in-process: (exit status, stdout, stderr); a traceback fails the test."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(argv)
        except SystemExit as exc:  # argparse's own exits (--help, bad options)
            status = exc.code if isinstance(exc.code, int) else 1
    return status, out.getvalue(), err.getvalue()


def assert_one_line_error(status: int, err: str, expected: int = EXIT_BAD_INPUT) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert status == expected, err
    assert len(lines) == 1, err  # one line: the field or file, the rule and the value
    assert "Traceback" not in err


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if isinstance(value, str):
        return repr(value).replace("'", '"')
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)


def bad_value(current) -> st.SearchStrategy:
    """Values of the wrong kind for a field that holds ``current``: always refused."""
    wrong_type = st.sampled_from(["[1, 2]", "{a = 1}", '"text"']) if not isinstance(current, str) else st.nothing()
    if isinstance(current, bool):
        return st.one_of(wrong_type, st.sampled_from(["1", "0.5", '"yes"']))
    if isinstance(current, (int, float)):
        non_finite = st.sampled_from(["nan", "inf", "-inf"])
        return st.one_of(wrong_type, non_finite, st.just("true"))
    if isinstance(current, list):
        wrong = st.sampled_from(['"text"', "{a = 1}", "3", "[]", "[nan, 1, 2]", _toml([*current, *current, 1.0])])
        return wrong
    return st.sampled_from(["1", "[1]", "2.5", "true"])  # a text field (some are free text: only types are wrong)


@st.composite
def field_and_bad_value(draw):
    key, current = draw(st.sampled_from(FIELDS))
    return key, draw(bad_value(current))


@st.composite
def field_and_any_value(draw):
    """A field and a value of its kind but anywhere in its range: valid or refused, never a crash."""
    key, current = draw(st.sampled_from(FIELDS))
    if isinstance(current, bool):
        value = draw(st.booleans())
    elif isinstance(current, int):
        value = draw(st.integers(min_value=-(10**12), max_value=10**12))
    elif isinstance(current, float):
        value = draw(st.floats(allow_nan=False, allow_infinity=False, width=64))
    elif isinstance(current, list):
        value = draw(
            st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=len(current), max_size=len(current))
        )
    else:
        value = draw(st.text(max_size=12))
    return key, _toml(value)


def _refused(key: str, value: str) -> None:
    status, _, err = call(["params", "battlefield", "--set", f"{key}={value}"])
    assert_one_line_error(status, err)
    assert f"--set {key}=" in err or key in err  # names the field


@QUICK
@given(field_and_bad_value())
def test_a_bad_value_of_any_field_is_refused_in_one_line(case):
    _refused(*case)


@QUICK
@given(field_and_any_value())
def test_any_value_of_any_field_is_taken_or_refused_in_one_line(case):
    key, value = case
    status, out, err = call(["params", "battlefield", "--set", f"{key}={value}"])
    if status == 0:
        assert key in out and not err
    else:
        assert_one_line_error(status, err)


@pytest.mark.slow
@MANY
@given(field_and_bad_value())
def test_many_bad_values(case):
    _refused(*case)


# Options of every subcommand, each with values that cannot be right.
BAD_OPTIONS = {
    "run": ["--duration x", "--duration nan", "--duration inf", "--duration -1", "--seed -3", "--seed 1.5",
            "--signal-rate 0", "--signal-rate nan", "--tf-rate 7", "--tf-rate inf", "--live-port 70000",
            "--live-port -1", "--live --live-port 80", "--no-log --out x.mcap", "--set nokey", "--set a.b.c=1",
            "--set pedestal=1", "nosuchscenario", "--out /no/such/folder/x.mcap", "--record-pedestal x.txt",
            "--set sim.timestep=1e-15", "--out x.txt", "--out /proc/x.mcap", "--summary-json ''",
            "--out a.mcap --companion-logs --summary-json a.control-off.mcap", "--no-log --companion-logs",
            "--out . --force"],
    "params": ["nosuch.toml", "--set duration=", "--set =3"],
    "linearize": ["--out x.csv", "--out /no/such/x.npz", "release --bode /no/such/dir"],
    "tune": ["release --evaluations 0", "release --seeds a,b", "release --workers 0", "release --duration 0", "rest",
             "release --out x.txt", ""],
    "sweep": ["--out s", "--grid x --out s", "--grid vehicle.speed= --out s",
              "--seeds 0 --grid vehicle.speed=1 --out s", "--grid vehicle.speed=1 --grid vehicle.speed=2 --out s",
              "--grid vehicle.speed=1 --workers 0 --out s", "--grid vehicle.speed=1,2 --seeds 1000000 --out s"],
    "compare": ["--out c --amplitudes 0", "--out c --amplitudes x", "--out c --amplitudes nan",
                "--out c --amplitudes 9", "--out c --summary-json c"],
    "paper-model": ["--set platform.imbalance=-1", "--summary-json /no/such/x.json"],
    "bench": ["--nope", "nosuchscenario", "--json /no/such/x.json", "--repeats 0", "--duration 0", "--user-run -1"],
    "reproduce": ["--workers 0 --out r", "--out /no/such/r"],
    "accuracy": ["--ladder x", "--ladder 3e-4", "--ladder 0,1e-4", "--ladder 2.5e-4,,5e-4", "--ladder 2.5e-4,2.5e-4",
                 "--ladder 1e-9", "--workers 0", "--out /no/such/a", "--out . --force", "--out .. --force", "--nope"],
    "calibrate": ["nosuchscenario", "--set road.profile='flat'", "--set vehicle.speed=0", "--set vehicle.speed=1e6",
                  "--figure x.txt",
                  "--summary-json /no/such/x.json", "--figure a.png --summary-json a.png", "--set nokey",
                  "--fit", "--out x.toml", "--fit --out x.txt", "--fit --out x.toml --popsize 1",
                  "--fit --out x.toml --workers 0", "--fit --out /no/such/x.toml"],
    "info": ["missing.mcap", "notes.txt", "."],
    "plot": ["missing.mcap --out p", "notes.txt --out p"],
    "scenarios": ["extra"],
}  # fmt: skip


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notes.txt").write_text("not a log\n")
    return tmp_path


@pytest.mark.parametrize("command,options", [(c, o) for c, opts in BAD_OPTIONS.items() for o in opts])
def test_bad_options_of_every_subcommand_get_one_line(workdir, command, options):
    status, _, err = call([command, *shlex.split(options)])
    assert_one_line_error(status, err)
    assert err.startswith(f"gyromj {command}: "), err  # the line says which command refused


# Every output path of a command, filled with a file (or folder) of the user's beforehand.
OUTPUTS = {
    "run rest --duration 0.05 --out OUT.mcap --summary-json OUT.json --record-pedestal OUT.npz":
        ["OUT.mcap", "OUT.json", "OUT.npz"],
    "linearize rest --out OUT.npz": ["OUT.npz"],
    "paper-model release --summary-json OUT.json": ["OUT.json"],
    "tune release --duration 0.01 --evaluations 1 --out OUT.toml": ["OUT.toml"],
    "compare release --duration 0.01 --out OUTDIR": ["OUTDIR/"],
    "plot LOG --out OUTDIR": ["OUTDIR/"],
    "sweep rest --grid vehicle.speed=1 --duration 0.01 --out OUTDIR": ["OUTDIR/"],
    "reproduce --quick --out OUTDIR": ["OUTDIR/"],
    "calibrate --summary-json OUT.json --figure OUT.png": ["OUT.json", "OUT.png"],
    "calibrate --fit --out OUT.toml --generations 1 --popsize 2": ["OUT.toml"],
    "accuracy --ladder 5e-4 --out OUTDIR": ["OUTDIR/"],
}  # fmt: skip


def _fill(path: Path, rng_bytes: bytes) -> dict[Path, bytes]:
    if str(path).endswith("/") or path.suffix == "":
        path.mkdir()
        (path / "mine.txt").write_bytes(rng_bytes)
        return {path / "mine.txt": rng_bytes}
    path.write_bytes(rng_bytes)
    return {path: rng_bytes}


@QUICK
@given(
    command=st.sampled_from(sorted(OUTPUTS)),
    content=st.binary(min_size=0, max_size=64),
    bad=st.sampled_from(["", "--set duration=nan", "--set pedestal.mass=-1", "--set nokey=1"]),
)
def test_files_at_output_paths_are_never_touched_without_force(workdir, command, content, bad):
    for leftover in workdir.iterdir():  # hypothesis reuses the folder between examples
        if leftover.name != "notes.txt":
            os.system(f"rm -rf '{leftover}'")
    argv = command.replace("LOG", "notes.txt").split() + bad.split()
    before: dict[Path, bytes] = {}
    for name in OUTPUTS[command]:
        before.update(_fill(workdir / name.rstrip("/"), content))
    status, _, err = call(argv)
    assert status == EXIT_BAD_INPUT, err  # refused: an output exists (or the input is bad), before any work
    assert "Traceback" not in err and len([x for x in err.splitlines() if x.strip()]) == 1, err
    for path, data in before.items():
        assert path.read_bytes() == data
    assert not list(workdir.glob("*.partial")) and not list(workdir.glob(".*.tmp"))


def test_field_info_knows_aliases():
    assert field_info("road.class").json_schema_extra["unit"] == "-"


DEEP = "[" * 5000 + "]" * 5000  # deeper than Python's recursion limit (1000): tomllib recursed into it


@pytest.mark.parametrize("where", ["scenario file", "--set", "control.weights file", "dotted key"])
def test_input_nested_beyond_the_recursion_limit_is_refused_in_one_line(workdir, where):
    # a RecursionError's traceback before; now one line naming the file or the option
    argv = ["run", "bump", "--no-log", "--duration", "0.01"]
    if where == "scenario file":
        Path("deep.toml").write_text(f'name = "deep"\n[sim]\nx = {DEEP}\n')
        argv[1], named = "deep.toml", "scenario file 'deep.toml'"
    elif where == "--set":
        argv += ["--set", f"sim.x={DEEP}"]
        named = "--set sim.x"
    elif where == "control.weights file":
        Path("w.toml").write_text(f"q = {DEEP}\nr = [1]\n")
        argv += ["--set", f"control.weights={Path('w.toml').resolve()}"]
        named = "control.weights file"
    else:
        argv += ["--set", ".".join(["a"] * 3000) + "=1"]
        named = "characters): unknown key 'a'"  # the key, cut to a readable length
    status, _, err = call(argv)
    assert_one_line_error(status, err)
    assert named in err and len(err) < 400, err


def test_a_fault_of_gyromj_itself_is_one_line_naming_it(monkeypatch):
    # an exception no input explains is reported on one line with where it came from (exit 1), and
    # GYROMJ_TRACEBACK=1 gives the traceback to whoever debugs it
    from gyromj.cli import inspection

    def broken(args):
        return {}["missing"]

    monkeypatch.setattr(inspection, "cmd_scenarios", broken)
    monkeypatch.delenv("GYROMJ_TRACEBACK", raising=False)
    status, _, err = call(["scenarios"])
    assert_one_line_error(status, err, expected=1)
    assert "internal error" in err and "KeyError at test_fuzz.py" in err
    monkeypatch.setenv("GYROMJ_TRACEBACK", "1")
    with pytest.raises(KeyError):
        main(["scenarios"])


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs Linux's /dev/full (every write: ENOSPC)")
@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["bench", "--help"]])
def test_help_into_a_full_standard_output_is_exit_4_not_success(workdir, argv):
    # argparse dropped the write error: exit 0 with nothing written, before
    import subprocess
    import sys

    with open("/dev/full", "w") as full:
        done = subprocess.run([sys.executable, "-m", "gyromj", *argv], stdout=full, stderr=subprocess.PIPE,
                              text=True, timeout=120)  # fmt: skip
    who = "gyromj" if argv[0].startswith("-") else f"gyromj {argv[0]}"
    assert (done.returncode, done.stderr) == (
        4,
        f"{who}: standard output cannot be written (No space left on device)\n",
    )


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs Linux's /dev/full (every write: ENOSPC)")
def test_a_full_standard_error_keeps_the_exit_status(workdir):
    # the error line itself could not be written: OSError, exit 1, before; the status says it now
    import subprocess
    import sys

    with open("/dev/full", "w") as full:
        done = subprocess.run([sys.executable, "-m", "gyromj", "run", "nope"], stderr=full, timeout=120)
    assert done.returncode == EXIT_BAD_INPUT


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs Linux's /dev/full (every write: ENOSPC)")
@pytest.mark.parametrize("argv", [["scenarios"], ["params"], ["run", "bump", "--duration", "0.01", "--no-log"]])
def test_a_full_standard_output_is_one_line_and_exit_4(workdir, argv):
    # print() into a full disk raised OSError's traceback before, or Python's "Exception ignored" at exit
    import subprocess
    import sys

    with open("/dev/full", "w") as full:
        done = subprocess.run([sys.executable, "-m", "gyromj", *argv], stdout=full, stderr=subprocess.PIPE,
                              text=True, timeout=300)  # fmt: skip
    lines = [line for line in done.stderr.splitlines() if line.strip() and "compiling" not in line]
    assert done.returncode == 4, done.stderr
    assert lines == [f"gyromj {argv[0]}: standard output cannot be written (No space left on device)"], done.stderr


def test_a_fifo_is_named_for_what_it_is_as_input_and_refused_as_output(workdir):
    # a FIFO was "does not exist" as a scenario and, as an output with --force, would have been replaced
    os.mkfifo("pipe.toml")
    status, _, err = call(["run", "pipe.toml", "--no-log"])
    assert_one_line_error(status, err)
    assert "is not a regular file (a FIFO, socket or device)" in err
    os.mkfifo("pipe.json")
    status, _, err = call(["run", "bump", "--no-log", "--duration", "0.01", "--summary-json", "pipe.json", "--force"])
    assert_one_line_error(status, err)
    assert "--summary-json pipe.json: is not a regular file" in err
    assert Path("pipe.json").exists() and not Path("pipe.json").is_file()  # the FIFO is left as it was


def test_a_name_too_long_for_the_file_system_is_refused_before_the_run(workdir):
    # a 250-byte name fits the file system but not its temporary name: "File name too long" after the
    # run before; now refused at once, naming the limit
    longest = os.pathconf(".", "PC_NAME_MAX")
    name = "s" * (longest - 5) + ".json"
    status, _, err = call(["run", "bump", "--no-log", "--duration", "0.01", "--summary-json", name])
    assert_one_line_error(status, err)
    assert f"takes names of at most {longest}" in err and len(err) < 400
    assert os.listdir(".") == ["notes.txt"]  # nothing written


@pytest.mark.parametrize("bad", ["gyro1.spin_rate=1e12", "weights"])
def test_a_model_no_lqr_can_be_designed_on_is_refused_naming_why(workdir, bad):
    # numpy's "array must not contain infs or NaNs" or control's "Failed to find a finite solution." with
    # scipy's RuntimeWarnings and MuJoCo's raw WARNING lines (and its MUJOCO_LOG.TXT in the folder) before
    import subprocess
    import sys

    if bad == "weights":
        Path("w.toml").write_text(f"q = [{', '.join(['1e308'] * 14)}]\nr = [{', '.join(['1.0'] * 7)}]\n")
        bad = f"control.weights={Path('w.toml').resolve()}"
    done = subprocess.run([sys.executable, "-m", "gyromj", "run", "bump", "--duration", "0.01", "--no-log",
                           "--set", bad], capture_output=True, text=True, timeout=300)  # fmt: skip
    lines = [line for line in done.stderr.splitlines() if line.strip() and "compiling" not in line]
    assert done.returncode == EXIT_BAD_INPUT, done.stderr
    assert "LQR has no solution for this scenario's model and weights" in lines[-1], done.stderr
    assert all(line.startswith(("  MuJoCo warned: ", "gyromj run: ")) for line in lines), done.stderr
    assert sorted(os.listdir(".")) == sorted(["notes.txt", *(["w.toml"] if "weights" in bad else [])])


@pytest.mark.parametrize("what", ["file", "dangling link"])
def test_a_runs_that_is_not_a_folder_is_refused_naming_it(workdir, what):
    # "runs: File exists", exit 4, before: the default log folder named as what it is, exit 2
    if what == "file":
        Path("runs").write_text("the user's file")
    else:
        Path("runs").symlink_to("/no/such/folder")
    status, _, err = call(["run", "bump", "--duration", "0.01"])
    assert_one_line_error(status, err)
    assert "runs: is not a folder, and a run's log goes into the folder 'runs' unless --out names a file" in err


def test_seeds_out_of_the_generators_range_are_refused(workdir):
    # tune took --seeds -1 and calibrate --seed 1e23 (refused by numpy after the search started, unnamed)
    for argv, named in ((["tune", "bump", "--seeds", "-1"], "--seeds"),
                        (["calibrate", "--fit", "--out", "c.toml", "--seed", str(2**70)], "--seed"),
                        (["run", "bump", "--seed", str(2**32)], "seed"),
                        # the companions' seeds too (their runs failed and the command exited 0), and tune's
                        # held-out seed, the one after its last
                        (["run", "launcher-vibration", "--seed", str(2**32 - 1)], "seed + study.seeds - 1"),
                        (["tune", "bump", "--seeds", str(2**32 - 1)], "--seeds")):  # fmt: skip
        status, _, err = call(argv)
        assert_one_line_error(status, err)
        assert named in err


def test_a_scenario_name_too_long_for_a_file_is_bad_input(workdir):
    status, _, err = call(["run", "a" * 300, "--no-log"])  # "File name too long", exit 4, before
    assert_one_line_error(status, err)
    assert "cannot be looked up as a file (File name too long)" in err


# ---------------------------------------------------------------------------------------------------
# Hunting: random command lines and random values run for real (issue 27), not only validated

RUNS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
MANY_RUNS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
# What a command may end with on any input: done, bad input, diverged, or a file it could not write
ALLOWED = {0, EXIT_BAD_INPUT, 3, 4}


def assert_no_fault(status: int, err: str) -> None:
    assert status in ALLOWED, err  # 1 is a fault of gyromj itself
    assert "Traceback" not in err and "internal error" not in err, err
    assert not re.search(r"\.py:\d+: \w*Warning", err), err  # a warning as one line, not Python's raw two
    if status != 0:
        assert len([line for line in err.splitlines() if line.startswith("gyromj")]) == 1, err


def _run_with(key: str, value: str) -> None:
    # the shortest run that builds the scene, designs the controller and steps: the value meets all of it
    status, _, err = call(["run", "bump", "--no-log", "--set", f"{key}={value}", "--duration", "0.002"])
    assert_no_fault(status, err)


@RUNS
@given(field_and_any_value())
def test_any_value_of_any_field_runs_or_is_refused_in_one_line(workdir, case):
    _run_with(*case)


@pytest.mark.slow
@MANY_RUNS
@given(field_and_any_value())
def test_many_values_run_or_are_refused_in_one_line(workdir, case):
    _run_with(*case)


def _options(command: str) -> list[tuple[str, bool]]:
    """A subcommand's options as (flag, takes a value), from the parser itself."""
    import argparse

    from gyromj.cli import make_parser

    parser = make_parser().subcommands[command]
    if command == "calibrate":  # a study with its own arguments; its --fit search would run for minutes
        from gyromj.calibrate import add_arguments

        parser = argparse.ArgumentParser(add_help=False)
        add_arguments(parser)
    return [(a.option_strings[-1], a.nargs != 0) for a in parser._actions if a.option_strings and "-h" not in
            a.option_strings and "--fit" not in a.option_strings]  # fmt: skip


HUNTED = ["run", "params", "linearize", "export-mjcf", "info", "plot", "paper-model", "scenarios", "calibrate"]
NASTY = st.one_of(
    st.text(max_size=16),
    st.sampled_from(["", "-1", "0", "1e400", "nan", "-inf", "bump", "rest", "notes.txt", "/dev/full", "/dev/null",
                     "x.mcap", "out", "out.npz", "out.xml", "a=b", "platform.mass=3", "control.mode=both", ".",
                     "..", "/", "s" * 300, "9" * 30]),
    st.integers(min_value=-(10**6), max_value=10**6).map(str),
    st.floats().map(repr),
)  # fmt: skip


@st.composite
def command_line(draw):
    command = draw(st.sampled_from(HUNTED))
    argv = [command]
    if draw(st.booleans()):
        argv.append(draw(NASTY))  # a positional: a scenario, a log, an output
    for flag, takes in draw(st.lists(st.sampled_from(_options(command) or [("--force", False)]), max_size=4)):
        argv += [flag, draw(NASTY)] if takes else [flag]
    if command == "run":
        argv += ["--duration", "0.002", "--rate", "0"]  # (argparse's last wins: every run stays short)
    return argv


@RUNS
@given(command_line())
def test_any_command_line_is_done_or_refused_in_one_line(workdir, argv):
    # each example in a folder of its own, with the user's file: an earlier example's output is not this one's
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        os.chdir(folder)
        Path("notes.txt").write_text("not a log\n")
        status, _, err = call(argv)
        assert_no_fault(status, err)
        assert Path("notes.txt").read_text() == "not a log\n" or "--force" in argv
        os.chdir(workdir)
