"""A scenario's study: its run together with the companion runs behind its statistics, and its logs.

A scenario's ``[study]`` asks for companions: ``seeds = 5`` runs seeds seed .. seed+4 and reports the
launcher's figures as their mean and spread (the sample standard deviation over the seeds);
``control_off_baseline = true`` runs the same seed with control.mode = none and reports its isolation
beside the closed loop's. The companions run in supervised worker processes (gyromj.executor; they die
with this process and stop when it is asked to stop) while the primary run goes on in the calling
process; each writes its own MCAP log beside the primary's.

:func:`run_scenario` is the one run entry point: a scenario's run with its companions and its logs,
each log's lifecycle a context (:class:`gyromj.mcaplog.McapLog`: written as ``FILE.partial``, published
as FILE only when its run completes). Everything that runs a scenario goes through it: ``gyromj run``
and :func:`run_study` (the run with its companions), :func:`gyromj.run` (one run, no companions), the
companions and sweep points in worker processes (:func:`run_logged`), tuning, compare and the accuracy
study (through :func:`gyromj.run`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gyromj import arguments
from gyromj.outputs import check_file, check_output_path, companion_log_path, partial_path
from gyromj.scenario import Scenario, checked, validate
from gyromj.summary import LogRecord, Part, RunSummary

if TYPE_CHECKING:
    from gyromj.mcaplog import LogOptions
    from gyromj.model import Scene
    from gyromj.simulate import RunResult

CONTROL_OFF = "control-off"
# How long a companion may take to close its log once asked to stop, before it is ended [s].
# 5 s: a companion still building its scene (over 1 s on a slow day of this VM) missed a 1 s grace and
# left its .partial behind (test_sigint_at_start_up, in a clean clone's CI run)
STOP_GRACE_S = 5.0


@dataclass(frozen=True)
class CompanionRecord:
    """One companion run: its seed, its log and its state, or the error that ended it."""

    label: str
    seed: int
    log: LogRecord | None
    error: str | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "seed": self.seed,
            "log": self.log.path if self.log else None,
            "log_state": self.log.state if self.log else None,
            "error": self.error,
        }


@dataclass(frozen=True)
class CompanionFigures(Part):
    """The companion runs of a study, by label."""

    runs: tuple[CompanionRecord, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"companion_runs": {r.label: r.to_dict() for r in self.runs}}


def companions(s: Scenario) -> dict[str, Scenario]:
    """The companion runs a scenario asks for, by label (``seed3``, ``control-off``)."""
    out: dict[str, Scenario] = {}
    for k in range(1, s.study.seeds):
        out[f"seed{s.seed + k}"] = s.model_copy(update={"seed": s.seed + k})
    if s.study.control_off_baseline and s.control.mode != "none":
        out[CONTROL_OFF] = s.model_copy(update={"control": s.control.model_copy(update={"mode": "none"})})
    return out


def companion_logs(s: Scenario, log: LogOptions | None) -> dict[str, Path]:
    """Where each companion run logs, beside the primary's log: none without one, nor unless its
    options ask for them (``LogOptions.companions``)."""
    if log is None or not log.companions:
        return {}
    return {label: companion_log_path(Path(log.path), label) for label in companions(s)}


def run_logged(
    raw: dict[str, Any], log_path: str | None, source: str, force: bool, duration: float | None = None
) -> RunSummary:
    """Validate a dumped scenario, run it through :func:`run_scenario` (no companions; logged to log_path
    when given) and return its summary: the unit of work that companion runs and sweeps send to worker
    processes. duration: run it that long [s] instead of its own. It stops early, its log closed, when
    the parent asks (gyromj.supervise)."""
    from gyromj.errors import Interrupted
    from gyromj.mcaplog import LogOptions
    from gyromj.supervise import stop_requested

    log = LogOptions(Path(log_path), source, force=force) if log_path else None
    try:
        return run_scenario(validate(raw), companions=False, log=log, duration=duration, stop=stop_requested).summary
    except Interrupted:  # (a worker's own words: its parent says whether the whole run was interrupted)
        raise Interrupted("stopped before its run began: nothing was written") from None


def _companion(raw: dict[str, Any], log_path: str | None, source: str, force: bool, duration: float | None = None):
    """run_logged in a worker, its failure returned rather than raised: (summary, error, log)."""
    from gyromj.errors import Interrupted, PhysicsError

    try:
        summary = run_logged(raw, log_path, source, force, duration)
        return summary, None, summary.log
    except PhysicsError as exc:
        return None, f"PhysicsError: {exc}", LogRecord(log_path, "diverged") if log_path else None
    except Interrupted as exc:
        return None, str(exc), None
    except Exception as exc:  # one failed companion does not lose the others
        # (one that failed before its first step wrote no log: McapLog's context removed it)
        written = log_path and (Path(log_path).exists() or partial_path(Path(log_path)).exists())
        return None, f"{type(exc).__name__}: {exc}", LogRecord(log_path, "failed") if written else None


class Companions:
    """Starts the companion runs on supervised local worker processes and gathers their outcomes; as a
    context, an exception in its block ends them at once (:meth:`cancel`). enabled=False: none at all;
    duration: run them that long [s] instead of their scenario's duration."""

    def __init__(
        self, s: Scenario, primary_log: LogOptions | None, *, enabled: bool = True, duration: float | None = None
    ):
        from gyromj.executor import LocalExecutor

        self.runs = companions(s) if enabled else {}
        logs = companion_logs(s, primary_log) if enabled else {}
        source = primary_log.scenario_source if primary_log else ""
        force = primary_log.force if primary_log else False
        self.paths = {label: logs.get(label) for label in self.runs}
        self.futures: dict[str, Any] = {}
        self.executor = None
        if not self.runs:
            return
        self.executor = LocalExecutor(min(len(self.runs), os.cpu_count() or 1))
        for label, c in self.runs.items():
            path = self.paths[label]
            raw = c.model_copy(update={"sim": c.sim.model_copy(update={"progress": False})}).model_dump(by_alias=True)
            text = source + f"\n# companion run {label}: seed {c.seed}, control.mode {c.control.mode}\n"
            self.futures[label] = self.executor.submit(
                _companion, raw, str(path) if path else None, text, force, duration
            )

    def __enter__(self) -> Companions:
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        if exc is not None:
            self.cancel()
        return False

    def cancel(self) -> None:
        """End the companions at once (their logs are left as a crash leaves them)."""
        if self.executor is not None:
            self.executor.close(cancel=True)
            self.executor = None

    def gather(self, stop: Callable[[], bool] | None = None, stopping: bool = False) -> dict[str, tuple]:
        """Each companion's (summary, error, log). stopping, or stop() turning True while they run: ask
        them to stop early (they close their logs), and end any still running STOP_GRACE_S later."""
        if self.executor is None:
            return {}
        deadline = None
        while not all(f.done() for f in self.futures.values()):
            if deadline is None and (stopping or (stop is not None and stop())):
                self.executor.request_stop()
                deadline = time.monotonic() + STOP_GRACE_S
            if deadline is not None and time.monotonic() > deadline:
                break
            time.sleep(0.02)
        results = {}
        for label, future in self.futures.items():
            path = self.paths[label]
            if future.done() and not future.cancelled() and future.exception() is None:
                results[label] = future.result()
            else:
                failed = LogRecord(str(path), "failed") if path else None
                error = f"worker failed: {future.exception()}" if future.done() else "ended: it did not stop in time"
                results[label] = (None, error, failed)
        self.executor.close(cancel=not all(f.done() for f in self.futures.values()))
        self.executor = None
        return results


