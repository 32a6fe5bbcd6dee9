"""The command line's parser and its error boundary: every subcommand and its options, and
:func:`main`, which turns every failure into its exit status and one line.

The commands themselves are in the modules of this package by group (:mod:`gyromj.cli.run`,
:mod:`gyromj.cli.inspection`, :mod:`gyromj.cli.models`, :mod:`gyromj.cli.studies`); bench, calibrate,
accuracy and reproduce take their own arguments (each study's ``add_arguments``). Nothing heavy is
imported until a subcommand runs.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from pathlib import Path

from gyromj.cli import inspection, models, run, studies
from gyromj.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_DIVERGED,
    EXIT_FAULT,
    EXIT_INTERRUPTED,
    EXIT_TERMINATED,
    EXIT_WRITE_FAILED,
    Parser,
)
from gyromj.errors import OutputWriteError, PhysicsError, echo


def make_parser() -> argparse.ArgumentParser:
    from gyromj.names import DEFAULT_SCENARIO
    from gyromj.outputs import FORCE_INTO_FOLDER

    parser = Parser(
        prog="gyromj",
        description="Gyro-stabilised platform on the elastic launcher of a self-propelled AA missile system (MuJoCo).",
    )
    parser.add_argument("--version", action="version", version=f"gyromj {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    parser.subcommands = sub.choices  # name -> its parser

    def scenario_args(p: argparse.ArgumentParser, default: str = DEFAULT_SCENARIO) -> None:
        p.add_argument(
            "scenario",
            nargs="?",
            default=default,
            help=f"bundled scenario name or path of a .toml file (default: {default})",
        )
        p.add_argument(
            "--set",
            action="append",
            metavar="KEY=VALUE",
            help="override a parameter by its dotted key, e.g. --set pedestal.mass=450 (repeatable)",
        )

    p = sub.add_parser("run", help="run a scenario headless and print its summary")
    scenario_args(p)
    p.add_argument("--out", metavar="FILE.mcap", help="MCAP log of the run (default: a new file under runs/)")
    p.add_argument("--force", action="store_true",
                   help="replace existing outputs (log, --summary-json, --record-pedestal) once complete")  # fmt: skip
    p.add_argument("--no-log", action="store_true", help="write no MCAP log (benchmarks)")
    p.add_argument("--companion-logs", action="store_true",
                   help="also log each companion run (control-off, extra seeds) beside the run's log (their "
                        "figures are in the summary with or without it)")  # fmt: skip
    p.add_argument(
        "--live",
        action="store_true",
        help="also serve the channels to Foxglove over WebSocket, in real time (see --rate)",
    )
    p.add_argument("--rate", type=float, metavar="X",
                   help="simulated seconds per wall-clock second (default: 1 with --live, as fast as it goes "
                        "without); 0: as fast as it goes")  # fmt: skip
    p.add_argument("--live-port", type=int, default=8765, metavar="PORT",
                   help="port of --live, on 127.0.0.1 only (1024-65535, default 8765)")  # fmt: skip
    p.add_argument(
        "--signal-rate",
        type=float,
        metavar="HZ",
        help="signal logging rate (default 50 Hz, which viewers plot smoothly; 1000, the control rate, for analysis)",
    )
    p.add_argument("--tf-rate", type=float, metavar="HZ", help="transform logging rate (default: 50 Hz)")
    p.add_argument("--magnify", type=float, metavar="X",
                   help="magnification of the platform's and gimbals' deviations in the log's close-up twin "
                        "(default 100: 1 mrad shows as 0.1 rad)")  # fmt: skip
    p.add_argument("--duration", type=float, metavar="S", help="simulated time [s] (default: the scenario's)")
    p.add_argument("--seed", type=int, metavar="N",
                   help="seed of the road and the sensors' noise (default: the scenario's)")  # fmt: skip
    p.add_argument("--summary-json", metavar="FILE", help="write the summary figures to FILE as JSON")
    p.add_argument(
        "--record-pedestal", metavar="FILE.npz", help="record the pedestal's inertial motion (for excitation.source)"
    )
    p.set_defaults(func=run.cmd_run)

    p = sub.add_parser("scenarios", help="list the bundled scenarios")
    p.set_defaults(func=inspection.cmd_scenarios)

    p = sub.add_parser("params", help="print the resolved parameter set with units and sources")
    scenario_args(p)
    p.set_defaults(func=inspection.cmd_params)

    p = sub.add_parser("linearize", help="the engine's linear model of the gyro platform, its LQR and poles")
    scenario_args(p)
    p.add_argument("--out", metavar="FILE.npz|FILE.mat", help="export A, B, E, K, names and the operating point")
    p.add_argument("--bode", metavar="DIR", help="draw the disturbance rejection (base rate to platform rate)")
    p.add_argument("--force", action="store_true", help="replace existing outputs (once the new ones are complete)")
    p.set_defaults(func=models.cmd_linearize)

    p = sub.add_parser("tune", help="search LQR weights on simulated runs, from the paper's initial ones")
    p.add_argument("scenario", help="bundled scenario name or path of a .toml file (a search runs it many times)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a parameter (repeatable)")
    p.add_argument("--duration", type=float, metavar="S",
                   help="simulated time of each evaluation [s] (default: the scenario's)")  # fmt: skip
    p.add_argument("--seeds", default="0", metavar="N,N", help="training seeds (default 0)")
    p.add_argument("--evaluations", type=int, default=60, metavar="N", help="most evaluations (default 60)")
    p.add_argument("--out", metavar="FILE", help="weights file to write (default SCENARIO.weights.toml)")
    p.add_argument(
        "--workers", type=int, metavar="N", help="local worker processes (default: seeds + 1, at most the cores)"
    )
    p.add_argument("--cluster", metavar="ADDRESS", help="evaluate on an existing Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--force", action="store_true", help="replace existing outputs (once the new ones are complete)")
    p.set_defaults(func=studies.cmd_tune, seed=None)

    p = sub.add_parser("sweep", help="run a scenario over a parameter grid and seeds, in parallel; a results table")
    scenario_args(p)
    p.add_argument("--grid", action="append", required=True, metavar="KEY=V1,V2,...",
                   help="values of one key (repeatable)")  # fmt: skip
    p.add_argument("--seeds", type=int, default=1, metavar="N", help="seeds per grid point: seed .. seed+N-1")
    p.add_argument("--out", required=True, metavar="DIR", help="folder of the results table and run records")
    p.add_argument("--logs", action="store_true", help="also write each run's MCAP log under DIR/logs/")
    p.add_argument(
        "--duration", type=float, metavar="S", help="simulated time of each run [s] (default: the scenario's)"
    )
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the cores)")
    p.add_argument("--cluster", metavar="ADDRESS", help="run on an existing Dask scheduler, e.g. tcp://host:8786")
    p.set_defaults(func=studies.cmd_sweep, seed=None)

    p = sub.add_parser("compare", help="the nonlinear scene against the engine's and the paper's linear models")
    scenario_args(p, default="release")
    p.add_argument("--amplitudes", default="0.001,0.01,0.05,0.1", metavar="A1,A2", help="initial displacements [rad]")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the figures and MCAP logs")
    p.add_argument(
        "--duration", type=float, metavar="S", help="simulated time of each run [s] (default: the scenario's)"
    )
    p.add_argument("--summary-json", metavar="FILE", help="write the figures to FILE as JSON")
    p.add_argument("--force", action="store_true", help="replace existing outputs (once the new ones are complete)")
    p.set_defaults(func=models.cmd_compare, seed=None)

    p = sub.add_parser("paper-model", help="the paper's linear model (4.1-4.2) against the engine's, entry by entry")
    scenario_args(p)
    p.add_argument("--summary-json", metavar="FILE", help="write the figures to FILE as JSON")
    p.add_argument("--force", action="store_true", help="replace existing outputs (once the new ones are complete)")
    p.set_defaults(func=models.cmd_paper_model)

    p = sub.add_parser("bench", help="speed against the bare engine, logging overhead, sweep throughput, memory",
                       add_help=False)  # fmt: skip
    p.set_defaults(func=None)  # main() hands its arguments to studies.cmd_bench

    p = sub.add_parser("calibrate", help="the launcher's four figures (paper Figs. 6-7) from its spectra, in a second",
                       add_help=False)  # fmt: skip
    p.set_defaults(func=None)  # main() hands its arguments to studies.cmd_calibrate

    p = sub.add_parser("accuracy", help="the physics timestep by a study: closed-form laws and figures per timestep",
                       add_help=False)  # fmt: skip
    p.set_defaults(func=None)  # main() hands its arguments to studies.cmd_accuracy

    p = sub.add_parser("reproduce", help="every study of the paper and a report (report.md) against its claims",
                       add_help=False)  # fmt: skip
    p.set_defaults(func=None)  # main() hands its arguments to studies.cmd_reproduce

    p = sub.add_parser("info", help="summary of an MCAP log: duration, topics, counts, scenario, closed or not")
    p.add_argument("log", metavar="FILE.mcap", help="a log gyromj wrote (a killed run's FILE.mcap.partial too)")
    p.set_defaults(func=inspection.cmd_info)

    p = sub.add_parser("plot", help="PNG figures of an MCAP log")
    p.add_argument("log", metavar="FILE.mcap", help="a run's log (gyromj run --out; a killed run's .partial too)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the PNG files (created)")
    p.add_argument("--force", action="store_true", help=FORCE_INTO_FOLDER)
    p.set_defaults(func=inspection.cmd_plot)

    p = sub.add_parser("export-mjcf", help="write the resolved scene (numbers, operating point) as one MJCF file")
    scenario_args(p)
    p.add_argument("out", metavar="OUT.xml", help="the MJCF file to write")
    p.add_argument("--force", action="store_true", help="replace an existing OUT.xml (once the new one is complete)")
    p.set_defaults(func=inspection.cmd_export_mjcf)

    p = sub.add_parser("view", help="open MuJoCo's interactive viewer (needs a display)")
    scenario_args(p)
    p.set_defaults(func=inspection.cmd_view)
    return parser


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("gyromj")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


def main(argv: list[str] | None = None) -> int:
    """The error boundary of every subcommand: bad input exits 2 with one line, a divergence 3, a file or
    standard output that cannot be read or written 4, an interruption 128 + the signal (130 for Ctrl-C),
    and a fault of gyromj itself 1 with one line naming it; never a traceback."""
    argv = sys.argv[1:] if argv is None else argv
    command = argv[0] if argv else "gyromj"
    try:
        os.getcwd()
    except FileNotFoundError:  # (every relative path, and the worker processes' start, need it)
        _say("gyromj: the current folder no longer exists (it was deleted); change to one that does")
        return EXIT_BAD_INPUT
    for stream in (sys.stdout, sys.stderr):  # a terminal or file that cannot take a character gets a '?'
        with contextlib.suppress(AttributeError, ValueError, OSError):
            stream.reconfigure(errors="replace")
    stdout, stderr = sys.stdout, sys.stderr
    if stdout is not None:  # None: the process was started with its standard output closed
        sys.stdout = _Guarded(stdout, "standard output")
    if stderr is not None:  # a remark that cannot be written is dropped, not the command's failure
        sys.stderr = _Guarded(stderr, "standard error", drop=True)
    try:
        if command in studies.OWN_PARSERS:  # their own --help: the arguments go to the study whole
            with _engine_heard(command), _warnings_said_once():
                status = studies.OWN_PARSERS[command](argv[1:])
        else:
            parser = make_parser()
            args, extra = parser.parse_known_args(argv)
            if extra:  # named by the subcommand they were given to
                parser.subcommands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
            with _engine_heard(args.command), _warnings_said_once():
                status = args.func(args)
        if sys.stdout is not None:  # a full standard output
            sys.stdout.flush()  # is an error of this command, not of Python's exit
        return status
    except SystemExit:  # --help, --version and argparse's errors: what they printed must reach the stream
        try:
            if sys.stdout is not None:
                sys.stdout.flush()
        except OutputWriteError as exc:
            _drop_standard_output(stdout)
            _say(f"{_who(command)}: {exc}")
            raise SystemExit(EXIT_WRITE_FAILED) from None
        except BrokenPipeError:
            _drop_standard_output(stdout)
        raise
    except ValueError as exc:  # ConfigError and every other bad-input error
        if (stopped := _caused_by_interrupt(exc)) is not None:
            return _interrupted(command, stopped)
        _say(f"{_who(command)}: {exc}")
        return EXIT_BAD_INPUT
    except OverflowError as exc:  # a parameter far out of range (1e300) met arithmetic its range does not allow
        _say(f"{_who(command)}: a value far out of range makes the arithmetic overflow ({_fault(exc)}); "
             "check the values given")  # fmt: skip
        return EXIT_BAD_INPUT
    except PhysicsError as exc:
        _say(f"{_who(command)}: {exc}")
        return EXIT_DIVERGED
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM outside a run's own handling (start-up, imports)
        return _interrupted(command, exc)
    except BrokenPipeError:  # output piped into `head` and the like: the reader has what it wanted
        _drop_standard_output(stdout)
        return 0
    except OutputWriteError as exc:
        _drop_standard_output(stdout)
        _say(f"{_who(command)}: {exc}")
        return EXIT_WRITE_FAILED
    except OSError as exc:
        if not exc.filename:  # an I/O error of no named file is one no command expected: a fault of gyromj
            return _fault_status(command, exc)
        _say(f"{_who(command)}: {exc.filename}: {exc.strerror or exc}")  # a named file that could not be used
        return EXIT_WRITE_FAILED
    except Exception as exc:
        # Ctrl-C while a compiled extension initialises (import mujoco) surfaces as its ImportError
        if (stopped := _caused_by_interrupt(exc)) is not None:
            return _interrupted(command, stopped)
        return _fault_status(command, exc)  # (a RecursionError too: every reader names its own input)
    finally:
        if isinstance(sys.stdout, _Guarded):
            sys.stdout = stdout
        if isinstance(sys.stderr, _Guarded):
            sys.stderr = stderr


def _fault_status(command: str, exc: BaseException) -> int:
    """A fault of gyromj itself: one line naming it, exit 1 (GYROMJ_TRACEBACK=1 raises it instead)."""
    if os.environ.get("GYROMJ_TRACEBACK"):
        raise exc
    _say(f"{_who(command)}: internal error, please report it: {_fault(exc)} (GYROMJ_TRACEBACK=1 shows the traceback)")
    return EXIT_FAULT


class _Guarded:
    """A text stream whose write errors (a full disk, a closed pipe's EIO) are the command's own
    OutputWriteError naming the stream; a closed pipe stays BrokenPipeError (the reader stopped). drop:
    write errors are dropped instead (standard error: a remark that cannot be written fails nothing)."""

    def __init__(self, stream, name: str, drop: bool = False):
        self._stream, self._name, self._drop = stream, name, drop

    def _guard(self, call, *args):
        try:
            return call(*args)
        except OSError as exc:
            if self._drop:  # (standard error: its remarks are not the command's work)
                return None
            if isinstance(exc, BrokenPipeError):
                raise
            raise OutputWriteError(f"{self._name} cannot be written ({exc.strerror or exc})") from None

    def write(self, text: str) -> int:
        return self._guard(self._stream.write, text)

    def flush(self) -> None:
        self._guard(self._stream.flush)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


def _drop_standard_output(stream) -> None:
    """Point the process's standard output at /dev/null, so that Python's own flush at exit does not
    fail again on what the stream still buffers."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stream.fileno())
        os.close(devnull)


def _fault(exc: BaseException) -> str:
    """The exception and the innermost frame that raised it, on one line."""
    import traceback

    frames = traceback.extract_tb(exc.__traceback__)
    where = f" at {Path(frames[-1].filename).name}:{frames[-1].lineno}" if frames else ""
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}{where}" + (f": {echo(text, 200)}" if text else "")


