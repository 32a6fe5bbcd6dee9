"""The compiled kernels (gyromj.compiled): the base rotation the same doubles as MuJoCo's, the noise the
generator's stream, the divergence check, the transform snapshot, the same run with the compiler off
(NUMBA_DISABLE_JIT=1: the kernels as plain Python), and the warm-up loading what a run calls. The control
period's steps against their laws and their interpreted selves: tests/test_period.py."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from gyromj import compiled
from gyromj.controllers import period
from gyromj.controllers.feedback import NOISE_BLOCK, PlatformController
from gyromj.controllers.record import ControlRecord
from gyromj.foxscene import TransformTree
from gyromj.model import build
from gyromj.rotations import euler
from gyromj.simulate import new_fatal_warning

from helpers import scenario


def test_the_base_rotation_and_the_euler_angles_are_mujocos_and_the_projects_bit_for_bit():
    rng = np.random.default_rng(0)
    inverse, expected, got = np.empty(4), np.empty(3), np.empty(3)
    quats = [rng.normal(size=4) for _ in range(3000)] + [np.array([1.0, 0, 0, 0]), np.array([-1.0, 0, 0, 0])]
    for q in quats:
        q = q / np.linalg.norm(q)
        for v in (rng.normal(size=3), np.zeros(3)):  # (MuJoCo's own branch for a zero vector)
            mujoco.mju_negQuat(inverse, q)
            mujoco.mju_rotVecQuat(expected, v, inverse)
            period.rotate_by_inverse(got, v, q)
            assert got.tolist() == expected.tolist()
        assert period.euler(*q.tolist()) == euler(*q.tolist())


def test_the_ideal_sensor_noise_is_the_generators_stream_one_draw_a_period():
    # drawn NOISE_BLOCK periods at a time, it must be what Generator.normal gives one period at a time
    for angle, rate in ((2e-5, 2e-4), (2e-5, 0.0), (0.0, 2e-4)):
        clean = PlatformController(build(scenario("control.angle_noise=0", "control.rate_noise=0", name="release")))
        noisy = PlatformController(
            build(scenario(f"control.angle_noise={angle}", f"control.rate_noise={rate}", name="release"))
        )
        d = clean.scene.make_data()
        reference = np.random.default_rng(noisy.scene.scenario.seed + 1)
        for _ in range(NOISE_BLOCK + 30):
            added = noisy.measured_state(d) - clean.measured_state(d)
            expected = np.zeros(14)
            if angle:
                expected[:7] = reference.normal(0.0, angle, 7)
            if rate:
                expected[7:] = reference.normal(0.0, rate, 7)
            # x + n - x is n to the rounding of the sum: within one ulp of x (rad, rad/s)
            assert np.abs(added - expected).max() <= 1e-15


def test_the_divergence_check_names_the_first_fatal_warning_or_a_non_finite_state():
    seen = np.zeros(int(mujoco.mjtWarning.mjNWARNING), dtype=np.int32)
    counts, qvel = seen.copy(), np.zeros(5)
    assert new_fatal_warning(counts, seen, qvel) == -1
    counts[mujoco.mjtWarning.mjWARN_CONTACTFULL] = 3  # not fatal
    assert new_fatal_warning(counts, seen, qvel) == -1
    qvel[2] = np.nan
    assert new_fatal_warning(counts, seen, qvel) == -2
    counts[mujoco.mjtWarning.mjWARN_BADQACC] = 1
    assert new_fatal_warning(counts, seen, qvel) == mujoco.mjtWarning.mjWARN_BADQACC


def test_a_transform_snapshot_holds_the_datas_own_values():
    scene = build(scenario(name="battlefield"))
    d = scene.make_data()
    mujoco.mj_step(scene.model, d, nstep=30)
    mujoco.mj_forward(scene.model, d)
    tree = TransformTree(scene)
    tree.read_control(ControlRecord(reference=np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])))
    snap = tree.snapshot(d)
    assert snap.time == d.time
    for got, expected in ((snap.xpos, d.xpos), (snap.xquat, d.xquat), (snap.xmat, d.xmat)):
        assert got.tolist() == expected.tolist()
    assert snap.spin == [float(d.qpos[a]) for _, _, a, _ in tree.rotors]
    assert snap.gimbals == [float(d.qpos[a]) for a in tree.gimbal_adr]
    assert snap.platform_quat.tolist() == d.sensordata[tree.attitude].tolist()
    assert snap.reference.tolist() == [0.1, 0.2, 0.3]
    assert snap.mount_ends.tolist() == d.site_xpos[tree.mount_sites].tolist()


def test_the_compiled_run_equals_the_same_code_as_plain_python(tmp_path):
    # NUMBA_DISABLE_JIT=1 runs the kernels as the Python they are written in: the same figures, bit for bit
    # (a compiler that reordered or fused an operation would show here)
    summaries = {}
    for jit in ("0", "1"):
        out = tmp_path / f"jit{jit}.json"
        env = {**os.environ, "NUMBA_DISABLE_JIT": jit}
        args = [
            "run",
            "battlefield",
            "--duration",
            "0.6",
            "--no-log",
            "--set",
            "study.control_off_baseline=false",
            "--set",
            "road.fade_in=2",
            "--summary-json",
            str(out),
        ]
        subprocess.run([sys.executable, "-m", "gyromj", *args], check=True, cwd=tmp_path, env=env, capture_output=True)
        summaries[jit] = json.loads(out.read_text())
    for key in ("wall_time_s", "realtime_factor"):  # wall clock
        summaries["0"].pop(key), summaries["1"].pop(key)
    assert summaries["0"] == summaries["1"]


def test_a_run_calls_the_code_warm_up_loaded_and_no_other(tmp_path):
    # compiled.warm_up loads each kernel for the argument types a run passes (before the run's clock); a type
    # it missed (an int32 address, a strided view) would compile a second signature inside the run
    out = tmp_path / "warm.json"
    code = (
        "import gyromj, json, sys\n"
        "from gyromj import compiled\n"
        "for name, sets in (('battlefield', []), ('battlefield-estimator', []), ('conical-scan', []), ('bump', []),\n"
        "                   ('battlefield', ['road.profile=\"flat\"', 'control.mode=\"correction\"'])):\n"
        "    gyromj.run(gyromj.load_scenario(name, ['duration=0.05', 'study.control_off_baseline=false', *sets]))\n"
        "json.dump({k.__name__: len(k.signatures) for k in compiled.WARMED}, open(sys.argv[1], 'w'))\n"
    )
    subprocess.run([sys.executable, "-c", code, str(out)], check=True, cwd=tmp_path, capture_output=True)
    signatures = json.loads(out.read_text())
    # (the transforms' kernel is loaded with the log's module: these runs write no log)
    expected = {"ideal_inputs_packed", "command_packed", "road_followers", "running_peaks", "fatal_warning_since",
                "timed_row"}  # fmt: skip
    assert expected | {"stabilisation_row"} <= set(signatures) and set(signatures.values()) == {1}, signatures


def test_with_no_writable_cache_folder_a_run_compiles_and_says_so_in_one_line(tmp_path):
    # (numba refuses cache=True where it can write no cache folder: a read-only install and home; here it
    # is told to look nowhere)
    env = {**os.environ, "NUMBA_CACHE_LOCATOR_CLASSES": "IPythonCacheLocator"}
    args = ["run", "release", "--duration", "0.01", "--no-log"]
    done = subprocess.run(
        [sys.executable, "-m", "gyromj", *args], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert done.stderr.count(compiled.NO_CACHE) == 1 and "Traceback" not in done.stderr


def test_no_compiled_kernel_takes_more_than_eight_parameters():
    # structured arguments (named tuples of arrays): a kernel's parameters say what it works on, a few of
    # them; adding a quantity is a field of the tuple, not a new positional argument in every caller
    import ast
    from pathlib import Path

    import gyromj

    counts = {}
    for path in Path(gyromj.__file__).parent.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef) and any("njit" in ast.unparse(d) for d in node.decorator_list):
                counts[f"{path.name}:{node.name}"] = len(node.args.args)
    assert len(counts) >= 15  # the walk found the kernels
    assert {name: n for name, n in counts.items() if n > 8} == {}


@pytest.mark.slow  # compiles every kernel twice from an empty cache: about 20 s (CI's second step runs it)
def test_a_first_run_says_once_that_it_compiles_though_its_companion_compiles_too(tmp_path):
    # A machine's first run (an empty numba cache): the command says it compiles, once; its companion
    # (control off, a worker process) compiles too, silently.
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    gyromj = str(Path(sys.executable).with_name("gyromj"))
    run = subprocess.run([gyromj, "run", "battlefield", "--duration", "0.01", "--no-log"], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600)  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "companion runs in parallel: control-off" in run.stderr  # the worker did run
    assert run.stderr.count("compiling the control period's kernels") == 1, run.stderr


@pytest.mark.slow  # compiles the kernels three times over (about 30 s; CI's second step runs it)
@pytest.mark.parametrize("damage", ["random bytes", "empty"])
def test_a_damaged_kernel_cache_is_compiled_again_not_a_failure(tmp_path, damage):
    # A cache file overwritten or truncated (a full disk, another program) made numba's unpickler fail from
    # deep inside the first call (UnpicklingError, EOFError: exit 1). Now the kernel is compiled again, said
    # once, and the cache rewritten: the next run loads it, silently.
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    command = [str(Path(sys.executable).with_name("gyromj")), "run", "bump", "--duration", "0.01", "--no-log"]

    def run() -> subprocess.CompletedProcess:
        return subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)

    assert run().returncode == 0
    files = [p for p in (tmp_path / "cache").rglob("*") if p.suffix in (".nbi", ".nbc")]
    assert files
    for path in files:
        path.write_bytes(os.urandom(200) if damage == "random bytes" else b"")
    damaged = run()
    assert damaged.returncode == 0, damaged.stderr
    assert damaged.stderr.count("cache file could not be read") == 1, damaged.stderr
    again = run()
    assert again.returncode == 0 and "cache file could not be read" not in again.stderr, again.stderr
