"""One result type for every task: summary.json, timeseries.csv, figures; atomic writing; loading.

A results folder is written to a temporary sibling folder and moved into place only when complete, so an
interrupted or failed run never leaves a half-written folder and never destroys an earlier one.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from hhv_nlp.interrupts import Interrupted, deferred
from hhv_nlp.output_folder import apply_umask, write_marker


@dataclass
class Results:
    task: str
    problem_name: str
    summary: dict
    timeseries: pd.DataFrame | None = None
    extra_tables: dict[str, pd.DataFrame] = field(default_factory=dict)

    def full_summary(self, meta: dict | None = None) -> dict:
        out = {"task": self.task, "problem": self.problem_name}
        out.update(self.summary)
        if meta:
            out.update(meta)
        return out


def write_results(results: Results, out_dir: Path, meta: dict,
                  figures: Callable[[Results, Path], list[str]] | None = None) -> Path:
    """Write summary.json, timeseries.csv and figures into ``out_dir`` atomically; returns ``out_dir``.

    The caller checks ``out_dir`` first (:func:`hhv_nlp.output_folder.check_output_path`): it is replaced whole.
    """
    out_dir = Path(out_dir)
    with staged_folder(out_dir, results.task) as tmp:
        summary = results.full_summary(meta)
        figs: list[str] = []
        if results.timeseries is not None:
            results.timeseries.to_csv(tmp / "timeseries.csv", index=False, float_format="%.6g")
        for name, table in results.extra_tables.items():
            table.to_csv(tmp / f"{name}.csv", index=False, float_format="%.6g")
        if figures is not None:
            figs = figures(results, tmp)
        summary["figures"] = figs
        (tmp / "summary.json").write_text(json_text(summary))
    return out_dir


@contextlib.contextmanager
def staged_folder(out_dir: Path, kind: str) -> Iterator[Path]:
    """A hidden temporary sibling of ``out_dir`` to write into; when the block ends it gets the marker (``kind``:
    the task or 'compare') and the umask's permissions and replaces ``out_dir`` whole. If the block fails, it is
    removed and ``out_dir`` stays as it was. Its name, ``.NAME.tmp-PID-XXXXXXXX``, is the one
    :func:`hhv_nlp.output_folder.remove_stale_siblings` cleans up after a killed run."""
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-{os.getpid()}-", dir=out_dir.parent))
    try:
        yield tmp
        write_marker(tmp, kind)
        apply_umask(tmp)
        install_folder(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def install_folder(tmp: Path, out_dir: Path) -> None:
    """Move the finished folder ``tmp`` to ``out_dir``, replacing an earlier one; a signal cannot split it, and
    two processes installing into the same parent folder take turns (a lock on the parent folder)."""
    import fcntl

    parent_fd = os.open(out_dir.parent, os.O_RDONLY)
    done = False
    try:
        fcntl.flock(parent_fd, fcntl.LOCK_EX)
        with deferred():
            _swap(tmp, out_dir)
            done = True
    except Interrupted:
        # a signal held back during the move is delivered as the block ends: the new result is in place by then,
        # so the run has finished and is reported as written (stopping now would undo nothing)
        if not done:
            raise
    finally:
        os.close(parent_fd)  # releases the lock


def _swap(tmp: Path, out_dir: Path) -> None:
    backup = None
    if out_dir.exists():
        backup = out_dir.with_name(f".{out_dir.name}.old-{os.getpid()}")
        if backup.exists():
            shutil.rmtree(backup)
        os.replace(out_dir, backup)
    try:
        os.replace(tmp, out_dir)
    except BaseException:
        if backup is not None:
            os.replace(backup, out_dir)
        raise
    if backup is not None:
        shutil.rmtree(backup, ignore_errors=True)


def json_text(data: dict) -> str:
    """Strict JSON (no NaN or Infinity, which JSON does not have: such a value is written as null)."""
    return json.dumps(_finite(data), indent=2, default=_json_default, allow_nan=False) + "\n"


def _finite(o):
    import math

    import numpy as np

    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, np.ndarray):
        return _finite(o.tolist())
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(o) else None
    return o


def _json_default(o):
    import numpy as np

    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o)}")


def load_results(folder: Path) -> Results:
    folder = Path(folder)
    summary = json.loads((folder / "summary.json").read_text())
    ts_path = folder / "timeseries.csv"
    ts = pd.read_csv(ts_path) if ts_path.exists() else None
    return Results(summary.get("task", ""), summary.get("problem", ""), summary, ts)
