"""Where a run's files go, and what they record of where they came from (provenance).

Every output path of a run is checked before any work starts (:func:`check_output_path`); the default
log is a new file under ``runs/`` (:func:`default_log_path`); companion logs sit beside their run's log
(:func:`companion_log_path`).
"""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path


class LogPathError(ValueError):
    """The output path cannot be used (missing folder, not writable, or an existing file)."""


def default_log_path(scenario_name: str, folder: Path = Path("runs")) -> Path:
    """A new, unique file under ``runs/`` named after the scenario and the wall-clock time."""
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"{scenario_name}-{time.strftime('%Y%m%d-%H%M%S')}"
    path = folder / f"{stem}.mcap"
    n = 1
    while path.exists():
        path = folder / f"{stem}-{n}.mcap"
        n += 1
    return path


def check_output_path(path: Path, force: bool) -> None:
    """Refuse a path in a missing folder, an unwritable folder, or an existing file without force."""
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.exists():
        raise LogPathError(f"--out {path}: the folder {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise LogPathError(f"--out {path}: {str(parent)!r} is not a folder")
    if path.is_dir():
        raise LogPathError(f"--out {path}: is a folder, not a file")
    if not os.access(parent, os.W_OK):
        raise LogPathError(f"--out {path}: the folder {str(parent)!r} is not writable")
    if path.exists() and not force:
        raise LogPathError(f"--out {path}: the file exists; pass --force to overwrite it")


def git_commit() -> str:
    """The commit of the package's source tree when it is a git checkout, else 'unknown'."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
        return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def companion_log_path(primary: Path, label: str) -> Path:
    """The log of a companion run (``seed3``, ``control-off``) beside its primary run's log."""
    return primary.with_name(f"{primary.stem}.{label}{primary.suffix}")
