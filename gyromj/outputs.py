"""Where a command's files go, by one rule, and what they record of where they came from.

The rule, for every file and folder any command writes:

* checked before any work starts (:func:`check_file`, :func:`check_folder`, :func:`check_distinct`): the
  parent folder exists, is a folder and is writable, the paths of one command are distinct, and an
  existing file or folder is refused unless ``--force``;
* written under a temporary name in the same folder, flushed to disk, and renamed into place only when
  complete (:func:`replacing`, :func:`write_file`, :func:`replacing_folder`): an existing one is replaced
  only on success, and without force a file that appeared meanwhile is never replaced;
* what an interrupted or failed run leaves (its log, its summary, its recording) never replaces an
  existing file, even with force: it lands as ``FILE.partial`` beside it (:func:`landing`);
* a folder output is built as a new folder and its files moved into place: with force, files of the
  same names are replaced and every other file in the folder is left as it is;
* a log is claimed for its whole run (:class:`Claim`, a lock on ``FILE.partial``): a second run writing
  the same path is refused at once.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from gyromj.errors import ConfigError, OutputWriteError, echo

# The --force of every command that writes a folder (replacing_folder)
FORCE_INTO_FOLDER = (
    "write into an existing DIR: its files of the same names replaced once all are complete, no other touched"
)


class LogPathError(ConfigError):
    """An output path cannot be used (missing folder, not writable, an existing file, a clash)."""


def _parent(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


class Appeared(LogPathError):
    """The destination appeared while the command ran: the new output was kept under its temporary name."""


class KeptAside(OutputWriteError):
    """A folder output failed part-way into an existing folder: the files not yet moved are kept in the
    temporary folder the message names."""


def _check_parent(path: Path, flag: str) -> None:
    parent = _parent(path)
    if not parent.exists():
        raise LogPathError(f"{flag} {path}: the folder {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise LogPathError(f"{flag} {path}: {str(parent)!r} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise LogPathError(f"{flag} {path}: the folder {str(parent)!r} is not writable")
    try:  # what access() cannot tell (a read-only or special file system): create a file there
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as exc:
        raise LogPathError(f"{flag} {path}: files cannot be created in {str(parent)!r} ({exc.strerror})") from None


def temporary_path(path: Path) -> Path:
    """Where an output is written before it is complete: ``.NAME.PID.tmp`` beside it (hidden, this
    process's own)."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


# What the temporary names add to an output's name (a pid has at most 7 digits on Linux; "NAME.partial"
# adds less)
TEMPORARY_NAME_EXTRA = len(temporary_path(Path("x")).name) - len("x") - len(str(os.getpid())) + 7


def _check_name(path: Path, flag: str) -> None:
    """A name the file system takes, with room for its temporary names (the system's "File name too long"
    would come only after the run)."""
    try:
        longest = os.pathconf(_parent(path), "PC_NAME_MAX")
    except (OSError, ValueError):
        longest = 255  # (Linux's and macOS's file systems)
    size = len(os.fsencode(path.name))
    if size + TEMPORARY_NAME_EXTRA > longest:
        raise LogPathError(
            f"{flag} {echo(path)}: the name is {size} bytes; this file system takes names of at most {longest}, "
            f"and gyromj needs {TEMPORARY_NAME_EXTRA} of them for the name it writes under first"
        )


def check_file(path: Path | str, flag: str, force: bool = False, suffixes: tuple[str, ...] = ()) -> Path:
    """A file a command will write: refused (LogPathError naming the flag) unless it can be written."""
    if not str(path).strip():
        raise LogPathError(f"{flag}: the path is empty; name a file")
    path = Path(path)
    _check_parent(path, flag)
    _check_name(path, flag)
    if suffixes and path.suffix not in suffixes:
        raise LogPathError(f"{flag} {echo(path)}: must end in {' or '.join(suffixes)}")
    if path.is_dir():
        raise LogPathError(f"{flag} {echo(path)}: is a folder, not a file")
    if path.exists() and not path.is_file():  # never replaced, even with --force: it is not a file gyromj wrote
        raise LogPathError(f"{flag} {echo(path)}: is not a regular file (a FIFO, socket or device); name a file")
    if path.is_symlink() and not path.exists() and not force:  # (exists() follows the link)
        raise LogPathError(
            f"{flag} {echo(path)}: is a link to {echo(os.readlink(path))!r}, which does not exist; pass --force to "
            "replace the link itself (once the new file is complete)"
        )
    if path.exists() and not force:
        raise LogPathError(f"{flag} {path}: the file exists; pass --force to replace it (once the new one is complete)")
    return path


def check_output_path(path: Path, force: bool, flag: str = "--out") -> None:
    """A log's path: check_file, and no partial log of a killed or running run in the way."""
    check_file(path, flag, force)
    partial = partial_path(path)
    if partial.exists() and not force and not Claim.free(partial):
        raise LogPathError(f"{flag} {path}: another run is writing it ({partial.name} is held)")
    if partial.exists() and not force:
        raise LogPathError(
            f"{flag} {path}: {partial.name} is left by a run that was killed (readable with gyromj info); "
            "move it away, or pass --force to replace it"
        )


def check_folder(path: Path | str, flag: str, force: bool = False) -> Path:
    """A folder a command will fill: refused if it exists (unless force; then the command's files are moved
    into it once all are complete, replacing those of the same names only), if it is the current folder
    or one above it, or if it cannot be made."""
    if not str(path).strip():
        raise LogPathError(f"{flag}: the path is empty; name a folder")
    path = Path(path)
    here = Path.cwd().resolve()
    if path.resolve() == here or path.resolve() in here.parents:  # outputs mixed with whatever is there
        raise LogPathError(f"{flag} {path}: is the current folder or holds it; name a folder of its own")
    _check_parent(path, flag)
    _check_name(path, flag)
    if path.exists() and not path.is_dir():
        raise LogPathError(f"{flag} {echo(path)}: exists and is a file, not a folder")
    if path.exists() and not force:
        raise LogPathError(
            f"{flag} {path}: the folder exists; pass --force to write into it (its files of the same names "
            "replaced once the new ones are complete; no other file touched)"
        )
    return path


def check_distinct(paths: dict[str, Path | None]) -> None:
    """The outputs of one command must be different files: {flag: path}."""
    seen: dict[Path, str] = {}
    for flag, path in paths.items():
        if path is None:
            continue
        key = Path(os.path.abspath(path))
        if key in seen:
            raise LogPathError(f"{flag} {path}: is also the path of {seen[key]}; give each output its own file")
        seen[key] = flag


def partial_path(path: Path) -> Path:
    return path.with_name(path.name + ".partial")


def landing(path: Path, complete: bool) -> Path:
    """Where an output lands: FILE, unless the run that made it did not complete and FILE exists, which
    only a complete output replaces (the incomplete one then lands as FILE.partial beside it)."""
    path = Path(path)
    return path if complete or not path.exists() else partial_path(path)


def _sync(path: Path) -> None:
    """Flush a file (or a folder's entries) to disk, so that a rename never publishes an empty file. A
    folder that cannot be flushed (some file systems refuse fsync on a folder) is left to the system."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError:
        if not path.is_dir():
            raise
    finally:
        os.close(fd)


def _appeared(final: Path, temporary: Path) -> str:
    return f"{final}: appeared while this command ran; the new file was kept as {temporary}"


def publish(temporary: Path, final: Path, force: bool) -> None:
    """Rename a complete temporary file into place: replacing only with force; without it a file that
    appeared at final meanwhile is kept, and the new one stays at its temporary name (Appeared)."""
    _sync(temporary)
    if force:
        os.replace(temporary, final)
    else:
        try:
            os.link(temporary, final)  # atomic, and fails if final exists
        except FileExistsError:
            raise Appeared(_appeared(final, temporary)) from None
        except OSError:  # a file system without hard links: rename, after a last check
            if final.exists():
                raise Appeared(_appeared(final, temporary)) from None
            os.rename(temporary, final)
        else:
            temporary.unlink()
    _sync(_parent(final))


@contextlib.contextmanager
def replacing(path: Path, force: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` to write; on success it is published in place of
    ``path``; on failure it is removed and ``path`` is untouched."""
    path = Path(path)
    temporary = temporary_path(path)
    try:
        yield temporary
        publish(temporary, path, force)
    except BaseException as exc:
        if not isinstance(exc, Appeared):  # kept: the message says where
            temporary.unlink(missing_ok=True)
        if isinstance(exc, OSError) and not isinstance(exc, LogPathError):
            raise OutputWriteError(f"{path}: could not be written ({exc.strerror or exc})") from None
        raise


def write_file(path: Path, write: Callable[[Path], object], force: bool = False, complete: bool = True) -> Path:
    """Write one output by the rule: write(temporary) fills a temporary file beside it, which is then
    published at :func:`landing` (path, or path.partial for an incomplete output over an existing file).
    Returns where it landed."""
    path = Path(path)
    try:  # an incomplete output never replaces a file, even one that appears meanwhile: no force for it
        with replacing(path, force and complete) as temporary:
            write(temporary)
        return path
    except Appeared:
        if complete:
            raise
        os.replace(temporary, partial_path(path))  # FILE exists: it lands beside it (its temporary was kept)
        return partial_path(path)


def write_text(path: Path, text: str, force: bool = False, complete: bool = True) -> Path:
    return write_file(path, lambda temporary: temporary.write_text(text), force, complete)


def _same_file(a: Path, b: Path) -> bool:
    with contextlib.suppress(OSError):
        return a.exists() and b.exists() and os.path.samefile(a, b)
    return False


def _move_into(new: Path, folder: Path, keep: tuple[Path, ...] = ()) -> None:
    """Move every file of the folder new into folder (sub-folders made as needed), each replacing only the
    file of its own name; every other file in folder is left as it is. Every target is checked before the
    first move (a file of ``keep``, the command's input, is never replaced); a move that fails leaves the
    files not yet moved in new (KeptAside says so)."""
    sources = sorted(p for p in new.rglob("*") if not p.is_dir())
    for source in sources:
        target = folder / source.relative_to(new)
        if any(_same_file(target, kept) for kept in keep):
            raise KeptAside(f"{target}: is this command's input, which it does not replace; the new files are kept "
                            f"in {new}")  # fmt: skip
        if target.is_dir():
            raise OutputWriteError(f"{target}: is a folder where this command writes a file; move it away")
        for above in target.relative_to(folder).parents:
            if (folder / above).exists() and not (folder / above).is_dir():
                raise OutputWriteError(f"{folder / above}: is a file where this command writes a folder; move it away")
    for source in sources:
        target = folder / source.relative_to(new)
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            _sync(source)
            os.replace(source, target)
        except OSError as exc:
            raise KeptAside(
                f"{target}: could not be written ({exc.strerror or exc}); the files not yet moved are kept in {new}"
            ) from None
    for sub in sorted((p for p in new.rglob("*") if p.is_dir()), reverse=True):
        _sync(folder / sub.relative_to(new))
    _sync(folder)


def _others(folder: Path, written: list[Path]) -> str:
    """What a folder holds beside a command's files, as a sentence ('' when nothing)."""
    mine = {folder / p for p in written}
    others = sorted(p.relative_to(folder) for p in folder.rglob("*") if not p.is_dir() and p not in mine)
    if not others:
        return ""
    named = ", ".join(str(p) for p in others[:3]) + (", ..." if len(others) > 3 else "")
    return (f"{folder}: also holds {len(others)} file{'s' if len(others) > 1 else ''} this command did not write, "
            f"kept as they were ({named})")  # fmt: skip


@contextlib.contextmanager
def replacing_folder(
    path: Path, force: bool = False, tell: Callable[[str], object] | None = None, keep: tuple[Path, ...] = ()
) -> Iterator[Path]:
    """Yield a temporary folder beside ``path`` to fill; on success it becomes ``path``, or, when ``path``
    exists (then only with force), its files are moved into it, replacing the files of the same names
    and no other (a file the command did not write there is never removed; tell(message), if given, is
    told of them, so that old files are not taken for new ones; the files of ``keep``, the command's
    inputs, are never replaced); on failure it is removed."""
    path = Path(path)
    temporary = temporary_path(path)
    shutil.rmtree(temporary, ignore_errors=True)
    temporary.mkdir()
    try:
        yield temporary
        if path.exists():
            if not force:
                raise Appeared(f"{path}: appeared while this command ran; the new one was kept as {temporary}")
            written = [p.relative_to(temporary) for p in temporary.rglob("*") if not p.is_dir()]
            _move_into(temporary, path, tuple(Path(k) for k in keep))
            shutil.rmtree(temporary)  # empty folders by now
            if tell is not None and (others := _others(path, written)):
                tell(others)
        else:
            for sub in [temporary, *(p for p in temporary.rglob("*") if not p.is_dir())]:
                _sync(sub)
            os.rename(temporary, path)
            _sync(_parent(path))
    except BaseException as exc:
        if not isinstance(exc, Appeared | KeptAside):  # (those keep it, and say where)
            shutil.rmtree(temporary, ignore_errors=True)
        if isinstance(exc, OSError) and not isinstance(exc, LogPathError | OutputWriteError):
            raise OutputWriteError(f"{path}: could not be written ({exc.strerror or exc})") from None
        raise


class Claim:
    """Holds ``FILE.partial`` for a run: created if need be and locked (flock) until released, so that a
    second run of the same path is refused while this one writes; its lock dies with the process."""

    def __init__(self, partial: Path, flag: str = "--out"):
        self.path = partial
        try:
            self.fd = os.open(partial, os.O_CREAT | os.O_RDWR, 0o644)
        except OSError as exc:
            raise LogPathError(
                f"{flag} {partial.with_suffix('')}: cannot create {partial.name} ({exc.strerror})"
            ) from None
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self.fd)
            raise LogPathError(f"{flag} {partial.with_suffix('')}: another run is writing it") from None
        os.ftruncate(self.fd, 0)

    @staticmethod
    def free(partial: Path) -> bool:
        try:
            fd = os.open(partial, os.O_RDONLY)
        except OSError:
            return True
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            return False
        finally:
            os.close(fd)

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def default_log_path(scenario_name: str, folder: Path = Path("runs")) -> Path:
    """A new, unique file under ``runs/`` named after the scenario and the wall-clock time (the folder made
    if need be; a file or a dangling link of that name is refused, naming it)."""
    if folder.is_symlink() and not folder.exists() or folder.exists() and not folder.is_dir():
        raise LogPathError(
            f"{folder}: is not a folder, and a run's log goes into the folder {str(folder)!r} unless --out names "
            "a file: move it away, or give --out"
        )
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        why = f"the folder {str(folder)!r} for the run's log cannot be made ({exc.strerror}); give --out"
        raise LogPathError(why) from None
    stem = f"{scenario_name}-{time.strftime('%Y%m%d-%H%M%S')}"
    path = folder / f"{stem}.mcap"
    n = 1
    while path.exists() or partial_path(path).exists():
        path = folder / f"{stem}-{n}.mcap"
        n += 1
    return path


