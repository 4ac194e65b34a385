"""Process of one campaign run: ``python -m orchestrator.campaign.child PARENT_PID [--temp DIR]
ARGS...``.

Runs ``orchestrate ARGS...`` (:func:`orchestrator.cli.main`, the same command line as a single
scenario run) and exits with its status. A watchdog thread ends the process when the process
that started it (``PARENT_PID``: the campaign, or a Dask worker) is gone, so a killed campaign
leaves no orphan runs behind; with ``--temp DIR`` (the run's temporary folder) it also removes
that folder, which nobody else would remove after a ``kill -9`` of the campaign.
"""

from __future__ import annotations

import os
import shutil
import sys
import threading
import time

#: Exit status when the parent is gone (128 + SIGKILL, as if killed).
ORPHANED = 137


def _orphaned(parent: int, temp: str | None) -> bool:
    """True (after removing ``temp``) when the process that started this one is gone."""
    if os.getppid() == parent:
        return False
    if temp:
        shutil.rmtree(temp, ignore_errors=True)
    return True


def _watch(parent: int, temp: str | None, period_s: float = 0.5) -> None:
    while True:
        time.sleep(period_s)
        if _orphaned(parent, temp):
            os._exit(ORPHANED)


def main(argv: list[str]) -> int:
    """Start the watchdog, then run the orchestrator's CLI on the remaining arguments.

    Parameters
    ----------
    argv : list of str
        ``[PARENT_PID, ("--temp", DIR,) *orchestrate_args]``.
    """
    parent, rest = int(argv[0]), list(argv[1:])
    temp = None
    if rest[:1] == ["--temp"]:
        temp, rest = rest[1], rest[2:]
    if _orphaned(parent, temp):
        return ORPHANED
    threading.Thread(target=_watch, args=(parent, temp), daemon=True,
                     name="parent-watchdog").start()
    from orchestrator.cli import main as orchestrate
    return orchestrate(rest)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
