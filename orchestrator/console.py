"""What the command lines share: exit codes, the console log handler, number formatting, the
set-up of a process that runs them (:func:`process_gc`, :func:`single_threaded_blas`).

Used by :mod:`orchestrator.cli` (one scenario) and :mod:`orchestrator.campaign.cli` (a
campaign); neither imports the other's module for these, so the two command lines do not
import each other (the scenario CLI loads the campaign CLI only for ``orchestrate sweep``).
"""

from __future__ import annotations

import atexit
import gc
import logging
import os
import sys

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_SIMULATION, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
EXIT_TERMINATED = 143


def process_gc() -> None:
    """Set up the garbage collector for a process that runs one command line and exits.

    Called by the scenario command line when it is the process's program (``orchestrate.py``,
    the ``orchestrate`` console script, a campaign's run process), never for a call in someone
    else's process (tests, notebooks) nor for the long-lived campaign process (``sweep``).
    Issue 15 (start-up), measured on the project VM:

    * ``gc.freeze()`` now: what is alive here (the imported modules: numpy, pydantic, fmpy, the
      orchestrator) lives until the exit anyway; frozen, the collections that follow (while the
      FMUs import scipy and their cores, during the loop) no longer traverse it;
    * ``gc.freeze()`` again at exit (an ``atexit`` handler; the other handlers, e.g. logging's
      flush and close, run as before): the interpreter's last collections and the freeing of
      the module graph's reference cycles took 60-90 ms of a 1.3 s run; the operating system
      reclaims that memory. Objects not in a cycle are still deallocated (their ``__del__``
      runs); those left in a cycle are not finalised, which Python never promised at exit
      (reference manual, ``object.__del__``): what a run writes is closed before the command
      line returns, and the log files are closed by then too.

    Nothing else changes: the collector stays enabled, with its thresholds.
    """
    gc.freeze()
    atexit.register(gc.freeze)


#: Environment variables by which OpenBLAS takes its thread count (in this order of precedence).
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def single_threaded_blas() -> bool:
    """One thread for the OpenBLAS copies loaded from now on, unless the user chose a number.

    For the same processes as :func:`process_gc`, before the FMUs are instantiated: OpenBLAS
    reads its thread count when it is loaded, which for scipy's own copy is when the
    controller FMU imports ``scipy.linalg`` (numpy's copy, loaded by the orchestrator's
    imports, keeps its threads). Measured on the 2-core VM (issue 15, start-up): the nine
    ``scipy.linalg.expm`` of 10x10 matrices at the controller's construction took 8-12 ms each
    with OpenBLAS's threads when the cores were busy (mostly 11.8-12.0 ms: presumably waiting
    for a worker thread to get a core), 0.04-0.2 ms each with one thread: 90-100 ms of
    such a run; on an idle machine they were fast either way. The FMUs' matrices are at most
    18x18, too small for threads to pay; the values are the same (every shipped scenario
    identical bit for bit against the tree without this). Set ``OPENBLAS_NUM_THREADS`` (or
    ``GOTO_NUM_THREADS``, ``OMP_NUM_THREADS``) to keep another count. Returns whether it set
    the variable.
    """
    if any(name in os.environ for name in BLAS_THREAD_VARIABLES):
        return False
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    return True


class _ShortNames(logging.Formatter):
    """``WARNING plant: message`` for FMU messages, ``WARNING orchestrator: ...`` otherwise."""

    def format(self, record: logging.LogRecord) -> str:
        name = record.name
        short = name.rsplit(".", 1)[-1] if name.startswith("orchestrator.fmu.") else "orchestrator"
        text = record.getMessage()
        if short != "orchestrator" and "\n" in text.strip():
            # an FMU's multi-line message (e.g. a traceback) belongs in its log file
            text = text.strip().splitlines()[0] + f" (more in {short}.log)"
        return f"{record.levelname.lower()}: {short}: {text}"


def _console(level: str, logger_name: str = "orchestrator",
             formatter: logging.Formatter | None = None) -> logging.Handler:
    """A stderr handler at ``level`` on ``logger_name`` (remove it when done)."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setLevel(getattr(logging, level.upper()))
    handler.setFormatter(_ShortNames() if formatter is None else formatter)
    logger = logging.getLogger(logger_name)
    logger.setLevel(logging.DEBUG)
    logger.addHandler(handler)
    return handler


def _fmt(x: object, unit: str = "", digits: int = 3) -> str:
    return "n/a" if x is None else f"{x:.{digits}g}{unit}"
