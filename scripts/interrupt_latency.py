"""How long a command takes to end after Ctrl-C or SIGTERM, sent at chosen moments of its start-up and run.

Each try starts the command as a terminal does (SIGINT at its default, in its own process group, in a new
empty folder), sends the signal after the delay, and measures the time from the signal to the exit, the
exit status and the lines on standard error. The goal (issue 27): exit 130 / 143 within 2 s with one line,
at any moment. A benchmark, not a test: the time depends on the machine and its load.

    .venv/bin/python scripts/interrupt_latency.py                         # gyromj run (the default), SIGINT
    .venv/bin/python scripts/interrupt_latency.py --signal TERM --delays 0.5,2 -- run battlefield
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GYROMJ = str(Path(sys.executable).with_name("gyromj"))


def _terminal_like() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    os.setpgrp()


def one_try(command: list[str], delay_s: float, sig: signal.Signals) -> tuple[int | None, float, list[str]]:
    """(exit status, seconds from the signal to the exit, standard error's lines); None: still running 60 s on."""
    with tempfile.TemporaryDirectory() as folder:
        proc = subprocess.Popen([GYROMJ, *command], cwd=folder, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                text=True, preexec_fn=_terminal_like)  # fmt: skip
        time.sleep(delay_s)
        sent = time.monotonic()
        proc.send_signal(sig)
        try:
            _, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            _, err = proc.communicate()
            return None, time.monotonic() - sent, err.splitlines()
        return proc.returncode, time.monotonic() - sent, [line for line in err.splitlines() if line.strip()]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--delays", default="0.05,0.3,0.7,1.0,1.5,2.0,3.0,5.0", help="seconds after the start")
    parser.add_argument("--signal", default="INT", choices=("INT", "TERM"))
    parser.add_argument("command", nargs="*", default=["run"], help="the gyromj command (default: run)")
    args = parser.parse_args(argv)
    sig = signal.Signals[f"SIG{args.signal}"]
    print(f"gyromj {' '.join(args.command)}, SIG{args.signal}")
    print(f"{'after [s]':>9}  {'status':>6}  {'exit [s]':>8}  last line of standard error")
    worst = 0.0
    for delay in (float(d) for d in args.delays.split(",")):
        status, seconds, lines = one_try(args.command, delay, sig)
        worst = max(worst, seconds)
        shown = "HUNG" if status is None else str(status)
        print(f"{delay:9.2f}  {shown:>6}  {seconds:8.2f}  {lines[-1] if lines else ''}  ({len(lines)} lines)")
    print(f"slowest exit: {worst:.2f} s after the signal")
    return 0


if __name__ == "__main__":
    sys.exit(main())
