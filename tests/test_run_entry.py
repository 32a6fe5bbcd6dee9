"""The one run entry point (gyromj.study.run_scenario): its logs' lifecycle (published on success,
replacing an existing file only then and only with force; left as a closed FILE.partial beside it on
an exception or Ctrl-C), and every way of running a scenario going through it."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

import gyromj
import gyromj.study
from gyromj.cli import main
from gyromj.errors import Interrupted
from gyromj.logread import scan
from gyromj.mcaplog import LogOptions
from gyromj.outputs import LogPathError, partial_path
from gyromj.study import run_scenario

from helpers import scenario

REPO = Path(__file__).resolve().parents[1]
OLD = b"an older log\n"


def short(*overrides: str, name: str = "rest") -> gyromj.Scenario:
    return scenario("duration=0.3", *overrides, name=name)


class Raises:
    """An observer that raises ``error`` in the control period ``at`` (after it checks, each period, that
    the file at ``target`` still holds what it held when the run began)."""

    def __init__(self, error: BaseException | None, at: int = 100, target: Path | None = None):
        self.error, self.at, self.target, self.periods = error, at, target, 0
        self.before = target.read_bytes() if target is not None and target.exists() else None

    def before_step(self, d) -> None:
        self.periods += 1
        if self.target is not None:
            assert partial_path(self.target).exists()  # written as FILE.partial while it runs
            now = self.target.read_bytes() if self.target.exists() else None
            assert now == self.before, "the file at the target changed during the run"
        if self.error is not None and self.periods == self.at:
            raise self.error


def test_a_complete_run_publishes_its_log_and_only_then_replaces_with_force(tmp_path):
    path = tmp_path / "run.mcap"
    result = run_scenario(short(), log=LogOptions(path), observers=[Raises(None, target=path)])
    assert result.summary.log.state == "complete" and result.summary.log.path == str(path)
    assert scan(path).closed and not partial_path(path).exists()

    path.write_bytes(OLD)  # an existing file: refused without force, before any work
    with pytest.raises(LogPathError, match="the file exists; pass --force"):
        run_scenario(short(), log=LogOptions(path))
    assert path.read_bytes() == OLD and not partial_path(path).exists()

    watch = Raises(None, target=path)  # with force: the old file stays until the run completes
    run_scenario(short(), log=LogOptions(path, force=True), observers=[watch])
    assert watch.periods == 300
    info = scan(path)
    assert info.closed and json.loads(info.metadata["gyromj.summary"]["log_state"]) == "complete"
    assert not partial_path(path).exists()


@pytest.mark.parametrize("error", [RuntimeError("a component failed"), KeyboardInterrupt()], ids=["error", "ctrl-c"])
def test_an_exception_mid_run_leaves_a_closed_partial_and_the_existing_file_untouched(tmp_path, error):
    path = tmp_path / "run.mcap"
    path.write_bytes(OLD)
    watch = Raises(error, at=150, target=path)
    with pytest.raises(type(error)):
        run_scenario(short(), log=LogOptions(path, force=True), observers=[watch])
    assert path.read_bytes() == OLD
    info = scan(partial_path(path))  # closed, and readable with what was simulated up to the failure
    assert info.closed and 0.0 < info.duration_s < 0.3


def test_an_exception_mid_run_without_an_older_file_closes_the_log_under_its_name(tmp_path):
    # nothing to keep: the closed log takes the name (README, "When a file is replaced")
    path = tmp_path / "run.mcap"
    with pytest.raises(KeyboardInterrupt):
        run_scenario(short(), log=LogOptions(path), observers=[Raises(KeyboardInterrupt(), at=150)])
    assert scan(path).closed and not partial_path(path).exists()


def test_a_stopped_run_keeps_the_older_file_and_its_log_stays_partial(tmp_path):
    path = tmp_path / "run.mcap"
    path.write_bytes(OLD)
    polls = iter(range(10**6))
    summary = run_scenario(short(), log=LogOptions(path, force=True), stop=lambda: next(polls) > 100).summary
    assert summary.interrupted and summary.log.state == "interrupted"
    assert summary.log.path == str(partial_path(path)) and path.read_bytes() == OLD
    assert scan(partial_path(path)).closed


class FailsAtStart:
    def start(self, scene, data) -> None:
        raise RuntimeError("failed before the first step")

    def before_step(self, d) -> None:
        pass


def test_nothing_is_written_before_the_first_step(tmp_path):
    path = tmp_path / "run.mcap"
    with pytest.raises(RuntimeError, match="before the first step"):
        run_scenario(short(), log=LogOptions(path), observers=[FailsAtStart()])
    with pytest.raises(Interrupted, match="nothing was written"):
        run_scenario(short(), log=LogOptions(path), stop=lambda: True)
    assert list(tmp_path.iterdir()) == []


def test_every_way_of_running_a_scenario_goes_through_the_one_function(tmp_path, monkeypatch):
    calls: list[dict] = []

    def spy(s, **options):
        calls.append({"scenario": s.name, **options})
        return run_scenario(s, **options)

    monkeypatch.setattr(gyromj.study, "run_scenario", spy)
    tiny = ["duration=0.05"]

    def reached(companions: bool) -> None:
        assert len(calls) == 1, calls
        assert calls.pop().get("companions", True) is companions  # (its default: with them)

    assert main(["run", "release", "--duration", "0.05", "--out", str(tmp_path / "cli.mcap")]) == 0
    reached(True)
    assert scan(tmp_path / "cli.mcap").closed
    gyromj.run_study(gyromj.load_scenario("release", tiny))
    reached(True)
    gyromj.run(gyromj.load_scenario("release", tiny))
    reached(False)

    from gyromj.sweep import execute, plan

    point = plan("release", {"vehicle.speed": ["5.0"]}, 1, tiny)[0]  # a sweep's point, as its worker runs it
    record = execute(point.scenario.model_dump(by_alias=True), str(tmp_path / "point.mcap"))
    assert record["status"] == "ok", record
    reached(False)
    assert scan(tmp_path / "point.mcap").closed

    summary, error, _ = gyromj.study._companion(point.scenario.model_dump(by_alias=True), None, "", False)
    assert error is None and summary is not None
    reached(False)

    from gyromj.controllers.feedback import load_weights
    from gyromj.model import build
    from gyromj.tuning import evaluate

    s = gyromj.load_scenario("release", tiny)
    q, r, _ = load_weights(build(s))
    evaluate(s, q, r, seed=1)
    reached(False)


def _calls_and_constructions(path: Path) -> set[str]:
    """What a module does of the run loop and the log: 'loop' if it imports gyromj.simulate's loop,
    'McapLog' if it constructs a log."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module == "gyromj.simulate":
            if any(a.name == "loop" for a in node.names):
                found.add("loop")
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "McapLog":
            found.add("McapLog")
    return found


