"""Ctrl-C and SIGTERM: a run stops where it is, writes nothing and leaves an earlier result intact.

Python raises an exception from a signal handler only while Python code runs. Inside IPOPT, CasADi notices the
pending signal at its next callback and turns it into an ordinary failed solve (status
``NonIpopt_Exception_Thrown``), which a loop of re-solves would take for a failed step and carry on. So the
handler also records the signal, and every solver loop calls :func:`check` after each solve: a recorded signal
raises :class:`Interrupted`, a ``BaseException`` that no ``except Exception`` of a solver swallows.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

_received: int | None = None


class Interrupted(BaseException):  # noqa: N818 - like KeyboardInterrupt, it is not an error of the run
    """The run was stopped by a signal; ``signum`` is SIGINT or SIGTERM."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(signal.Signals(signum).name)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum  # the shell's convention: 130 for SIGINT, 143 for SIGTERM


def _handler(signum, frame) -> None:
    global _received
    _received = signum
    raise Interrupted(signum)


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """Route SIGINT and SIGTERM to :class:`Interrupted` while the block runs (the command line's whole run);
    the previous handlers come back afterwards. Outside the main thread signals cannot be handled: no-op."""
    global _received
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _received = None
    # a signal the parent process ignores (a background job of a script, nohup) stays ignored
    sigs = [s for s in (signal.SIGINT, signal.SIGTERM) if signal.getsignal(s) is not signal.SIG_IGN]
    old = {s: signal.signal(s, _handler) for s in sigs}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def received() -> int | None:
    """The signal received since :func:`handled` began, if any."""
    return _received


def check() -> None:
    """Raise :class:`Interrupted` if a signal arrived (call after every solve and in every long loop;
    a no-op outside :func:`handled`)."""
    if _received is not None:
        raise Interrupted(_received)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back for a few system calls that must not be split (moving a finished results
    folder into place); a signal that arrives meanwhile is delivered when the block ends."""
    sigs = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
