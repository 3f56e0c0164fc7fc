"""Where a run may write: the output-folder rules, checked before any work, and the lock that holds them.

A results folder is replaced whole when a run finishes, so the folder named by ``--out`` (or the problem's
``output``) may only be one that hhv_nlp wrote before (it holds the marker file :data:`MARKER`), an empty
folder, or a path that does not exist yet. Anything else (a folder of the user's own files, the problem's own
folder, the working directory, a file) is refused before anything is solved. A lock file beside the folder
stops two runs from writing the same folder at once; a lock left by a killed run is taken over.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import shutil
from collections.abc import Iterator
from pathlib import Path

from hhv_nlp import __version__
from hhv_nlp.schema import ProblemError, short

MARKER = ".hhv_nlp_result"  # written into every results and comparison folder
NAME_MAX = 255  # bytes per path component on the usual file systems
# the temporary folder ".NAME.tmp-PID-XXXXXXXX" beside the result needs this much more than NAME itself
SUFFIX_ROOM = 32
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
        limit = NAME_MAX - (SUFFIX_ROOM if part == path.name else 0)
        if len(os.fsencode(part)) > limit:
            raise ProblemError(f"{what}: the name {short(part)} is {len(os.fsencode(part))} bytes long (at most "
                               f"{limit} for this folder name)")
    try:
        resolved = path.resolve()
        exists = path.exists()
    except (OSError, RuntimeError) as exc:  # a symbolic-link loop, among others
        raise ProblemError(f"{what}: {short(text)} cannot be resolved ({short(str(exc))[1:-1]})") from None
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
    if exists or path.is_symlink():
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
        fd = _take_lock(lock, out, what)
    except BaseException:
        _remove_empty(created)
        raise
    try:
        remove_stale_siblings(out)
        yield
    finally:
        with contextlib.suppress(OSError):
            lock.unlink()
        os.close(fd)  # releases the lock
        if not out.exists():
            _remove_empty(created)


def _take_lock(lock: Path, out: Path, what: str) -> int:
    """An exclusive ``flock`` on the lock file; returns its descriptor. The kernel drops the lock when its process
    ends, however it ends, so a lock file left by a killed run is simply taken."""
    for _ in range(10):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o644)
        except OSError as exc:
            raise ProblemError(f"{what}: cannot write in {short(str(out.parent))} ({exc.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.read(fd, 32).decode(errors="replace").strip()
            os.close(fd)
            who = f" (process {holder})" if holder.isdigit() else ""
            raise ProblemError(f"{what}: {short(str(out))} is being written by another hhv-nlp run{who}; wait for it "
                               "to finish or choose another folder") from None
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # the run before removed the file between our open and our lock: lock the new one
            os.close(fd)
            continue
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        return fd
    raise ProblemError(f"{what}: could not take the lock {short(str(lock))}")


def remove_stale_siblings(out: Path) -> None:
    """Remove the temporary and backup folders that runs killed while writing ``out`` left beside it (called
    with the lock held, so no live run owns them). Only the names this module writes are matched, exactly:
    ``.NAME.tmp-PID-XXXXXXXX`` and ``.NAME.old-PID``."""
    name = re.escape(out.name)
    stale = re.compile(rf"\.{name}\.(tmp-[0-9]+-[A-Za-z0-9_]+|old-[0-9]+)")
    for p in out.parent.iterdir():
        if stale.fullmatch(p.name) and p.is_dir() and not p.is_symlink():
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
