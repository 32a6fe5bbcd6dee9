"""A command's progress and remarks on standard error: how much of how many is done, the time so far and the time
left at the pace so far (the ETA), for every command that runs longer than a few seconds.

On a terminal the line is rewritten in place; elsewhere (a log file, CI) one line per step is printed.
Standard library only.
"""

from __future__ import annotations

import sys
import time


def on_terminal() -> bool:
    """Whether standard error is a terminal (a progress line is then rewritten in place); False when it
    is closed."""
    return sys.stderr is not None and sys.stderr.isatty()


def eta_text(elapsed_s: float, done: int, total: int) -> str:
    """', about N s left' at the mean pace of the steps done ('' before the first or after the last)."""
    if done <= 0 or done >= total:
        return ""
    return f", about {elapsed_s / done * (total - done):.0f} s left"


class Progress:
    """``progress(done, note="")`` after each step of ``total``: prints ``label: done/total unit, N s,
    about M s left; note``. show=False prints nothing (a worker, a quiet caller); clock: seconds (a test's)."""

    def __init__(self, label: str, total: int, unit: str = "", show: bool = True, clock=time.perf_counter):
        self.label, self.total, self.unit, self.show, self.clock = label, total, unit, show, clock
        self.started = clock()
        self.tty = show and on_terminal()

    def __call__(self, done: int, note: str = "") -> None:
        if not self.show:
            return
        elapsed = self.clock() - self.started
        unit = f" {self.unit}" if self.unit else ""
        line = f"  {self.label}: {done}/{self.total}{unit}, {elapsed:.0f} s{eta_text(elapsed, done, self.total)}"
        line += f"; {note}" if note else ""
        global _line_open
        if self.tty:
            print("\r\x1b[K" + line, end="\n" if done >= self.total else "", file=sys.stderr, flush=True)
            _line_open = done < self.total
        else:
            print(line, file=sys.stderr, flush=True)


_line_open = False  # a terminal's progress line waits for its next step


def end_line() -> None:
    """End a terminal's progress line left open (a command that ends early: its last line then starts on
    a line of its own)."""
    global _line_open
    if _line_open:
        print(file=sys.stderr, flush=True)
        _line_open = False


def note(text: str) -> None:
    """A remark of a command on standard error, indented as the commands' own lines are."""
    print(f"  {text}", file=sys.stderr, flush=True)
