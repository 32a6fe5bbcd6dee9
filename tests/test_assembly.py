"""The run assembly: the same figures as before the redesign, the library's study equal to the command
line's, module boundaries, and supervised child processes (SIGKILL, SIGINT mid-run and at start-up)."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import NamedTuple

import pytest

import gyromj
from gyromj.cli import main
from gyromj.logread import scan

REPO = Path(__file__).resolve().parents[1]
BEFORE = Path(__file__).parent / "data" / "summaries-before-assembly"
# Recorded again after issue 17 fixed two things the controller was given (the README there): the base's
# angular acceleration in the base's axes, and the platform's rates as its angles' derivatives. These are
# the figures of a controlled run that the fixes moved; every other figure is still the first recording's.
AFTER_FIXES = Path(__file__).parent / "data" / "summaries-after-frame-fix"
MOVED_BY_FIXES = {
    "isolation_curve_db", "isolation_db", "max_abs_torque_nm", "peak_angle_rad", "peak_torque_nm",
    "pedestal_rms_angle_rad", "platform_itae_rad_s2", "platform_peak_error_rad", "platform_rms_error_rad",
    "tracking_error_rel",
}  # fmt: skip
# Issue 27 measured the platform's peak angles from level, not from the gimbals' null (the static pose's
# gimbal angles had read as a peak): recorded after it, this key is taken from there
AFTER_PEAKS = Path(__file__).parent / "data" / "summaries-after-peaks-from-level"
MOVED_BY_PEAKS = {"peak_angle_rad"}
GYROMJ = str(Path(sys.executable).with_name("gyromj"))
# Wall-clock figures differ from run to run; everything else is deterministic for a scenario and seed.
WALL_CLOCK = {"wall_time_s", "realtime_factor"}
# Keys the typed summary added (docs/summary.md): the log's state and the unmeasured figures' reasons;
# then the realisable loop's (where the state came from, its error, the rotors' drift).
ADDED = {"unmeasured", "log_state", "state", "state_source", "estimation_rms_error_rad", "gyro_drift_rad_per_min"}

# The launcher they were recorded with, before issue 15's calibration moved it (docs/design.md, "The
# launcher-vibration study and its calibration"): its masses, inertias, mounts and the vehicle's suspension,
# the first estimates the calibration starts from, kept as a scenario in docs/calibration/.
FIRST_ESTIMATES = tomllib.loads(
    (REPO / "docs" / "calibration" / "launcher-vibration-first-estimates.toml").read_text(encoding="utf-8")
)
RECORDED_LAUNCHER = [
    f"{table}.{key}={value!r}"
    for table in ("pedestal", "turret", "vehicle")
    for key, value in FIRST_ESTIMATES[table].items()
    if key != "speed"  # the scenario's, not the launcher's
]
# At the timestep and on the launcher they were recorded with (1e-4 s, the default then): the run's code
# may change only what round-off would, and these show it changed nothing at all.
RECORDED_AT = ["--set", "sim.timestep=1e-4", *(arg for item in RECORDED_LAUNCHER for arg in ("--set", item))]
RUNS = {
    "release": ["release", *RECORDED_AT],
    "conical-scan": ["conical-scan", *RECORDED_AT],
    "battlefield-5s": ["battlefield", "--duration", "5", *RECORDED_AT],
}


class Tol(NamedTuple):
    """How far a float may be from its golden: |got - golden| <= abs + rel * |golden|."""

    rel: float = 0.0
    abs: float = 0.0


# Each float of a golden within its tolerance, not to the bit: a run's floats differ in their last bits from
# one CPU to another (FMA, SIMD widths, OpenBLAS's kernel per CPU, MuJoCo's own code paths) and the
# differences grow along a trajectory. Set from the spread measured (docs/goldens.md: AMD EPYC against the
# Intel recording, and on it across OpenBLAS's kernels, numpy's SIMD levels and numba's target CPU), the
# largest of the three runs in brackets, with a margin of 10-100x; a 1 % change of a physical parameter
# moves each group by far more (docs/goldens.md, "What a change of the physics moves").
TOLERANCES: dict[str, Tol] = {
    # The closed loop's spectral radius from the discrete Riccati equation (LAPACK through OpenBLAS): the
    # battlefield's, at the launcher's equilibrium that the scene solves for, differs most [2.4e-10].
    "lqr_spectral_radius": Tol(rel=1e-8),
    # The controlled platform's error figures: the whole run's motion feeds each, and round-off in the
    # loop's every period stays at round-off's order times the loop's gain [2.7e-8 relative].
    "platform_rms_error_rad": Tol(rel=1e-6),
    "platform_peak_error_rad": Tol(rel=1e-6),
    "platform_itae_rad_s2": Tol(rel=1e-6),
    "tracking_error_rel": Tol(rel=1e-6),
    # The controlled platform's isolation in dB (an absolute dB is a relative amplitude: 1e-4 dB is
    # 1.2e-5) [1.7e-6 dB on the curve, 9.3e-7 dB at the named frequencies].
    "isolation_db": Tol(abs=1e-4),
    "isolation_curve_db.isolation_db": Tol(abs=1e-4),
    # The motors' and torquers' peaks: one sample's value, the largest of a signal the LQR's gains
    # multiply [5.6e-7].
    "max_abs_torque_nm": Tol(rel=1e-5),
    "peak_torque_nm": Tol(rel=1e-5),
    # The bodies' peak angles: the platform's, pedestal's, turret's and vehicle's [2.6e-8]; ...
    "peak_angle_rad": Tol(rel=1e-6),
    # ... the gyros' gimbal angles, 0.3-7 mrad peaks of the precession that the loop's residual drives,
    # differ most of the controlled figures [1.3e-6].
    **{f"peak_angle_rad.{gyro}_{frame}": Tol(rel=3e-5) for gyro in ("gyro1", "gyro2") for frame in ("inner", "outer")},
    # The pedestal's motion on its mounts: the road drives it and the platform's motion hardly loads it
    # [5.3e-13; 0 where the base is still].
    "pedestal_rms_angle_rad": Tol(rel=1e-11),
    # The companion run with control off: the free platform sticks and slips in its bearings' Coulomb
    # friction, and where it sticks or slips turns round-off into 1e-4 of its figures [1.6e-4 relative;
    # 6.0e-4 dB on the curve, 1.6e-4 dB at the named frequencies].
    "platform_rms_error_rad_control_off": Tol(rel=2e-3),
    "isolation_db_control_off": Tol(abs=3e-3),
    "isolation_curve_db.control_off_db": Tol(abs=1e-2),
}
# Floats compared exactly: the same arithmetic on every IEEE-754 CPU, measured equal on each variant.
EXACT_FLOATS = {
    "sim_time_s",  # the timesteps' sum: correctly rounded additions of one number
    "isolation_curve_db.frequency_hz",  # Welch's grid, k / window: given, not simulated
    "launcher_window_s",  # the scenario's times
    "launches",  # the release times are the scenario's; no missile fires in 5 s (no thrust, no exit)
    "saturation_fraction",  # a ratio of counts: no motor comes near its limit in these runs (0 in each)
}


def tolerance_key(path: str) -> str:
    """The TOLERANCES or EXACT_FLOATS key of a leaf: its path without list indices, or the nearest key above
    it that has one (else its top-level key)."""
    parts = re.sub(r"\[\d+\]", "", path).split(".")
    for n in range(len(parts), 0, -1):
        key = ".".join(parts[:n])
        if key in TOLERANCES or key in EXACT_FLOATS:
            return key
    return parts[0]


def golden(name: str) -> tuple[dict, dict[str, str]]:
    """A run's golden summary, (figures, changed): the first recording, with the figures the frame fixes
    moved taken from their recording, and the peaks from theirs (measured from level since issue 27);
    ``changed`` says which keys became what since (``"null"``)."""
    before = json.loads((BEFORE / f"{name}.json").read_text())
    changed = {}
    if name == "release":  # the initial weights never settle in 5 s: reported as its length before
        changed["settling_time_s"] = "null"
    else:  # no initial displacement to settle from: `settled` was false, and is unmeasured now
        changed["settled"] = "null"
    if name == "battlefield-5s":
        # The salvo starts at 20 s: the launcher's window holds no sample in 5 s, and one seed has no
        # spread. The first release reported 0 for each; they are unmeasured now, with the reason.
        for body in ("pedestal", "turret"):
            for axis in ("pitch", "tilt"):
                key = f"sigma_accel_{body}_{axis}_rad_s2"
                changed.update({key: "null", f"{key}_spread": "null", f"launcher_per_seed.0.{key}": "null"})
    recorded = json.loads((AFTER_FIXES / f"{name}.json").read_text())
    moved = {key: recorded[key] for key in MOVED_BY_FIXES if key in before}
    peaks = json.loads((AFTER_PEAKS / f"{name}.json").read_text())
    moved.update({key: peaks[key] for key in MOVED_BY_PEAKS if key in before})
    return {**before, **moved}, changed


def _compare(before, after, path: str, changed: dict[str, str], problems: list[str]) -> None:
    """after holds every value of before, equal (floats within their tolerance), except the keys of
    ``changed`` (which say what they became); keys in ADDED may be new. Each difference is added to
    ``problems``."""
    if isinstance(before, dict):
        if not isinstance(after, dict):
            problems.append(f"{path}: {before!r} -> {after!r}")
            return
        if not set(after) - set(before) <= ADDED:
            problems.append(f"{path}: new keys {set(after) - set(before) - ADDED}")
        for key, value in before.items():
            if key in WALL_CLOCK:
                continue
            leaf = f"{path}.{key}" if path else key
            if key not in after:
                problems.append(f"{leaf}: missing")
            else:
                _compare(value, after[key], leaf, changed, problems)
    elif isinstance(before, list):
        if not (isinstance(after, list) and len(after) == len(before)):
            problems.append(f"{path}: {len(before)} items -> {after!r}")
            return
        for i, (b, a) in enumerate(zip(before, after)):
            _compare(b, a, f"{path}[{i}]", changed, problems)
    elif path in changed:
        if not (changed[path] == "null" and after is None):
            problems.append(f"{path}: {before!r} -> {after!r}")
    elif path == "lqr_weights" and "/" in str(before):  # a bundled weights file: where it is installed varies
        if Path(after).name != Path(before).name:
            problems.append(f"{path}: {before!r} -> {after!r}")
    elif isinstance(before, float) and tolerance_key(path) not in EXACT_FLOATS:
        key = tolerance_key(path)
        tol = TOLERANCES.get(key)
        if tol is None:
            problems.append(f"{path}: a float with no tolerance ({key} in neither TOLERANCES nor EXACT_FLOATS)")
        elif not (isinstance(after, float) and abs(after - before) <= tol.abs + tol.rel * abs(before)):
            diff = f" (rel {abs(after - before) / abs(before):.2g})" if isinstance(after, float) and before else ""
            problems.append(f"{path}: {before!r} -> {after!r}{diff}, beyond {key}'s {tol}")
    elif type(after) is not type(before) or after != before:  # strings, states, counts, EXACT_FLOATS
        problems.append(f"{path}: {before!r} -> {after!r}")


def beyond_tolerance(expected: dict, after: dict, changed: dict[str, str]) -> list[str]:
    """Every difference of ``after`` from its golden that the test fails on."""
    problems: list[str] = []
    _compare(expected, after, "", changed, problems)
    return problems


def float_leaves(expected, after, changed: dict[str, str], path: str = ""):
    """(path, golden, got) for each float of the golden that ``after`` has as a float (for the script's
    measurement of the spread)."""
    if isinstance(expected, dict) and isinstance(after, dict):
        for key, value in expected.items():
            if key not in WALL_CLOCK and key in after:
                yield from float_leaves(value, after[key], changed, f"{path}.{key}" if path else key)
    elif isinstance(expected, list) and isinstance(after, list) and len(after) == len(expected):
        for i, (b, a) in enumerate(zip(expected, after)):
            yield from float_leaves(b, a, changed, f"{path}[{i}]")
    elif isinstance(expected, float) and isinstance(after, float) and path not in changed:
        yield path, expected, after


@pytest.fixture(scope="module")
def command_line_summaries(tmp_path_factory):
    out = tmp_path_factory.mktemp("summaries")
    summaries = {}
    for name, args in RUNS.items():
        path = out / f"{name}.json"
        assert main(["run", *args, "--no-log", "--summary-json", str(path)]) == 0
        summaries[name] = json.loads(path.read_text())
    return summaries


@pytest.mark.parametrize("name", list(RUNS))
def test_summaries_equal_those_before_the_redesign(command_line_summaries, name):
    # equal: strings, states and counts exactly, each float within its tolerance (docs/goldens.md)
    after = command_line_summaries[name]
    expected, changed = golden(name)
    if name == "battlefield-5s":
        assert set(after["unmeasured"]) == {k for k in changed if not k.startswith("launcher_per_seed")} | {
            "settling_time_s",  # no initial displacement: null before, and now with its reason
            "tracking_error_rel",  # no cone
        }
        assert [launch["state"] for launch in after["launches"]] == ["latched"] * 4  # not fired
    before = json.loads((BEFORE / f"{name}.json").read_text())
    assert expected["platform_rms_error_rad"] != before["platform_rms_error_rad"]  # the fixes did move it
    problems = beyond_tolerance(expected, after, changed)
    assert not problems, "\n".join(problems)


def test_the_golden_comparison_fails_beyond_a_tolerance_and_on_any_other_change():
    # the comparison itself, on the release's golden as its own run (no simulation)
    expected, changed = golden("release")

    def run(**edits) -> dict:
        return {**expected, "settling_time_s": None, **edits}  # the key that became null

    assert beyond_tolerance(expected, run(), changed) == []
    rms, tol = expected["platform_rms_error_rad"], TOLERANCES["platform_rms_error_rad"]
    assert beyond_tolerance(expected, run(platform_rms_error_rad=rms * (1 + tol.rel / 2)), changed) == []
    [problem] = beyond_tolerance(expected, run(platform_rms_error_rad=rms * (1 + 2 * tol.rel)), changed)
    assert problem.startswith("platform_rms_error_rad: ") and "beyond platform_rms_error_rad's" in problem
    torques = {**expected["peak_torque_nm"], "gyro1_spin": expected["peak_torque_nm"]["gyro1_spin"] * 1.01}
    [problem] = beyond_tolerance(expected, run(peak_torque_nm=torques), changed)
    assert problem.startswith("peak_torque_nm.gyro1_spin: ")
    # exactly: a string, a count, a float of the same arithmetic everywhere, a key that became null
    nudged = math.nextafter(expected["sim_time_s"], math.inf)
    for key, value in (("lqr_design", "continuous"), ("physics_steps", 50001), ("sim_time_s", nudged)):
        [problem] = beyond_tolerance(expected, run(**{key: value}), changed)
        assert problem.startswith(f"{key}: "), problem
    [problem] = beyond_tolerance(expected, run(settling_time_s=5.0), changed)
    assert problem.startswith("settling_time_s: ")
    # a float the table does not name fails until it is given a tolerance (or shown exact)
    [problem] = beyond_tolerance({**expected, "new_figure": 1.0}, run(new_figure=1.0), changed)
    assert "new_figure: a float with no tolerance" in problem


def test_run_study_returns_what_the_command_line_prints(command_line_summaries):
    summary = gyromj.run_study(
        gyromj.load_scenario("battlefield", ["sim.timestep=1e-4", *RECORDED_LAUNCHER]), duration=5.0
    )
    library = summary.to_dict()
    cli = command_line_summaries["battlefield-5s"]
    assert set(library) == set(cli)
    for key in set(cli) - WALL_CLOCK - {"lqr_weights"}:
        assert library[key] == cli[key], key
    assert summary.part(gyromj.RunSummary) is None  # parts are typed; a summary is not its own part


def test_the_command_line_module_and_names_import_nothing_heavy():
    code = (
        "import sys, gyromj.cli, gyromj.names; gyromj.cli.make_parser(); "
        "print(sorted(m for m in ('mujoco', 'scipy', 'numpy', 'pydantic', 'matplotlib') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    version = subprocess.run([GYROMJ, "--version"], capture_output=True, text=True)
    assert version.returncode == 0 and version.stdout.startswith("gyromj ")


# ---- supervised processes -------------------------------------------------------------------------


def _descendants(pid: int) -> set[int]:
    """Every live process below pid (from /proc)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if fields[0] != "Z":
                children.setdefault(int(fields[1]), []).append(int(entry.name))
    out, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.add(child)
            todo.append(child)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _terminal_like() -> None:
    """As a shell in a terminal starts a command: Ctrl-C's signal at its default (a background job, as
    CI's, inherits it ignored), in its own process group."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    os.setpgrp()


def _start_battlefield(tmp_path: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [GYROMJ, "run", "battlefield", "--duration", "60", "--out", str(out), "--companion-logs"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_terminal_like,
    )


def _wait_until_logging(proc: subprocess.Popen, *logs: Path, seconds: float = 0.6) -> None:
    """Wait until each log (written as FILE.partial while its run goes) holds ``seconds``."""
    logs = tuple(p.with_name(p.name + ".partial") for p in logs)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        try:
            if all(p.exists() and p.stat().st_size > 0 and scan(p).duration_s > seconds for p in logs):
                return
        except ValueError:  # a file still being started
            pass
        time.sleep(0.3)
    raise AssertionError("the run and its companion never logged")


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process tree from /proc")
def test_sigkill_leaves_no_child_alive(tmp_path):
    out = tmp_path / "killed.mcap"
    proc = _start_battlefield(tmp_path, out)
    _wait_until_logging(proc, out, out.with_name("killed.control-off.mcap"))
    children = _descendants(proc.pid)
    assert len(children) >= 3  # the companion worker, its log writer and the main log's writer
    proc.kill()
    proc.communicate(timeout=30)
    time.sleep(5.0)  # the bound: none alive 5 s after the kill
    assert [pid for pid in children if _alive(pid)] == []


# The commands that start worker processes or run other gyromj commands, each started small
STUDIES = {
    "calibrate": ["calibrate", "--fit", "--out", "fit.toml", "--generations", "3", "--popsize", "2", "--workers", "2"],
    "accuracy": ["accuracy", "--ladder", "1e-4,2e-4", "--workers", "2", "--out", "accuracy"],
    "reproduce": ["reproduce", "--quick", "--workers", "2", "--out", "report"],
    "sweep": ["sweep", "rest", "--grid", "vehicle.speed=0,1,2,3", "--duration", "2", "--workers", "2", "--out", "s"],
    "bench": ["bench", "bump", "--duration", "0.2", "--repeats", "1", "--user-run", "1"],
    "tune": ["tune", "bump", "--duration", "0.5", "--seeds", "0,1", "--evaluations", "4", "--workers", "2",
             "--out", "w.toml"],
}  # fmt: skip


def _start_study(tmp_path: Path, name: str) -> tuple[subprocess.Popen, set[int]]:
    """A study started as a terminal starts it, once it has worker processes (or commands) of its own."""
    proc = subprocess.Popen([GYROMJ, *STUDIES[name]], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_terminal_like)  # fmt: skip
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        children = _descendants(proc.pid)
        if len(children) >= 2:
            time.sleep(1.0)  # let them start their work (and, for reproduce, their own children)
            return proc, children | _descendants(proc.pid)
        time.sleep(0.2)
    proc.kill()
    raise AssertionError(f"{name} never started a worker")


@pytest.mark.slow  # six studies started and killed: about two minutes (CI's second step runs it)
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process tree from /proc")
@pytest.mark.parametrize("name", sorted(STUDIES))
def test_sigkill_of_a_study_leaves_no_worker_alive(tmp_path, name):
    proc, children = _start_study(tmp_path, name)
    proc.kill()
    proc.communicate(timeout=30)
    time.sleep(5.0)  # the bound: none alive 5 s after the kill
    assert [pid for pid in children if _alive(pid)] == []


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process tree from /proc")
def test_a_worker_ended_while_it_starts_a_child_leaves_no_traceback(tmp_path):
    # A companion run cancelled at Ctrl-C may be starting its log writer: the writer, still reading its
    # start-up data (the compiled model) when its worker dies, printed the truncated pickle's traceback.
    # Here the worker's child has 300 MB to read (about a second), and the worker is ended as soon as that
    # child exists (it then reads until its worker's end, or starts to after it).
    marker = tmp_path / "spawning"
    code = (
        "import sys, time\n"
        "from pathlib import Path\n"
        "from gyromj.executor import LocalExecutor, _children\n"
        "from helpers import spawn_a_slow_child\n"
        "pool = LocalExecutor(1)\n"
        f"pool.submit(spawn_a_slow_child, {str(marker)!r}, 300_000_000)\n"
        "deadline = time.monotonic() + 60\n"
        "while not any(_children(pid) for pid in list(pool.pool._processes)) and time.monotonic() < deadline:\n"
        "    time.sleep(0.005)\n"
        "assert time.monotonic() < deadline, 'the worker never started its child'\n"
        "pool.close(cancel=True)\n"
        "time.sleep(1.0)\n"  # what a dying child would print arrives meanwhile
    )
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parent)}
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120,
                          env=env)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process tree from /proc")
@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_or_sigterm_of_a_calibration_prints_one_line_and_no_workers_traceback(tmp_path, stop):
    # SIGTERM printed a worker's BrokenPipeError before
    proc, children = _start_study(tmp_path, "calibrate")
    proc.send_signal(stop)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + stop, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err and "Error" not in err, err
    assert len([line for line in err.splitlines() if "interrupted" in line]) == 1, err
    assert not (tmp_path / "fit.toml").exists()
    time.sleep(2.0)
    assert [pid for pid in children if _alive(pid)] == []


def test_sigint_mid_run_closes_every_log_and_exits_130(tmp_path):
    out = tmp_path / "stopped.mcap"
    companion = out.with_name("stopped.control-off.mcap")
    proc = _start_battlefield(tmp_path, out)
    _wait_until_logging(proc, out, companion)
    children = _descendants(proc.pid)
    proc.send_signal(signal.SIGINT)
    stdout, err = proc.communicate(timeout=60)
    assert "INTERRUPTED: every figure below is of this part of the run" in stdout  # the summary says so
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    for log in (out, companion):
        info = scan(log)
        assert info.closed, log
        assert json.loads(info.metadata["gyromj.summary"]["interrupted"]) is True
        assert f"interrupted: {log}" in err  # listed with its state
    assert [pid for pid in children if _alive(pid)] == []


@pytest.mark.parametrize("delay_s", [0.3, 1.5, 3.0])
def test_sigint_at_start_up_exits_130_without_a_traceback(tmp_path, delay_s):
    # 0.3 s: Python and the imports; 1.5 s: building the scene; 3 s: the writer and companion start-up
    out = tmp_path / "early.mcap"
    proc = _start_battlefield(tmp_path, out)
    time.sleep(delay_s)
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=30)  # a guard against the hang this test exists for
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError("the run hung after Ctrl-C") from None
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "gyromj run: interrupted" in err, err
    assert not list(tmp_path.glob("*.partial"))
    logs = (out, out.with_name("early.control-off.mcap"))
    if "gyromj run: interrupted during start-up" in err:  # the run stopped before its first step (a
        # companion that had not begun says "nothing was written" of itself, while the run's log is kept)
        assert not any(log.exists() for log in logs)
    for log in logs:
        assert not log.exists() or scan(log).closed, f"{log} left unclosed"


def test_ctrl_c_while_the_commands_load_is_an_interruption_without_a_traceback(tmp_path):
    # A Ctrl-C that lands while Python imports the commands (the first ~50 ms: too short to hit reliably
    # with a timer) is raised here as the import of the command modules begins.
    code = (
        "import sys\n"
        "class CtrlC:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'gyromj.cli.parser':\n"
        "            raise KeyboardInterrupt\n"
        "sys.meta_path.insert(0, CtrlC())\n"
        "from gyromj.cli import main\n"
        "sys.exit(main(['run']))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip().splitlines() == ["gyromj: interrupted by SIGINT while starting: nothing was done"]
    assert list(tmp_path.iterdir()) == []


def test_a_companion_logs_only_when_asked(tmp_path):
    # Its figures reach the summary either way; its log is written with --companion-logs alone.
    for asked in (False, True):
        out = tmp_path / f"asked-{asked}.mcap"
        args = ["run", "battlefield", "--duration", "1.5", "--out", str(out), "--summary-json", str(out) + ".json"]
        assert main(args + (["--companion-logs"] if asked else [])) == 0
        companion = out.with_name(f"asked-{asked}.control-off.mcap")
        record = json.loads(Path(str(out) + ".json").read_text())["companion_runs"]["control-off"]
        assert record["error"] is None
        assert companion.exists() == asked
        assert record["log"] == (str(companion) if asked else None)
        if asked:
            assert scan(companion).closed
        assert scan(out).closed


def test_ctrl_c_inside_a_start_up_step_that_catches_every_exception_is_still_an_interruption(monkeypatch, capsys):
    # The handler raises where the signal lands: here inside the pedestal recording's load, whose
    # `except Exception` turns numpy's errors into "not a pedestal recording". Ctrl-C there must stay an
    # interruption (exit 130, one line), not become bad input (exit 2).
    import numpy as np

    from gyromj import excitation

    def load_and_ctrl_c(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # delivered at the next bytecode, inside the try
        return real_load(*args, **kwargs)

    real_load = np.load
    monkeypatch.setattr(excitation.np, "load", load_and_ctrl_c)
    code = main(["run", "pedestal-excitation", "--duration", "0.05", "--no-log"])
    err = capsys.readouterr().err
    assert code == 130, err
    assert err.strip().splitlines()[-1].startswith("gyromj run: interrupted during start-up"), err
    assert "recording" not in err


@pytest.mark.parametrize("after_s", [0.3, 3.0])
def test_sigterm_of_any_command_is_one_line_and_exit_143(tmp_path, after_s):
    # a command without a run loop of its own died by the signal (exit -15) before: compare (its linear
    # models and nonlinear runs take about a minute here, far longer than the 3 s anywhere), in its
    # imports and mid-work
    proc = subprocess.Popen([GYROMJ, "compare", "release", "--out", "cmp"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_terminal_like)  # fmt: skip
    time.sleep(after_s)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143, err
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("  compare: ")]
    assert lines in (["gyromj compare: interrupted by SIGTERM"], ["gyromj: interrupted by SIGTERM while starting: "
                                                                  "nothing was done"]), err  # fmt: skip
    assert not (tmp_path / "cmp").exists()  # the folder output never appeared
