"""The design study's tasks on a ``concurrent.futures`` executor: a process pool by default, or the calling
process."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed


def run_all(fn: Callable, jobs: list, executor: Executor | None, progress: Callable[[int, int, object], None]):
    """``fn(*job)`` for every job, on ``executor`` (None: in this process, in order), results in the jobs' order;
    ``progress(done, total, result)`` after each."""
    out = [None] * len(jobs)
    if executor is None:
        for i, job in enumerate(jobs):
            out[i] = fn(*job)
            progress(i + 1, len(jobs), out[i])
        return out
    futures = {executor.submit(fn, *job): i for i, job in enumerate(jobs)}
    for n, f in enumerate(as_completed(futures), 1):
        out[futures[f]] = f.result()
        progress(n, len(jobs), out[futures[f]])
    return out


def default_executor(workers: int) -> Executor | None:
    """A process pool of ``workers`` processes (None for 1: in this process)."""
    return ProcessPoolExecutor(max_workers=workers) if workers > 1 else None
