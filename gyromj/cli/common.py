"""What the command line's modules share: the exit codes, the parser class (one-line errors), and the
helpers every command uses to load its scenario and check its outputs before any work.

Standard library only at module level: ``gyromj --help`` stays quick.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
from pathlib import Path

EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
EXIT_INTERRUPTED = 128 + 2  # SIGINT
EXIT_TERMINATED = 128 + 15  # SIGTERM
EXIT_WRITE_FAILED = 4
EXIT_FAULT = 1  # a fault of gyromj itself (one line; GYROMJ_TRACEBACK=1 for its traceback)


class ShowDefaults(argparse.RawDescriptionHelpFormatter):
    """--help gives each option's default where it has one (not for flags, repeatable options, or where
    the help already says it)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        shown = default not in (None, False, argparse.SUPPRESS) and not isinstance(default, list)
        if shown and "default" not in text and action.option_strings and action.nargs != 0:
            text += " (default: %(default)s)"
        return text


class Parser(argparse.ArgumentParser):
    """argparse with bad options reported as one line (the rule of every gyromj error), exit 2,
    docstring markup (``code``, :mod:`name`) shown as plain text in --help, and the defaults shown."""

    def __init__(self, *args, **kwargs):
        if kwargs.get("description"):
            kwargs["description"] = plain(kwargs["description"])
        kwargs.setdefault("formatter_class", ShowDefaults)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: {message} (see {self.prog} --help)\n")

    def _print_message(self, message: str, file=None) -> None:
        # argparse drops a write error: --help into a full disk exited 0 with nothing written. Standard
        # output's is the command's error (exit 4); standard error's changes nothing (the status says it)
        if not message:
            return
        import sys

        file = file or sys.stderr
        if file is sys.stderr:
            with contextlib.suppress(OSError, AttributeError):
                file.write(message)
        else:
            file.write(message)


def plain(text: str) -> str:
    """Docstring text without its reStructuredText markup."""
    import re

    return re.sub(r":\w+:`([^`]+)`", r"\1", text).replace("``", "")


def flag_overrides(args: argparse.Namespace) -> dict[str, str]:
    """The overrides that --duration and --seed make, each with how a message names it."""
    out = {}
    if getattr(args, "duration", None) is not None:
        out[f"duration={args.duration!r}"] = f"--duration {args.duration:g}"
    if getattr(args, "seed", None) is not None:
        out[f"seed={args.seed!r}"] = f"--seed {args.seed}"
    return out


def scenario_overrides(args: argparse.Namespace) -> list[str]:
    return [*(args.set or []), *flag_overrides(args)]


def load_scenario(args: argparse.Namespace):
    """The scenario a subcommand names, with its --set, --duration and --seed."""
    from gyromj import scenario as scenarios

    return scenarios.load(args.scenario, scenario_overrides(args), flag_overrides(args))


def output_file(path: str, flag: str, args: argparse.Namespace, suffixes: tuple[str, ...] = ()) -> Path:
    """An output file, checked before any work (gyromj.outputs' rule; --force to replace one)."""
    from gyromj.outputs import check_file

    return check_file(path, flag, getattr(args, "force", False), suffixes)


def output_folder(path: str, flag: str, args: argparse.Namespace) -> Path:
    from gyromj.outputs import check_folder

    return check_folder(path, flag, getattr(args, "force", False))


def write_json(path: Path, data: dict, args: argparse.Namespace, complete: bool = True) -> Path:
    """Write a JSON output; an incomplete run's never replaces an existing file (gyromj.outputs.landing).
    Returns where it landed."""
    from gyromj.outputs import write_text

    return write_text(path, json.dumps(data, indent=2, sort_keys=True) + "\n", getattr(args, "force", False), complete)


class StopSignal:
    """Turns SIGINT / SIGTERM into a polite stop of the run loop (the log is then closed properly)."""

    def __init__(self):
        self.received: int | None = None
        self.previous = {}

    def __enter__(self) -> StopSignal:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self.previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        from gyromj.supervise import StopAtStartUp, interruptible_now

        first, self.received = self.received is None, signum
        if first and interruptible_now():  # a start-up stretch that ends at once (gyromj.supervise.interruptible)
            raise StopAtStartUp

    def __call__(self) -> bool:
        return self.received is not None

    def __exit__(self, *exc) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