def merge(s: Scenario, primary: RunSummary, results: Mapping[str, tuple]) -> RunSummary:
    """The primary summary with the companions' figures folded in (see the module's docstring)."""
    from gyromj.statistics import LauncherFigures, StabilisationFigures

    seeds = {label: c.seed for label, c in companions(s).items()}
    records = tuple(CompanionRecord(label, seeds[label], log, error) for label, (_, error, log) in results.items())
    out = primary.with_part(CompanionFigures(records))
    launcher = primary.part(LauncherFigures)
    if launcher is not None:
        runs = [primary] + [r for label, (r, _, _) in results.items() if label != CONTROL_OFF and r is not None]
        figures = [r.part(LauncherFigures) for r in runs]
        per_seed = {str(r.seed): dict(f.sigma) for r, f in zip(runs, figures)}
        mean: dict[str, float | None] = {}
        spread: dict[str, float | None] = {}
        for key in launcher.sigma:
            values = [f.sigma[key] for f in figures]
            measured = all(v is not None for v in values)
            mean[key] = float(np.mean(values)) if measured else None
            spread[key] = float(np.std(values, ddof=1)) if measured and len(values) > 1 else None
        out = out.with_part(dataclasses.replace(launcher, sigma=mean, spread=spread, per_seed=per_seed))
    off_summary, off_error, _ = results.get(CONTROL_OFF, (None, None, None))
    stabilisation = primary.part(StabilisationFigures)
    if off_summary is not None and stabilisation is not None:
        off = off_summary.part(StabilisationFigures)
        out = out.with_part(dataclasses.replace(stabilisation, control_off=off))
    elif CONTROL_OFF in results and stabilisation is not None:  # asked for, and failed: null, with why
        out = out.with_part(dataclasses.replace(stabilisation, control_off_error=off_error or "no result"))
    return out


