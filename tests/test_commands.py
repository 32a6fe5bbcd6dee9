"""Every command works: each subcommand's help, and its cheapest real use on every bundled scenario;
and the repository stands alone (nothing in it refers to files outside it)."""

from __future__ import annotations

import contextlib
import io
import json
import re
from pathlib import Path

import pytest

import gyromj
from gyromj.cli import main

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = [b.name for b in gyromj.bundled_scenarios()]
SUBCOMMANDS = ["run", "scenarios", "params", "linearize", "tune", "sweep", "compare", "paper-model", "bench",
               "reproduce", "info", "plot", "view", "accuracy", "calibrate"]  # fmt: skip


def call(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(argv)
        except SystemExit as exc:
            status = exc.code if isinstance(exc.code, int) else 1
    return status, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("command", SUBCOMMANDS)
def test_every_subcommand_has_help(command):
    status, out, err = call([command, "--help"])
    assert status == 0 and f"gyromj {command}" in out and not err
    assert "[bold" not in out and "``" not in out  # plain text, not markup


@pytest.mark.parametrize("name", SCENARIOS)
def test_every_scenario_prints_its_parameters_and_runs(name, tmp_path):
    status, out, err = call(["params", name])
    assert status == 0, err
    printed = {line.split()[0] for line in out.splitlines() if line.strip()}
    assert set(gyromj.load_scenario(name).flat()) <= printed  # every field (168), not just many lines
    assert "road.class" in printed  # aliases included
    status, out, err = call(["run", name, "--duration", "0.01", "--no-log", "--summary-json", str(tmp_path / "s.json")])
    assert status == 0, err
    assert f"scenario {name}" in out


@pytest.mark.parametrize("name", ["rest", "release", "battlefield"])
def test_linearize_on_scenarios(name):
    status, out, err = call(["linearize", name])
    assert status == 0, err
    assert "closed-loop poles" in out


def test_the_repository_refers_to_nothing_outside_it():
    # the workplace's folder beside the checkout and its notes, spelled in parts so that this file does not
    # cite them itself
    shared = "shared"
    outside = (
        f"{shared}/reference",
        f"../{shared}",
        *(f"{n}.md" for n in ("domain", "launcher-calibration", "mcap-foxglove")),
    )
    found = []
    for path in REPO.rglob("*"):
        parts = set(path.relative_to(REPO).parts)
        if parts & {".git", ".venv", "__pycache__", ".pytest_cache", ".ruff_cache", "build"} or not path.is_file():
            continue
        if path.suffix not in (".py", ".md", ".toml", ".xml", ".json", ".txt", "") or "egg-info" in str(path):
            continue
        text = path.read_text(errors="replace")
        found += [f"{path.relative_to(REPO)}: {word}" for word in outside if word in text]
    assert found == []


@pytest.mark.parametrize("name", ["battlefield", "release"])
def test_export_mjcf_writes_a_file_mujoco_loads_as_the_same_model(name, tmp_path):
    import mujoco
    import numpy as np

    out = tmp_path / f"{name}.xml"
    status, _, err = call(["export-mjcf", name, str(out)])
    assert status == 0, err
    loaded = mujoco.MjModel.from_xml_path(str(out))
    built = gyromj.build(gyromj.load_scenario(name)).model
    compared = 0
    for field in dir(built):
        value = getattr(built, field, None)
        if field.startswith("_") or not isinstance(value, np.ndarray) or value.dtype.kind not in "fiub":
            continue
        other = getattr(loaded, field)
        assert other.shape == value.shape, field
        value, other = value.astype(float), other.astype(float)
        # MuJoCo's XML writer prints 6 significant digits: each number agrees to half a unit of the sixth,
        # 5e-6 of its size (measured 3.3e-6 at worst, in key_qpos). dof_M0, the composite inertia at qpos0,
        # is compiled from many printed numbers (masses, inertias, positions) and sums their rounding:
        # measured 5.8e-6 on battlefield; 2e-5 allows a few terms' half units.
        scale = np.maximum(np.abs(value), 1e-3 if field.startswith(("key_", "qpos0")) else 1.0)
        rounding = 2e-5 if field == "dof_M0" else 5e-6
        assert np.all(np.abs(other - value) <= rounding * scale + 1e-9), field
        compared += 1
    assert compared > 100  # every numeric field of MjModel, not a few
    assert (loaded.opt.timestep, loaded.opt.integrator) == (built.opt.timestep, built.opt.integrator)
    assert loaded.nkey == 1 and loaded.key(0).name == "operating_point"


def test_bench_breakdown_accounts_for_every_component_and_the_engine(tmp_path):
    # Where a control period goes: each component of the run by name, the engine, the divergence check;
    # no time is counted twice (the loop's own share, the remainder of the measured wall time, is not
    # negative) and the engine's steps are the largest single part of a period (RK4 at 1/6 ms, six steps
    # per period, about six times the controller). --user-run: the run as a user starts it, its figures
    # beside the bare engine's at 1e-4 s; the log's size per simulated second.
    out = tmp_path / "bench.json"
    status, printed, err = call(
        ["bench", "bump", "--duration", "0.2", "--repeats", "1", "--breakdown", "--user-run", "0.5", "--json", str(out)]
    )
    assert status == 0, err
    figures = json.loads(out.read_text())
    user = figures["user_run"]
    assert user["simulated_s"] == 0.5 and user["wall_s"] > 0 and user["bare_engine_1e-4_wall_s"] > 0
    assert user["speed_ratio"] == pytest.approx(user["bare_engine_1e-4_wall_s"] / user["wall_s"], rel=1e-12)
    assert "as a user starts it" in printed and f"speed ratio {user['speed_ratio']:.2f}" in printed
    assert figures["log_mb_per_simulated_s"] > 0 and "MB per simulated s" in printed
    assert 0 < figures["engine_share_of_control_period"] < 1
    assert (
        figures["engine_on_trajectory_ratio_to_bare"] > 0
        and "the engine alone on the run's trajectory runs at" in printed
    )
    parts = figures["breakdown_us_per_control_period"]
    for name in ("RoadDriver", "PlatformController", "Stabilisation", "McapLog", "Peaks", "divergence check"):
        assert parts[name] > 0, name
        assert name in printed
    assert parts["the loop itself"] >= 0
    assert parts["engine: mj_step"] == max(
        v for k, v in parts.items() if k not in ("Python in all (the above)", "control period in all")
    )


def test_help_gives_the_defaults_and_marks_what_is_required(capsys):
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    shown = capsys.readouterr().out
    assert "--grid KEY=V1,V2,..." in shown.split("\n\n")[0] and "[--grid" not in shown  # required: no brackets
    assert "seeds per grid point: seed .. seed+N-1 (default: 1)" in " ".join(shown.split())
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert "(default: battlefield)" in capsys.readouterr().out
    with pytest.raises(SystemExit) as refused:
        main(["sweep", "--out", "never-made"])
    assert refused.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("gyromj sweep: the following arguments are required: --grid") and "\n" not in err


def test_a_scenario_without_a_control_section_says_its_control_is_off(tmp_path):
    # it ran with control off and nothing said so (a newcomer's finding); the line names the default
    mine = tmp_path / "mine.toml"
    mine.write_text('name = "mine"\nduration = 0.02\n')
    status, out, err = call(["run", str(mine), "--no-log"])
    assert status == 0, err
    assert "control off (control.mode = 'none', also the default of a scenario file without a [control] section)" in out
    status, out, _ = call(["run", str(mine), "--no-log", "--set", "control.mode=both"])
    assert status == 0 and "control off (control.mode" not in out


def test_progress_tells_the_time_left_at_the_pace_so_far(monkeypatch, capsys):
    # the ETA of compare, accuracy and calibrate --fit: the mean time per step so far times the steps left
    import gyromj.progress as progress

    clock = iter([100.0, 106.0, 112.0, 130.0])
    shown = progress.Progress("study", 3, "runs", clock=lambda: next(clock))
    shown(1)
    shown(2, "h = 1e-4 s")
    shown(3)
    lines = capsys.readouterr().err.splitlines()
    assert lines == [
        "  study: 1/3 runs, 6 s, about 12 s left",  # 6 s for one: 2 x 6 s
        "  study: 2/3 runs, 12 s, about 6 s left; h = 1e-4 s",
        "  study: 3/3 runs, 30 s",
    ]


@pytest.mark.skipif(not __import__("sys").platform.startswith("linux"), reason="an X11 display name")
def test_view_on_a_display_that_does_not_open_is_one_line(tmp_path):
    # GLFW's raw warning, MuJoCo's "ERROR: could not initialize GLFW" and exit 1 before
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"} | {"DISPLAY": ":9876"}  # no server there
    done = subprocess.run([sys.executable, "-m", "gyromj", "view", "bump"], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [
        "gyromj view: the display ':9876' cannot be opened (GLFW cannot initialise on it); check DISPLAY, or use "
        "`gyromj run` for headless runs"
    ]


def test_gyromj_leaves_the_programs_plotting_backend_as_it_was(tmp_path):
    # plots.py called matplotlib.use("Agg") at import (issue 29): a program that imported gyromj lost its
    # own backend. Figures are drawn without pyplot now; the program's backend survives importing every
    # module that draws and drawing a log's figures.
    import subprocess
    import sys

    code = (
        "import matplotlib\n"
        "matplotlib.use('svg')\n"
        "import gyromj.plots, gyromj.calibrate, gyromj.accuracy\n"
        "from gyromj.cli import main\n"
        "assert main(['run', 'rest', '--duration', '0.05', '--out', 'r.mcap']) == 0\n"
        "assert main(['plot', 'r.mcap', '--out', 'figures']) == 0\n"
        "print(matplotlib.get_backend())\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "svg"
    assert (tmp_path / "figures" / "platform.png").read_bytes().startswith(b"\x89PNG")


def test_dependencies_are_ranges_whose_lower_bounds_are_the_lock():
    # issue 29: exact pins forced their versions on anything installed beside gyromj. The ranges' lower
    # bounds are the tested versions, which requirements.lock installs: a bound moved without re-locking
    # (scripts/lock) fails here.
    import re
    import tomllib

    project = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    requirements = project["dependencies"] + project["optional-dependencies"]["test"]
    assert not [r for r in requirements if "==" in r]
    locked = dict(re.findall(r"^([A-Za-z0-9_.-]+)==(\S+)", (REPO / "requirements.lock").read_text(), re.MULTILINE))
    for requirement in requirements:
        name, lower = re.match(r"([A-Za-z0-9_.-]+)>=([^,]+)", requirement).groups()
        assert locked[name] == lower, requirement


def test_the_reproduction_names_the_lock_and_what_differs_from_it(monkeypatch):
    from importlib import metadata

    from gyromj import reproduce

    real = metadata.version
    monkeypatch.setattr(reproduce, "LOCK", REPO / "requirements.lock")  # (an installed package has none beside it)
    assert "every locked version installed" in reproduce.environment() or "differs" in reproduce.environment()
    monkeypatch.setattr(metadata, "version", lambda name: "0.0" if name == "numpy" else real(name))
    assert re.search(r"differs: .*numpy 0\.0 \(locked \d", reproduce.environment())
