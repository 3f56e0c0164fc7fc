"""The design study's tasks on a ``concurrent.futures`` executor: a process pool by default, the calling process
for one worker, or a Dask cluster (``dask.distributed``, the optional extra ``cluster``; imported only when a
scheduler is given)."""

from __future__ import annotations

import gc
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from contextlib import contextmanager

from hhv_nlp.schema import ProblemError, short

CONNECT_TIMEOUT = "10s"  # how long a connection to a Dask scheduler may take before it counts as unreachable
INSTALL_HINT = 'pip install "hhv_nlp[cluster]"'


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


@contextmanager
def open_executor(workers: int, scheduler=None, timeout: str | None = None) -> Iterator[tuple[Executor | None, str]]:
    """The executor the study's tasks run on, and a description of it for the progress output; shut down on
    leaving.

    ``scheduler``:

    - None: :func:`default_executor` of ``workers`` processes;
    - an address (``tcp://HOST:8786``): a Dask client connected to that scheduler within ``timeout``, and its
      ``get_executor()``; the client is closed on leaving (``timeout`` default :data:`CONNECT_TIMEOUT`);
    - a ``dask.distributed.Client``: its executor; the client is left open (its owner closes it);
    - a Dask cluster object (``LocalCluster`` or any other ``Client`` accepts): a client on it, closed on leaving.

    With a scheduler, ``workers`` is not used: the cluster's workers run the tasks. Raises ProblemError when
    dask.distributed is not installed, the scheduler cannot be reached, or a worker does not run this version of
    hhv_nlp."""
    if scheduler is None:
        ex = default_executor(workers)
        try:
            yield ex, f"{workers} worker processes" if ex is not None else "1 worker (this process)"
        finally:
            if ex is not None:
                ex.shutdown()
        return
    client, owned, where = _dask_client(scheduler, timeout or CONNECT_TIMEOUT)
    try:
        n = _check_workers(client, where)
        ex = client.get_executor(pure=False)  # every submission a task of its own, none merged by its arguments
        try:
            yield ex, f"the Dask cluster at {where} ({n} worker{'s' if n != 1 else ''} connected)"
        finally:
            ex.shutdown(wait=False)  # cancels what is left (nothing, unless the study stopped on an error)
    finally:
        if owned:
            client.close()


def _dask_client(scheduler, timeout: str):
    """(client, whether this function opened it, the scheduler's address) for :func:`open_executor`."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise ProblemError("--scheduler: running on a Dask cluster needs dask.distributed, which is not installed "
                           f"({INSTALL_HINT})") from None
    if isinstance(scheduler, Client):
        return scheduler, False, str(scheduler.scheduler.address)
    if isinstance(scheduler, str):
        try:
            client = Client(scheduler, timeout=timeout, set_as_default=False)
        except ValueError as exc:
            error = (f"--scheduler: {short(scheduler)} is not a scheduler address ({exc}); expected one like "
                     "tcp://HOST:8786")
        except OSError as exc:
            error = f"--scheduler: no Dask scheduler reached at {short(scheduler)} within {timeout} ({exc})"
        else:
            return client, True, scheduler
        # the half-made client is in a reference cycle: released now, while its event loop runs (at the
        # interpreter's exit it would wait 20 s for the loop and print a traceback); so the error is raised here,
        # after the except blocks, whose exception holds the client
        gc.collect()
        raise ProblemError(error)
    client = Client(scheduler, timeout=timeout, set_as_default=False)  # a cluster object
    return client, True, str(client.scheduler.address)


def _hhv_nlp_version() -> str:
    """This package's version, as a worker imports it."""
    from hhv_nlp import __version__

    return __version__


def _check_workers(client, where: str) -> int:
    """The number of workers connected to ``client``'s scheduler, each checked to import this version of
    hhv_nlp (a worker without it would fail every task it is given). Workers that join later are not checked."""
    try:
        got = client.run(_hhv_nlp_version, on_error="return")
    except Exception as exc:  # not one worker's error (those are returned): the scheduler's or the connection's
        raise ProblemError(f"--scheduler: the workers of the Dask cluster at {where} could not be checked "
                           f"({type(exc).__name__}: {exc})") from None
    check_worker_versions(got, where)
    return len(got)


def check_worker_versions(versions: dict, where: str) -> None:
    """Raise ProblemError naming the first worker of ``versions`` (worker address: the version it imports, or the
    exception its import raised) whose hhv_nlp is not this one's."""
    from hhv_nlp import __version__

    for worker, v in versions.items():
        if isinstance(v, BaseException):
            raise ProblemError(f"--scheduler: worker {worker} of the Dask cluster at {where} cannot import hhv_nlp "
                               f"({type(v).__name__}: {v}); every worker needs hhv_nlp {__version__} installed")
        if v != __version__:
            raise ProblemError(f"--scheduler: worker {worker} of the Dask cluster at {where} runs hhv_nlp {v}, "
                               f"this process {__version__}; every worker needs the same version")
