"""Process of one campaign run: ``python -m orchestrator.campaign.child PARENT_PID
[--temp DIR]... ARGS...``.

Runs ``orchestrate ARGS...`` (:func:`orchestrator.cli.main`, the same command line as a single
scenario run) and exits with its status. A watchdog thread ends the process when the process
that started it (``PARENT_PID``: the campaign, or a Dask worker) is gone, so a killed campaign
leaves no orphan runs behind; with ``--temp DIR`` (the run's temporary folders: its output
folder when not kept, its TMPDIR with the unpacked FMUs; the option may repeat) it also removes
those folders, which nobody else would remove after a ``kill -9`` of the campaign.
"""

from __future__ import annotations

import os
import shutil
import sys
import threading
import time

#: Exit status when the parent is gone (128 + SIGKILL, as if killed).
ORPHANED = 137


def _orphaned(parent: int, temps: list[str]) -> bool:
    """True (after removing ``temps``) when the process that started this one is gone."""
    if os.getppid() == parent:
        return False
    for temp in temps:
        shutil.rmtree(temp, ignore_errors=True)
    return True


def _watch(parent: int, temps: list[str], period_s: float = 0.5) -> None:
    while True:
        time.sleep(period_s)
        if _orphaned(parent, temps):
            os._exit(ORPHANED)


def main(argv: list[str]) -> int:
    """Start the watchdog, then run the orchestrator's CLI on the remaining arguments.

    Parameters
    ----------
    argv : list of str
        ``[PARENT_PID, ("--temp", DIR,)... *orchestrate_args]``.
    """
    parent, rest = int(argv[0]), list(argv[1:])
    temps: list[str] = []
    while rest[:1] == ["--temp"]:
        temps.append(rest[1])
        rest = rest[2:]
    if _orphaned(parent, temps):
        return ORPHANED
    threading.Thread(target=_watch, args=(parent, temps), daemon=True,
                     name="parent-watchdog").start()
    from orchestrator.cli import main as orchestrate
    from orchestrator.console import process_gc, single_threaded_blas
    process_gc()        # this process runs one scenario and exits
    single_threaded_blas()
    return orchestrate(rest)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