@functools.cache  # (once a process: every log of a command, a comparison's too, records it)
def git_commit() -> str:
    """The commit the running package is, truthfully: its hash when the package's own files are tracked
    files of a git checkout (an editable install, or the clone's root), followed by " (with uncommitted
    changes)" when that checkout's tracked files differ from it; "unknown" for an installed package (a
    wheel in a virtual environment is not the checkout it may lie in) or without git."""
    package = Path(__file__).resolve().parent

    def git(*args: str) -> subprocess.CompletedProcess | None:
        try:
            return subprocess.run(["git", *args], cwd=package, capture_output=True, text=True, timeout=5)
        except (OSError, subprocess.SubprocessError):
            return None

    tracked = git("ls-files", "--error-unmatch", "__init__.py")
    head = git("rev-parse", "HEAD")
    if not (tracked and tracked.returncode == 0 and head and head.returncode == 0 and head.stdout.strip()):
        return "unknown"
    status = git("status", "--porcelain", "--untracked-files=no")
    dirty = status is None or status.returncode != 0 or bool(status.stdout.strip())
    return head.stdout.strip() + (" (with uncommitted changes)" if dirty else "")


def companion_log_path(primary: Path, label: str) -> Path:
    """The log of a companion run (``seed3``, ``control-off``) beside its primary run's log."""
    return primary.with_name(f"{primary.stem}.{label}{primary.suffix}")