def _remove_unstarted(paths: list[Path], existing: set[Path], even_with_data: bool = False) -> None:
    """Remove the logs that companions ended during start-up began: new files (never one that existed
    before the run) that hold no simulated time, or any time with even_with_data."""
    from gyromj.logread import LogReadError, scan

    for path in paths:
        for candidate in (path.with_name(path.name + ".partial"), path):
            if not candidate.exists() or (candidate == path and path in existing):
                continue
            try:
                empty = even_with_data or scan(candidate).duration_s == 0.0
            except (LogReadError, OSError, ValueError):
                empty = True
            if empty:
                candidate.unlink(missing_ok=True)


def run_scenario(
    scenario: Scenario,
    *,
    companions: bool = True,
    log: LogOptions | None = None,
    record_pedestal: Path | None = None,
    force: bool = False,
    pace: float | None = None,
    scene: Scene | None = None,
    controller: object | None = None,
    observers: Sequence[object] = (),
    duration: float | None = None,
    stop: Callable[[], bool] | None = None,
    announce: Callable[[str], None] | None = None,
) -> RunResult:
    """Run a scenario with its companions and its logs: the one run entry point (see the module's
    docstring for who calls it). Returns the RunResult of the primary run (summary, scene, final
    state); with companions its summary has their figures folded in, the summary ``gyromj run`` prints
    (its ``to_dict()`` is the ``--summary-json`` content).

    companions: also run the companions the scenario's ``[study]`` asks for (other seeds, the control-off
    baseline) in worker processes; log: a gyromj.mcaplog.LogOptions for the primary's log (the
    companions log beside it if it asks, LogOptions.companions), None: no logs; record_pedestal: also
    record the pedestal's motion to this .npz file; force: replace an existing record_pedestal file (once
    the run completes; each log says its own, LogOptions.force); pace: hold the primary run to that many
    simulated seconds per wall-clock second (1: real time; None: as fast as it goes); scene: the scenario's
    scene, if already built;
    controller, observers: the primary run's (see gyromj.assembly.assemble); duration: run that long [s]
    (the companions too) instead of scenario.duration, the scenes being the scenario's as given; stop():
    polled once per control period, True ends every run early with its log closed; announce(text):
    told what starts (the command line prints it).

    Every output is checked before any work. Each log is a context (gyromj.mcaplog.McapLog): written as
    ``FILE.partial`` and published as FILE when its run completes (an existing FILE replaced only with
    force, and only then); a run that diverges, is interrupted or fails closes its log with what was
    simulated, and that log does not replace an existing FILE (it stays ``FILE.partial`` beside it).
    Raises PhysicsError if the primary run diverges (its log closed up to the divergence), and
    gyromj.errors.Interrupted if stop() turned True before the first step (then nothing is written).
    """
    from gyromj.assembly import assemble
    from gyromj.errors import Interrupted, PhysicsError
    from gyromj.mcaplog import LogOptions, McapLog
    from gyromj.model import Scene, build
    from gyromj.simulate import RunResult, loop
    from gyromj.supervise import StopAtStartUp, interruptible

    s = checked(scenario)
    arguments.flag("companions", companions)
    arguments.optional("log", log, LogOptions)
    record_pedestal = arguments.path("record_pedestal", record_pedestal)
    arguments.flag("force", force)
    pace = arguments.positive("pace", pace)
    arguments.optional("scene", scene, Scene, " (gyromj.build(scenario))")
    observers = arguments.sequence("observers", observers)
    duration = arguments.seconds("duration", duration)
    arguments.function("stop", stop)
    arguments.function("announce", announce)
    companion_paths_by_label = companion_logs(s, log) if companions else {}
    companion_paths = list(companion_paths_by_label.values())
    if record_pedestal is not None:  # every output checked before any work
        check_file(record_pedestal, "record_pedestal", force, (".npz",))
    if log is not None:
        check_output_path(Path(log.path), log.force)
        for label, path in companion_paths_by_label.items():
            check_output_path(path, log.force, flag=f"the {label} companion's log (--companion-logs)")
    existing = {p for p in companion_paths if p.exists()}

    def starting() -> None:  # a stop asked for during start-up ends it there
        if stop is not None and stop():
            raise Interrupted("interrupted during start-up, before the run began: nothing was written")

    try:
        # The contexts close in reverse: the companions are ended first, then the primary's log closed
        with contextlib.ExitStack() as contexts:
            with interruptible():  # nothing open yet: a stop ends the start-up at once
                scene = scene or build(s)
            starting()
            primary_log = None
            if log is not None:
                primary_log = contexts.enter_context(McapLog(scene, log))
                if announce and log.live:
                    announce(f"serving live to Foxglove on ws://127.0.0.1:{log.live_port}")
                starting()
            extra = contexts.enter_context(Companions(s, log, enabled=companions, duration=duration))
            if announce and extra.runs:
                announce(f"companion runs in parallel: {', '.join(extra.runs)}")
            starting()
            parts: list[object] = [primary_log] if primary_log else []
            recorder = None
            if record_pedestal is not None:
                from gyromj.excitation import PedestalRecorder

                recorder = PedestalRecorder(scene, Path(record_pedestal))
                parts.append(recorder)
            parts += observers
            if pace is not None:
                from gyromj.components import Pacer

                parts.append(Pacer(pace))
            data = scene.make_data()
            length = s.duration if duration is None else duration
            with interruptible():  # the controller's design: the contexts above close what is open
                components = assemble(scene, duration=length, controller=controller, observers=parts)
            summary = loop(scene, data, components, length, stop)
            if primary_log is not None:
                primary_log.ended(summary)
            results = extra.gather(stop, stopping=summary.interrupted)
            if summary.interrupted and summary.physics_steps == 0:  # stopped before the first step: no files
                raise Interrupted("interrupted during start-up, before the run began: nothing was written")
            if companions:
                summary = merge(s, summary, results)
            pedestal_written = recorder.save(force, complete=not summary.interrupted) if recorder else None
            if primary_log is not None:
                summary = primary_log.finish(summary)
    except PhysicsError:
        raise
    except BaseException as exc:
        # a stop during start-up writes nothing, not even what a companion began before it was ended
        stopped = isinstance(exc, Interrupted | StopAtStartUp)
        _remove_unstarted(companion_paths, existing, even_with_data=stopped)
        if isinstance(exc, StopAtStartUp):
            raise Interrupted("interrupted during start-up, before the run began: nothing was written") from None
        raise
    return RunResult(summary=summary, scene=scene, data=data, pedestal_record=pedestal_written)