def test_only_the_entry_point_runs_the_loop_and_opens_logs():
    # bench's breakdown times each component and engine call around the loop itself, and its logged runs
    # measure a log's cost (through gyromj.run, the log an observer in its own context)
    allowed = {"gyromj/study.py": {"loop", "McapLog"}, "gyromj/bench.py": {"loop", "McapLog"}}
    for path in sorted((REPO / "gyromj").rglob("*.py")):
        name = str(path.relative_to(REPO))
        assert _calls_and_constructions(path) <= allowed.get(name, set()), name


def test_a_companion_that_failed_before_writing_names_no_log(tmp_path, monkeypatch):
    def fails(s, **options):
        raise RuntimeError("failed before the first step")

    monkeypatch.setattr(gyromj.study, "run_scenario", fails)
    raw = short().model_dump(by_alias=True)
    summary, error, log = gyromj.study._companion(raw, str(tmp_path / "c.mcap"), "", False)
    assert summary is None and error == "RuntimeError: failed before the first step" and log is None


def _calls(s):
    return {
        "gyromj.run('bump')": (lambda: gyromj.run("bump"), gyromj.ArgumentTypeError, "scenario must be"),
        "run_study(duration=-5)": (lambda: gyromj.run_study(s, duration=-5), gyromj.ConfigError, "duration must be"),
        "run(duration='1')": (lambda: gyromj.run(s, duration="1"), gyromj.ArgumentTypeError, "duration must be"),
        "run(duration=nan)": (lambda: gyromj.run(s, duration=float("nan")), gyromj.ConfigError, "duration must be"),
        "run(observers=None)": (lambda: gyromj.run(s, observers=None), gyromj.ArgumentTypeError, "observers must"),
        "run(observers=[5])": (lambda: gyromj.run(s, observers=[5]), gyromj.ArgumentTypeError, "observers[0] must"),
        "run(controller=5)": (lambda: gyromj.run(s, controller=5), gyromj.ArgumentTypeError, "controller must"),
        "run(stop=5)": (lambda: gyromj.run(s, stop=5), gyromj.ArgumentTypeError, "stop must"),
        "run(scene=scenario)": (lambda: gyromj.run(s, scene=s), gyromj.ArgumentTypeError, "scene must"),
        "run_study(record_pedestal=3)": (lambda: gyromj.run_study(s, record_pedestal=3), gyromj.ArgumentTypeError,
                                          "record_pedestal must"),
        "run_study(force='yes')": (lambda: gyromj.run_study(s, force="yes"), gyromj.ArgumentTypeError, "force must"),
        "load_scenario(5)": (lambda: gyromj.load_scenario(5), gyromj.ArgumentTypeError, "name_or_path must"),
        "load_scenario(overrides='a=1')": (lambda: gyromj.load_scenario("bump", overrides="a=1"),
                                           gyromj.ArgumentTypeError, "overrides must"),
        "build('bump')": (lambda: gyromj.build("bump"), gyromj.ArgumentTypeError, "must be a gyromj.scenario.Scenario"),
        "linearize('x')": (lambda: gyromj.linearize("x"), gyromj.ArgumentTypeError, "scene must"),
        "linearize_platform(None)": (lambda: gyromj.linearize_platform(None), gyromj.ArgumentTypeError, "scene must"),
        "linearize(eps='x')": (lambda: gyromj.linearize(s, eps="x"), gyromj.ArgumentTypeError, "eps must"),
        "linearize(joints=['nope'])": (lambda: gyromj.linearize(s, joints=["nope"]), gyromj.ConfigError,
                                       "joints: 'nope' is not one of the scene's joints"),
        "load_scenario(labels=[1])": (lambda: gyromj.load_scenario("bump", labels=[1]), gyromj.ArgumentTypeError,
                                      "labels must"),
        "summary.part('x')": (lambda: gyromj.RunSummary("x", 0, 0.0, 0.0, 0.0, 0, False).part("x"),
                              gyromj.ArgumentTypeError, "kind must"),
    }  # fmt: skip


@pytest.mark.parametrize("name", list(_calls(None)))
def test_the_api_refuses_a_wrong_argument_naming_it(name):
    # Before: AttributeError or TypeError from deep inside, or (duration=-5) accepted. Now the documented
    # errors, a TypeError for a wrong type and a ValueError for a value out of range, naming the argument.
    call, error, named = _calls(gyromj.load_scenario("bump"))[name]
    with pytest.raises(error) as raised:
        call()
    assert named in str(raised.value)
    assert isinstance(raised.value, TypeError if error is gyromj.ArgumentTypeError else ValueError)
