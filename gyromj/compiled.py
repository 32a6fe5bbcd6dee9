"""numba for the per-period code: compile a plain function, bind it to a run's arguments, load it early.

After each ``mj_step`` the interpreter runs on cold caches, and numpy's cost per call on a handful of
numbers (1-5 us) outweighs the arithmetic many times over: one compiled call that does a component's
whole period costs about as much as one numpy call. The functions compiled here are written once, as
plain Python on numpy arrays and floats, in the module of the job they do (the control period in
:mod:`gyromj.controllers.period`, the road in :mod:`gyromj.road`, the statistics' rows in
:mod:`gyromj.statistics`, ...): the compiled path *is* that code, and its interpreted run (``.py_func``)
is the reference a test holds it to on random inputs (tests/test_period.py). ``NUMBA_DISABLE_JIT=1`` runs
the same code as plain Python.

Compiled once per machine and cached beside the source (numba's cache: a user-wide folder where that is
read-only, or ``NUMBA_CACHE_DIR``; with none writable, compiled in each process, said once on stderr).
:func:`warm_up` loads every registered kernel before a run's clock starts.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable

import numba

from gyromj.errors import echo
from gyromj.supervise import in_worker

NO_CACHE = (
    "gyromj: numba finds no writable folder to cache the compiled kernels in (set NUMBA_CACHE_DIR to one); "
    "they are compiled in each process (about 6 s)"
)
_no_cache_said = False
# Each kernel a run calls from Python, with a function making arguments of the types a run passes.
_WARM_UP: list[tuple[Callable, Callable[[], tuple]]] = []
WARMED: tuple = ()  # the kernels warm_up loaded (filled by it)


def njit(fn):
    """numba.njit(fn), cached on disk where a folder can be written (numba refuses cache=True where none
    can: a read-only install and home), else compiled in each process. A cache file that cannot be read
    (damaged, truncated, another program's) is compiled again and rewritten (:class:`RepairingCache`)."""
    global _no_cache_said
    try:
        kernel = numba.njit(cache=True)(fn)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        if not _no_cache_said:
            print(NO_CACHE, file=sys.stderr)
            _no_cache_said = True
        return numba.njit(fn)
    if getattr(kernel, "_cache", None) is not None:
        kernel._cache = RepairingCache(kernel._cache)
    return kernel


BAD_CACHE = "gyromj: a compiled kernel's cache file could not be read ({reason}): it is compiled again and rewritten"
_bad_cache_said = False


class RepairingCache:
    """numba's on-disk cache of one kernel, where a file it cannot read is not a failure of the run: the
    kernel's index is emptied (numba's own flush), so the kernel is compiled and saved afresh; said once
    on stderr. numba's cache raised the unpickler's error from deep inside the first call before."""

    def __init__(self, cache):
        self._cache = cache

    def _repair(self, exc: Exception) -> None:
        global _bad_cache_said
        with contextlib.suppress(Exception):  # an index that cannot even be rewritten: compiled in memory
            self._cache.flush()
        if not _bad_cache_said and not in_worker():
            print(BAD_CACHE.format(reason=echo(f"{type(exc).__name__}: {exc}", 120)), file=sys.stderr)
            _bad_cache_said = True

    def load_overload(self, sig, target_context):
        try:
            return self._cache.load_overload(sig, target_context)
        except Exception as exc:  # noqa: BLE001 - pickle's errors, EOFError, a foreign file's anything
            self._repair(exc)
            return None  # numba compiles it, and saves it through save_overload

    def save_overload(self, sig, data):
        try:
            return self._cache.save_overload(sig, data)
        except Exception as exc:  # noqa: BLE001 - an index unreadable on saving: emptied, saved once more
            self._repair(exc)
            with contextlib.suppress(Exception):
                self._cache.save_overload(sig, data)

    def __getattr__(self, name: str):
        return getattr(self._cache, name)


def warm_up_with(make_args: Callable[[], tuple]):
    """Register a kernel for :func:`warm_up`, with arguments of the types a run passes (C-contiguous float64
    and int64 arrays, MuJoCo's views, Python floats, ints and bools), so that the code loaded is the code
    the run uses (tests/test_kernels.py checks one signature each after runs)."""

    def register(kernel):
        _WARM_UP.append((kernel, make_args))
        return kernel

    return register


def bind(kernel, *args) -> Callable:
    """kernel's compiled entry point for arguments of these types (compiled if need be): calls skip numba's
    type dispatch, which costs about a microsecond for a tuple of arrays. The caller passes arguments of
    the same types each call (the same arrays, or views of the same dtype and layout). Without the compiler
    (NUMBA_DISABLE_JIT), the function itself."""
    if not hasattr(kernel, "overloads"):
        return kernel
    kernel.compile(tuple(kernel.typeof_pyval(a) for a in args))
    signature = tuple(kernel.typeof_pyval(a) for a in args)
    return kernel.overloads[signature].entry_point


def compiled_already(kernels) -> bool:
    """Whether numba's cache holds an index for each of kernels (a first run on a machine compiles them)."""
    try:
        return all(os.path.exists(k._cache._cache_file._index_path) for k in kernels)
    except AttributeError:  # no cache (NUMBA_DISABLE_JIT, or none writable), or another numba's internals
        return True


def warm_up() -> None:
    """Load (on a machine's first run: compile, saying so on stderr) every registered kernel, so that a run's
    clock and its first periods do not count it."""
    global WARMED
    kernels = [kernel for kernel, _ in _WARM_UP]
    if WARMED == tuple(kernels):
        return
    if not compiled_already(kernels) and not in_worker():  # (said once: by the command, not by its workers)
        print("gyromj: compiling the control period's kernels, once for this machine (about 6 s)", file=sys.stderr)
    for kernel, make_args in _WARM_UP:
        kernel(*make_args())
    WARMED = tuple(kernels)