def load_kernels() -> None:
    """Load every per-period kernel in this process (on a machine's first run: compile them, saying so once)
    before local worker processes start, which then load them from numba's cache, silently, rather than
    each compiling them at once (gyromj.compiled: a worker does not announce it)."""
    from gyromj import compiled, components, foxscene, road, simulate, statistics  # noqa: F401 (each registers)
    from gyromj.controllers import period  # noqa: F401

    compiled.warm_up()


def run(
    scenario: Scenario,
    *,
    scene: Scene | None = None,
    controller: object | None = None,
    observers: Sequence[object] = (),
    duration: float | None = None,
    stop: Callable[[], bool] | None = None,
) -> RunResult:
    """Run a scenario headless, without its companions (no log unless an observer writes one), and
    return its summary and final state: ``run_scenario(scenario, companions=False, ...)``,
    a one-line wrapper of the one run entry point with no lifecycle of its own (this is ``gyromj.run``).
    See :func:`gyromj.assembly.assemble` for controller and observers; duration: run that long [s] instead of
    scenario.duration (the scene is the scenario's as given); stop(): polled once per control period,
    True ends the run early. Raises PhysicsError if the physics diverges, and gyromj.errors.Interrupted
    if stop() is True before the first step."""
    options = {"scene": scene, "controller": controller, "observers": observers, "duration": duration, "stop": stop}
    return run_scenario(scenario, companions=False, **options)


def run_study(
    scenario: Scenario,
    *,
    duration: float | None = None,
    log: LogOptions | None = None,
    record_pedestal: Path | None = None,
    force: bool = False,
    stop: Callable[[], bool] | None = None,
    announce: Callable[[str], None] | None = None,
) -> RunSummary:
    """Run a scenario with its companion runs and return the summary ``gyromj run`` prints (its
    ``to_dict()`` is the ``--summary-json`` content): ``run_scenario(...).summary``, a wrapper with no
    lifecycle of its own (see :func:`run_scenario` for log, record_pedestal, force, stop and announce).

    duration: overrides scenario.duration [s] (companions too: the scenario's duration itself, which
    the prescribed excitation is scaled over).
    Raises PhysicsError if the primary run diverges (its log closed up to the divergence).
    """
    scenario, duration = checked(scenario), arguments.seconds("duration", duration)
    s = scenario if duration is None else scenario.model_copy(update={"duration": duration})
    options = {"log": log, "record_pedestal": record_pedestal, "force": force, "stop": stop, "announce": announce}
    return run_scenario(s, **options).summary
