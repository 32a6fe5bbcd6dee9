"""Where independent runs execute: local worker processes, or an existing Dask cluster.

``make_executor(workers, cluster)`` returns an object with ``submit(fn, *args) -> future`` (the future
has ``result()``) and ``close()``. Locally it is a process pool (spawned: each worker imports MuJoCo
afresh; no server to start). With ``cluster = "tcp://host:8786"`` it is a ``distributed.Client`` on that
scheduler: the same functions run on the cluster's workers, which need gyromj installed.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from gyromj.supervise import interrupts_held, worker_init


class LocalExecutor:
    """Spawned worker processes on this machine, supervised (gyromj.supervise): they die with this
    process, ignore Ctrl-C, and see ``request_stop()`` through ``gyromj.supervise.stop_requested()``."""

    def __init__(self, workers: int):
        self.workers = workers
        context = multiprocessing.get_context("spawn")
        with interrupts_held():  # the event starts the resource tracker, a child too
            self.stop_event = context.Event()
        self.pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=context, initializer=worker_init, initargs=(self.stop_event, os.getpid())
        )

    def submit(self, fn: Callable, *args: Any):
        with interrupts_held():  # a submit may start a worker process
            return self.pool.submit(fn, *args)

    def map(self, fn: Callable, iterable, progress: Callable[[int], None] | None = None) -> list:
        """[fn(x) for x in iterable] on the workers, in order (a drop-in for a pool's map: scipy's
        ``workers=`` takes it); progress(n) told each time the first n results are in."""
        futures = [self.submit(fn, x) for x in iterable]
        results = []
        for future in futures:
            results.append(future.result())
            if progress is not None:
                progress(len(results))
        return results

    def request_stop(self) -> None:
        """Ask the running tasks to stop early and cleanly (they poll it; their logs are closed)."""
        self.stop_event.set()

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        self.close(cancel=exc is not None)  # an interruption or a failure ends the workers at once
        return False

    def close(self, cancel: bool = False) -> None:
        """Wait for the submitted work; cancel: end the workers at once instead (their work is lost)."""
        if cancel:
            _kill_quietly(list(getattr(self.pool, "_processes", {}).values()))
        self.pool.shutdown(wait=True, cancel_futures=cancel)

    def describe(self) -> str:
        return f"{self.workers} local worker process{'es' if self.workers != 1 else ''}"


def _children(pid: int) -> list[int]:
    """The direct children of a process (Linux's /proc; elsewhere none are found)."""
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError, ValueError):
            found += [int(c) for c in (task / "children").read_text().split()]
    return found


def _kill_quietly(workers: list) -> None:
    """End worker processes and the processes they started, children first, each worker frozen meanwhile:
    a child killed with its worker while it still read its start-up data (a log writer being spawned)
    would otherwise print the truncated pickle's traceback. The children would die with their worker
    anyway (gyromj.supervise); this only orders the deaths."""
    workers = [p for p in workers if p.exitcode is None]  # (a reaped worker's pid may be another's by now)
    frozen = []
    for process in workers:
        with contextlib.suppress(OSError, TypeError):
            os.kill(process.pid, signal.SIGSTOP)
            frozen.append(process)
    for process in frozen:
        for child in _children(process.pid):
            with contextlib.suppress(OSError):
                os.kill(child, signal.SIGKILL)
    for process in workers:
        with contextlib.suppress(OSError):
            process.kill()


class ClusterExecutor:
    """An existing Dask distributed cluster, by its scheduler's address."""

    def __init__(self, address: str, timeout_s: float = 10.0):
        try:
            from distributed import Client
        except ImportError:
            raise ValueError(
                "--cluster needs Dask distributed: pip install 'gyromj[cluster]' (here and on the cluster)"
            ) from None
        try:
            self.client = Client(address, timeout=f"{timeout_s}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ValueError(f"--cluster {address}: cannot reach the scheduler ({exc})") from None
        self.address = address

    def submit(self, fn: Callable, *args: Any):
        return self.client.submit(fn, *args, pure=False)

    def request_stop(self) -> None:
        pass  # a cluster's workers are not this process's children: cancelling their futures ends them

    def close(self, cancel: bool = False) -> None:
        self.client.close()

    def describe(self) -> str:
        workers = len(self.client.scheduler_info().get("workers", {}))
        return f"the Dask cluster at {self.address} ({workers} workers)"


def make_executor(workers: int | None = None, cluster: str | None = None) -> LocalExecutor | ClusterExecutor:
    if cluster:
        return ClusterExecutor(cluster)
    count = workers if workers is not None else (os.cpu_count() or 1)
    if count < 1:
        raise ValueError(f"--workers must be >= 1, got {count}")
    return LocalExecutor(count)