def _caused_by_interrupt(exc: BaseException) -> KeyboardInterrupt | None:
    seen = exc.__cause__ or exc.__context__
    while seen is not None:
        if isinstance(seen, KeyboardInterrupt):
            return seen
        seen = seen.__cause__ or seen.__context__
    return None


def _interrupted(command: str, exc: KeyboardInterrupt) -> int:
    """One line and 128 + the signal: SIGTERM (gyromj.errors.Terminated) or Ctrl-C."""
    from gyromj.errors import Terminated

    if isinstance(exc, Terminated):
        _say(f"{_who(command)}: interrupted by SIGTERM")
        return EXIT_TERMINATED
    _say(f"{_who(command)}: interrupted by SIGINT")
    return EXIT_INTERRUPTED


# The commands that read no model (MuJoCo is not imported for them)
WITHOUT_ENGINE = {"scenarios", "params", "info", "plot"}


def _engine_heard(command: str):
    """MuJoCo's warnings while a command runs: each different one said once on stderr (gyromj.model.
    engine_warnings), none printed raw nor written to MUJOCO_LOG.TXT in the user's folder."""
    if command in WITHOUT_ENGINE:
        return contextlib.nullcontext()
    from gyromj.model import engine_warnings

    return engine_warnings(say=True)


@contextlib.contextmanager
def _warnings_said_once():
    """Python's warnings while a command runs (numpy's overflow on a parameter far out of range, MuJoCo's
    compiler's notes) as one line each, said once, without the source line a user cannot act on."""
    import warnings

    said: set[str] = set()

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        text = f"  {category.__name__}: {' '.join(str(message).split())}"
        if text not in said:
            said.add(text)
            _say(text)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield


def _who(command: str) -> str:
    """How a message names the command: ``gyromj run``, or ``gyromj`` for the program's own options."""
    return "gyromj" if command.startswith("-") or command == "gyromj" else f"gyromj {command}"


def _say(text: str) -> None:
    """The boundary's one line on standard error; a standard error that cannot take it (full, closed) does
    not change the exit status, which then says it all."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        if "gyromj.progress" in sys.modules:  # (a progress line cut short by the error)
            sys.modules["gyromj.progress"].end_line()
        print(echo(text, 1000), file=sys.stderr, flush=True)  # (a message that repeats a huge input: cut)
