"""Where a run may write: the output-folder rules, checked before any work, and the lock that holds them.

A results folder is replaced whole when a run finishes, so the folder named by ``--out`` (or the problem's
``output``) may only be one that hhv_nlp wrote before (it holds the marker file :data:`MARKER`), an empty
folder, or a path that does not exist yet. Anything else (a folder of the user's own files, the problem's own
folder, the working directory, a file) is refused before anything is solved. A lock file beside the folder
stops two runs from writing the same folder at once; a lock left by a killed run is taken over.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from hhv_nlp import __version__
from hhv_nlp.schema import ProblemError, short

MARKER = ".hhv_nlp_result"  # written into every results and comparison folder
NAME_MAX = 255  # bytes per path component on the usual file systems
PATH_MAX = 4096


def write_marker(folder: Path, kind: str) -> None:
    """Mark ``folder`` as written by hhv_nlp (``kind``: the task or 'compare'), so a later run may replace it."""
    (folder / MARKER).write_text(json.dumps({"written_by": "hhv_nlp", "version": __version__, "kind": kind}) + "\n")


def is_result_folder(folder: Path) -> bool:
    """True if ``folder`` holds an hhv_nlp result: the marker file, or (folders written before the marker
    existed) a summary.json whose ``versions`` name hhv_nlp."""
    if (folder / MARKER).is_file():
        return True
    summary = folder / "summary.json"
    if not summary.is_file():
        return False
    try:
        data = json.loads(summary.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and isinstance(data.get("versions"), dict) and "hhv_nlp" in data["versions"]


def check_output_path(out: str | Path, what: str, protect: tuple[Path, ...] = ()) -> Path:
    """Validate an output folder before any work; returns it as a Path or raises :class:`ProblemError`.

    ``what`` names the setting in messages ('--out', or 'file.yaml: key output'); ``protect``: files that must
    not lie inside the folder (the problem file, its cycle), since the folder is replaced whole.
    """
    text = str(out)
    if not text.strip():
        raise ProblemError(f"{what}: expected a folder name, got an empty string")
    if "\x00" in text:
        raise ProblemError(f"{what}: the folder name {short(text)} contains a NUL character")
    if len(os.fsencode(text)) > PATH_MAX:
        raise ProblemError(f"{what}: the folder name is {len(os.fsencode(text))} bytes long (at most {PATH_MAX})")
    path = Path(text)
    for part in path.parts:
        if len(os.fsencode(part)) > NAME_MAX:
            raise ProblemError(f"{what}: the name {short(part)} is {len(os.fsencode(part))} bytes long (at most "
                               f"{NAME_MAX} per folder name)")
    resolved = path.resolve()
    if path.name in ("", ".", "..") or resolved == Path(resolved.anchor):
        raise ProblemError(f"{what}: {short(text)} is not a folder a run may replace (name a new or a results "
                           "folder)")
    cwd = Path.cwd().resolve()
    if resolved == cwd or resolved in cwd.parents:
        raise ProblemError(f"{what}: {short(text)} is the working folder or holds it; a results folder is "
                           "replaced whole (name a new or a results folder)")
    for f in protect:
        f = Path(f).resolve()
        if resolved == f or resolved in f.parents:
            raise ProblemError(f"{what}: {short(text)} holds {f.name}, which the run reads; a results folder is "
                               "replaced whole (name a new or a results folder)")
    if path.exists() or path.is_symlink():
        if not path.is_dir() or path.is_symlink():
            raise ProblemError(f"{what}: {short(text)} exists and is not a folder")
        if any(path.iterdir()) and not is_result_folder(path):
            raise ProblemError(f"{what}: {short(text)} is a folder that holds no hhv_nlp result; a results folder "
                               "is replaced whole, so only an empty folder or an earlier result may be named")
    # the nearest existing ancestor must be a folder we can write in
    parent = path.parent if str(path.parent) else Path(".")
    probe = parent
    while not probe.exists():
        if probe.is_symlink():
            raise ProblemError(f"{what}: {short(str(probe))} is a broken link")
        probe = probe.parent
    if not probe.is_dir():
        raise ProblemError(f"{what}: {short(str(probe))} is a file, so {short(text)} cannot be created inside it")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ProblemError(f"{what}: no permission to write in {short(str(probe))}")
    return path


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def lock_path(out: Path) -> Path:
    return out.parent / f".{out.name}.lock"


@contextlib.contextmanager
def output_lock(out: Path, what: str) -> Iterator[None]:
    """Hold the lock on ``out`` for the whole run: the parent folders are created (and removed again if the run
    writes nothing), a second run on the same folder is refused, and temporary folders left by killed runs are
    removed."""
    out = Path(out)
    created: list[Path] = []
    p = out.parent
    while not p.exists():
        created.append(p)
        p = p.parent
    try:
        for d in reversed(created):
            d.mkdir()
    except OSError as exc:
        _remove_empty(created)
        raise ProblemError(f"{what}: cannot create {short(str(out.parent))} ({exc.strerror})") from None
    lock = lock_path(out)
    try:
        _take_lock(lock, out, what)
    except BaseException:
        _remove_empty(created)
        raise
    try:
        remove_stale_siblings(out)
        yield
    finally:
        with contextlib.suppress(OSError):
            lock.unlink()
        if not out.exists():
            _remove_empty(created)


def _take_lock(lock: Path, out: Path, what: str) -> None:
    for _ in range(3):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(lock.read_text().strip() or 0)
            except (OSError, ValueError):
                pid = 0
            if pid and _pid_alive(pid) and pid != os.getpid():
                raise ProblemError(f"{what}: {short(str(out))} is being written by another hhv-nlp run (process "
                                   f"{pid}); wait for it to finish or choose another folder") from None
            with contextlib.suppress(OSError):
                lock.unlink()  # left by a run that was killed
            continue
        except OSError as exc:
            raise ProblemError(f"{what}: cannot write in {short(str(out.parent))} ({exc.strerror})") from None
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{os.getpid()}\n")
        return
    raise ProblemError(f"{what}: could not take the lock {short(str(lock))}")


def remove_stale_siblings(out: Path) -> None:
    """Remove the temporary and backup folders that runs killed while writing ``out`` left beside it (called
    with the lock held, so no live run owns them)."""
    for pattern in (f".{out.name}.tmp-*", f".{out.name}.old-*"):
        for p in out.parent.glob(pattern):
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)


def _remove_empty(folders: list[Path]) -> None:
    for d in folders:  # innermost first
        with contextlib.suppress(OSError):
            d.rmdir()


def apply_umask(folder: Path) -> None:
    """Give a finished folder (made by ``tempfile.mkdtemp`` with mode 0700) the permissions of the umask."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(folder, 0o777 & ~mask)
