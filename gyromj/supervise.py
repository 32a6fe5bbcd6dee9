"""Child processes that never outlive their parent, and a stop request they can see.

Every process gyromj starts (log writers; companion, sweep, tune, calibration and accuracy workers) calls
:func:`die_with_parent` first (a command it runs: :func:`bound_to_parent`): the kernel kills it when its
parent dies (Linux ``PR_SET_PDEATHSIG``), and a watchdog thread ends it within ``WATCHDOG_S`` if its parent
changes (any platform, and the case where the parent thread that started it, not the parent process,
ended). So a SIGKILLed command leaves no orphan behind.

SIGINT and SIGTERM are the parent's to handle: the children ignore them (a terminal's Ctrl-C reaches
the whole process group) and stop when the parent asks, through :data:`STOP`, an event shared with the
worker processes of a :class:`gyromj.executor.LocalExecutor`.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Callable

WATCHDOG_S = 0.5
PR_SET_PDEATHSIG = 1

# Set in worker processes by worker_init: the parent's request that the runs stop early.
STOP = None
# True while the main thread is in a stretch of start-up that a stop signal may end at once (interruptible)
_INTERRUPTIBLE = False


def _pdeathsig():
    """A function that asks the kernel to SIGKILL the calling process when its parent dies (Linux's prctl,
    resolved here), or None where there is none (the watchdog of die_with_parent then does it)."""
    try:
        import ctypes

        prctl = ctypes.CDLL("libc.so.6", use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    return lambda: prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def die_with_parent(parent: int | None = None) -> None:
    """End this process when its parent dies (call first thing in a child process). parent: the pid
    the parent had when it started this process (so that a parent already gone is noticed)."""
    parent = os.getppid() if parent is None else parent
    bind = _pdeathsig()
    if bind is not None:
        bind()
    if os.getppid() != parent:  # the parent died before the request took effect
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(WATCHDOG_S)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="gyromj-parent-watchdog", daemon=True).start()


def bound_to_parent() -> Callable[[], None]:
    """The ``preexec_fn`` of a command gyromj runs (subprocess): the kernel kills it when gyromj dies (Linux;
    the command's own children are bound to it in turn). Resolved here, in the parent, with the parent's
    pid: between fork and exec (where a thread cannot be started, nor a library safely loaded) it only
    makes the request and checks that the parent is still there."""
    bind, parent = _pdeathsig(), os.getpid()

    def preexec() -> None:
        if bind is not None:
            bind()
        if os.getppid() != parent:
            os._exit(1)

    return preexec


def ignore_interrupts() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def worker_init(stop_event, parent: int) -> None:
    """Initializer of a local worker process: supervised, deaf to Ctrl-C, and told of stop requests."""
    global STOP
    ignore_interrupts()
    die_with_parent(parent)
    STOP = stop_event


def in_worker() -> bool:
    """Whether this process is a worker of a gyromj.executor.LocalExecutor (worker_init ran here)."""
    return STOP is not None


def stop_requested() -> bool:
    """True once the parent asked the runs of this worker process to stop (False outside workers)."""
    return STOP is not None and STOP.is_set()


@contextlib.contextmanager
def interrupts_held():
    """Hold SIGINT and SIGTERM while a child process is started: delivered right after, so that a
    Ctrl-C never cuts the hand-over of its start-up data (the half-started child would fail loudly)."""
    held = {signal.SIGINT, signal.SIGTERM}
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)


class StopAtStartUp(KeyboardInterrupt):
    """What the command line's signal handler raises inside an :func:`interruptible` stretch: an interrupt
    (a BaseException), so that no ``except Exception`` on its way takes it for a failure of what it cut
    short; gyromj.study.run_scenario turns it into gyromj.errors.Interrupted once it has cleaned up."""


@contextlib.contextmanager
def interruptible():
    """Mark a stretch of start-up that Ctrl-C or SIGTERM may end at once rather than at the next poll:
    computation with nothing open to close (building the scene, designing the controller), or a wait whose
    failure its caller cleans up. The command line's signal handler raises there (:func:`interruptible_now`)."""
    global _INTERRUPTIBLE
    before, _INTERRUPTIBLE = _INTERRUPTIBLE, True
    try:
        yield
    finally:
        _INTERRUPTIBLE = before


def interruptible_now() -> bool:
    return _INTERRUPTIBLE
