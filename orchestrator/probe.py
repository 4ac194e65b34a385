"""``--check``'s probe: what the run would refuse at t = 0, found without running it.

The schema and modelDescription checks (:func:`orchestrator.runner.prepare`) cannot see what
only the FMU knows: a controller that accepts no step but its own sample time, a parameter
combination its initialisation rejects. :func:`probe` therefore instantiates every FMU of the
plan with the scenario's parameters in throw-away instances, initialises them as the run would
(same values, same order), applies the events of t0 and does the first communication step,
then terminates and frees them. Nothing is written to the results folder.

The FMUs' messages go to ``<log_dir>/<instance>.log`` (a temporary folder, kept and named in
the report only when the probe failed, so the user can read the FMU's full text, e.g. its
traceback); the console gets one line.
"""

from __future__ import annotations

import contextlib
import logging
import shutil
import tempfile
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import fmpy

from .errors import FmuLoadError
from . import signals
from .fmu import open_slaves
from .logfiles import file_handler, log_handlers
from .master import Master, StopInfo
from .plan import RunPlan


@dataclass(frozen=True)
class ProbeReport:
    """What the probe found.

    Attributes
    ----------
    stop : StopInfo or None
        Why the first step could not be done (None: the FMUs accepted the scenario at t0).
        ``stop.status == "condition"`` is a stop condition already met at t0: the run would end
        there cleanly, which is not a refusal.
    load_error : str or None
        An FMU could not be instantiated (the run would exit with status 3).
    log_dir : Path or None
        Folder with the FMUs' messages of the probe, kept when the probe failed.
    steps : int
        Base steps done (1 when the first step of every instance was done).
    fmu_errors : dict of str to list of str
        Per instance, the first line of each message of status Error or Fatal it logged.
    """

    stop: StopInfo | None
    load_error: str | None
    log_dir: Path | None
    steps: int
    fmu_errors: dict[str, list[str]] = field(default_factory=dict)

    def reason(self) -> str:
        """The FMU's own words for the refusal (its first error message), else the
        orchestrator's description of the failing call."""
        culprit = None if self.stop is None else self.stop.instance
        said = self.fmu_errors.get(culprit or "", [])
        if self.load_error is not None:
            return self.load_error
        if self.stop is None:
            return ""
        return said[0] if said else self.stop.message

    @property
    def refused(self) -> bool:
        """True when the run would be refused at t0 (an FMU error, not a stop condition)."""
        return self.load_error is not None or (self.stop is not None
                                               and self.stop.status != "condition")


class _Errors(logging.Handler):
    """Collects the first line of every Error/Fatal message, per instance."""

    def __init__(self, instance: str, into: dict[str, list[str]]) -> None:
        super().__init__(logging.ERROR)
        self.instance = instance
        self.into = into

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage().strip()
        if text.startswith("[") and "] " in text:          # the FMI category, "[logStatusError]"
            text = text.split("] ", 1)[1]
        if text:
            self.into.setdefault(self.instance, []).append(text.splitlines()[0])


@contextlib.contextmanager
def _fmu_logs(folder: Path, plan: RunPlan, errors: dict[str, list[str]]) -> Iterator[None]:
    """Every FMU logger to ``<folder>/<instance>.log`` only (not to the console), the captured
    stderr to ``probe.log``; Error/Fatal messages also into ``errors``."""
    targets = [(logging.getLogger(f"orchestrator.fmu.{f.instance}"), folder / f"{f.instance}.log")
               for f in plan.fmus] + [(logging.getLogger("orchestrator.fmu.stderr"),
                                       folder / "probe.log")]
    pairs = []
    for logger, path in targets:
        logger.setLevel(logging.DEBUG)
        pairs.append((logger, file_handler(path)))
    with log_handlers(pairs, isolate=True), \
            log_handlers([(logging.getLogger(f"orchestrator.fmu.{f.instance}"),
                           _Errors(f.instance, errors)) for f in plan.fmus]):
        yield


def missing_binaries(plan: RunPlan) -> list[str]:
    """Instances whose FMU has no binary for this platform (these cannot be probed here).

    A scenario may well be checked on another machine than the one it runs on (an FMU built
    for Windows, checked on Linux); the probe then is skipped, not failed.
    """
    out = []
    for info in plan.fmus:
        wanted = f"binaries/{fmpy.platform}/{info.model_identifier}{fmpy.sharedLibraryExtension}"
        try:
            with zipfile.ZipFile(info.path) as archive:
                present = wanted in archive.namelist()
        except (OSError, zipfile.BadZipFile):
            present = False
        if not present:
            out.append(info.instance)
    return out


def probe(plan: RunPlan) -> ProbeReport:
    """Initialise the plan's FMUs and do the first communication step, then free them.

    Every instance steps at k = 0 (k % m == 0 for any step multiple m), so one base step
    exercises every FMU's first doStep with its own step size.

    Parameters
    ----------
    plan : RunPlan
        A checked plan (:func:`orchestrator.runner.prepare`).

    Returns
    -------
    ProbeReport
        Never raises for an FMU failure; SIGINT/SIGTERM propagate as
        :class:`orchestrator.signals.Interrupted` (after the FMUs were freed).
    """
    folder = Path(tempfile.mkdtemp(prefix=f"orchestrator-check-{plan.name}-"))
    stop: StopInfo | None = None
    load_error: str | None = None
    steps = 0
    errors: dict[str, list[str]] = {}
    try:
        with _fmu_logs(folder, plan, errors):
            try:
                with signals.deferred(), open_slaves(plan.fmus) as slaves:
                    outcome = Master(slaves, plan.master).run(max_steps=1)
                    stop, steps = outcome.stop, outcome.steps_done
            except FmuLoadError as exc:
                load_error = str(exc)
    finally:
        failed = load_error is not None or (stop is not None and stop.status != "condition")
        if not failed:
            shutil.rmtree(folder, ignore_errors=True)
    if stop is not None and stop.status == "interrupted":
        shutil.rmtree(folder, ignore_errors=True)
        raise signals.Interrupted(stop.signum or signals.signal.SIGINT)
    return ProbeReport(stop, load_error, folder if failed else None, steps, errors)
