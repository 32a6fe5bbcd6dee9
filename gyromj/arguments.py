"""The Python API's argument checks: each raises the project's documented error naming the argument, the
rule and what it got (:class:`gyromj.errors.ArgumentTypeError`, a TypeError, for a wrong type;
:class:`gyromj.errors.ConfigError`, a ValueError, for a value out of range), so that a wrong call fails
at the call, not as an AttributeError deep inside.

Standard library only: the public entry points call these before they import anything heavy.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from gyromj.errors import ArgumentTypeError, ConfigError, echo


def _got(value: Any) -> str:
    return f"{type(value).__name__} {echo(repr(value), 60)}"


def instance(name: str, value: Any, kind: type, hint: str = "") -> Any:
    if not isinstance(value, kind):
        raise ArgumentTypeError(f"{name} must be a {kind.__module__}.{kind.__qualname__}{hint}, got {_got(value)}")
    return value


def optional(name: str, value: Any, kind: type, hint: str = "") -> Any:
    return None if value is None else instance(name, value, kind, hint)


def positive(name: str, value: Any, allow_none: bool = True, unit: str = "") -> float | None:
    """A time, ratio, rate or step: a finite real number > 0 [unit] (or None where the argument may be
    left out)."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ArgumentTypeError(f"{name} must be a number{' of ' + unit if unit else ''}, got {_got(value)}")
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{name} must be finite and greater than 0{f' [{unit}]' if unit else ''}, got {value!r}")
    return float(value)


def seconds(name: str, value: Any) -> float | None:
    """A time [s]: None, or a finite real number > 0."""
    return positive(name, value, unit="s")


def flag(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ArgumentTypeError(f"{name} must be True or False, got {_got(value)}")
    return value


def path(name: str, value: Any) -> Path | None:
    if value is None:
        return None
    if not isinstance(value, (str, os.PathLike)) or (isinstance(value, str) and not value):
        raise ArgumentTypeError(f"{name} must be a file path (str or pathlib.Path), got {_got(value)}")
    return Path(value)


def function(name: str, value: Any) -> Any:
    if value is not None and not callable(value):
        raise ArgumentTypeError(f"{name} must be a function or None, got {_got(value)}")
    return value


def strings(name: str, value: Any, example: str = "['pedestal.mass=400']") -> tuple[str, ...]:
    """A list or tuple of strings (a lone string is refused: it would be read letter by letter)."""
    if isinstance(value, str) or not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise ArgumentTypeError(f"{name} must be a list of strings such as {example}, got {_got(value)}")
    return tuple(value)


def sequence(name: str, value: Any) -> tuple[Any, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
        raise ArgumentTypeError(f"{name} must be a list or tuple, got {_got(value)}")
    return tuple(value)


def not_a_file(path: Path | str) -> str:
    """Why an input path cannot be read as a file ("" when it can): missing, a folder, or a FIFO, socket or
    device (reading a FIFO would wait for a writer)."""
    path = Path(path)
    try:
        if path.is_dir():
            return "is a folder, not a file"
        if path.is_file():
            return ""
        if path.exists():
            return "is not a regular file (a FIFO, socket or device)"
        return "does not exist" if not path.is_symlink() else "is a link to a file that does not exist"
    except OSError as exc:  # a name too long for the file system, a loop of links
        return f"cannot be looked up ({exc.strerror or exc})"
