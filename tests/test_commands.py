"""Every command works: each subcommand's help, and its cheapest real use on every bundled scenario;
and the repository stands alone (nothing in it refers to files outside it)."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import pytest

import gyromj
from gyromj.cli import main

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = [b.name for b in gyromj.bundled_scenarios()]
SUBCOMMANDS = ["run", "scenarios", "params", "linearize", "tune", "sweep", "compare", "paper-model", "bench",
               "reproduce", "info", "plot", "view"]  # fmt: skip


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
    assert len(out.splitlines()) > 100 and "road.class" in out  # every field, aliases included
    status, out, err = call(["run", name, "--duration", "0.01", "--no-log", "--summary-json", str(tmp_path / "s.json")])
    assert status == 0, err
    assert f"scenario {name}" in out


@pytest.mark.parametrize("name", ["rest", "release", "battlefield"])
def test_linearize_on_scenarios(name):
    status, out, err = call(["linearize", name])
    assert status == 0, err
    assert "closed-loop poles" in out


def test_the_repository_refers_to_nothing_outside_it():
    outside = ("shared/reference", "../shared", "domain.md", "launcher-calibration.md", "mcap-foxglove.md")
    found = []
    for path in REPO.rglob("*"):
        parts = set(path.relative_to(REPO).parts)
        if parts & {".git", ".venv", "__pycache__", ".pytest_cache", ".ruff_cache", "build"} or not path.is_file():
            continue
        if path == Path(__file__).resolve():  # the list above
            continue
        if path.suffix not in (".py", ".md", ".toml", ".xml", ".json", ".txt", "") or "egg-info" in str(path):
            continue
        text = path.read_text(errors="replace")
        found += [f"{path.relative_to(REPO)}: {word}" for word in outside if word in text]
    assert found == []
