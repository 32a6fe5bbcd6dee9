"""The ``gyromj`` command line (the console script ``gyromj``, ``python -m gyromj``).

Exit status: 0 success, 2 bad input (one line naming the field, the rule and the value), 3 the physics
diverged (the message names MuJoCo's warning and the simulated time), 4 an output could not be written
(a full or read-only disk, a full standard output: one line, the partial log kept as FILE.partial),
130 / 143 interrupted by SIGINT / SIGTERM (every log closed), 1 a fault of gyromj itself (one line;
GYROMJ_TRACEBACK=1 for its traceback). The package imports nothing heavy until a subcommand runs.

Its modules: :mod:`gyromj.cli.parser` (every subcommand's options and :func:`main`, the error boundary),
:mod:`gyromj.cli.common` (the exit codes, the one-line-error parser, what the commands share), and the
commands by group: :mod:`gyromj.cli.run`, :mod:`gyromj.cli.inspection` (scenarios, params, info, plot,
export-mjcf, view), :mod:`gyromj.cli.models` (linearize, compare, paper-model), :mod:`gyromj.cli.studies`
(tune, sweep, and the entry into bench, calibrate, accuracy, reproduce: each study's ``add_arguments``
and ``run``). The command line is the top layer: no module of gyromj below it imports it.
"""

import sys

_SHARED = ("EXIT_BAD_INPUT", "EXIT_DIVERGED", "EXIT_INTERRUPTED", "EXIT_WRITE_FAILED", "Parser", "plain")


def main(argv: list[str] | None = None) -> int:
    """The ``gyromj`` command (:func:`gyromj.cli.parser.main`). Everything is imported here, inside the
    error boundary (this package's import is the console script's first step and imports nothing), so
    that Ctrl-C while the commands load is an interruption like any other."""
    import signal

    global _Terminated
    from gyromj.errors import Terminated as _Terminated  # before the handler can need it (no import in a handler)

    previous = signal.getsignal(signal.SIGTERM)
    if previous == signal.SIG_DFL:  # (a program that handles SIGTERM itself keeps its handler)
        try:
            signal.signal(signal.SIGTERM, _terminated)
        except ValueError:  # called from a thread other than the main one: signals stay as they are
            previous = None
    try:
        try:
            from gyromj.cli.parser import main as run_command
        except KeyboardInterrupt as exc:
            name = "SIGTERM" if isinstance(exc, _Terminated) else "SIGINT"
            print(f"gyromj: interrupted by {name} while starting: nothing was done", file=sys.stderr)
            return 128 + (15 if name == "SIGTERM" else 2)  # (signal.SIGTERM, SIGINT: no enum imported here)
        return run_command(argv)
    finally:
        if previous == signal.SIG_DFL:
            signal.signal(signal.SIGTERM, previous)


def _terminated(signum, frame):
    raise _Terminated


def __getattr__(name: str):  # what the commands share, from gyromj.cli.common on first use
    if name in _SHARED:
        from gyromj.cli import common

        return getattr(common, name)
    raise AttributeError(f"module 'gyromj.cli' has no attribute {name!r}")


def make_parser():
    from gyromj.cli.parser import make_parser as every_command

    return every_command()


__all__ = ["EXIT_BAD_INPUT", "EXIT_DIVERGED", "EXIT_INTERRUPTED", "EXIT_WRITE_FAILED", "Parser", "main",
           "make_parser", "plain"]  # fmt: skip
