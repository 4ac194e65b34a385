"""SIGINT and SIGTERM: never inside an FMI call, always a clean stop.

A signal handler that raises (Python's default KeyboardInterrupt) can fire inside an FMU's
own Python code (a pythonfmu ``doStep``), which then reports fmi2Fatal, and SIGTERM's default
action kills the process without freeing the FMUs or removing their temporary folder. So:

- outside a run (:func:`handled`, installed by the CLI for its whole life) both signals raise
  :class:`Interrupted` (a KeyboardInterrupt) at once: nothing is loaded yet, the CLI exits 130
  (SIGINT) or 143 (SIGTERM);
- while FMUs are loaded (:func:`deferred`, from before instantiation until the outputs are
  written) a signal only records itself; the master asks :func:`pending` between steps and
  stops there like after a failure (FMUs terminated and freed, partial results and
  ``summary.json`` written, the run marked interrupted). A *second* signal while one is pending
  raises :class:`Interrupted` at once: the way out of an FMU that hangs, without the clean-up
  guarantee.

Only the main thread may install handlers; elsewhere (a Dask worker thread) these context
managers do nothing and the caller's own handling applies.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType

#: Signals handled, and the exit status of each (128 + the signal number).
HANDLED = (signal.SIGINT, signal.SIGTERM)
EXIT_STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143}

_pending: list[int] = []
_deferring = [False]
_consumed = [False]
_last: list[int] = []


class Interrupted(KeyboardInterrupt):
    """Raised for SIGINT or SIGTERM outside a run (or for a second signal during one).

    Attributes
    ----------
    signum : int
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def name(signum: int) -> str:
    """``"SIGINT"``, ``"SIGTERM"``."""
    return signal.Signals(signum).name


def exit_status(signum: int | None) -> int:
    """130 for SIGINT (and an unknown interruption), 143 for SIGTERM."""
    return EXIT_STATUS.get(signum, 130) if signum is not None else 130


def pending() -> int | None:
    """The signal received while deferring and not yet acted on, or None."""
    return _pending[0] if _pending and not _consumed[0] else None


def consume() -> int | None:
    """Take the pending signal (the master stops the run for it); returns it or None."""
    signum = pending()
    if signum is not None:
        _consumed[0] = True
    return signum


def last() -> int | None:
    """The last SIGINT/SIGTERM this process's handler received (for the exit status)."""
    return _last[-1] if _last else None


def _handler(signum: int, _frame: FrameType | None) -> None:
    _last[:] = [signum]
    if _deferring[0] and not _pending:
        _pending.append(signum)
        return
    raise Interrupted(signum)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """Install the handler for SIGINT and SIGTERM (restoring the previous ones on exit)."""
    if not _main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handler) for s in HANDLED}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Record SIGINT/SIGTERM instead of raising, for the time FMUs are loaded.

    :func:`pending` tells whether one arrived; the master :func:`consume` s it and stops. A
    signal nobody consumed (it came after the last step) raises :class:`Interrupted` when the
    block ends, i.e. after the outputs were written. Nested use is allowed (the outermost
    clears the record at its end).
    """
    if not _main_thread():
        yield
        return
    outer = not _deferring[0]
    with handled():
        _deferring[0] = True
        if outer:
            _pending.clear()
            _consumed[0] = False
        try:
            yield
        finally:
            if outer:
                left = pending()
                _deferring[0] = False
                _pending.clear()
                _consumed[0] = False
                if left is not None:
                    raise Interrupted(left)
