"""A whole campaign: plan, output folder, executor, progress, table, report, figures.

Data flow: campaign file -> :func:`~orchestrator.campaign.plan.prepare_campaign` (every run
checked) -> :class:`~orchestrator.campaign.store.CampaignStore` (manifest, finished rows) -> the
runs not done yet as :class:`~orchestrator.campaign.execute.RunTask` -> executor (local pool or
Dask; each run a fresh ``orchestrate`` process) -> each result recorded as it arrives -> at the
end (also after an interruption or ``limit``) ``results.csv``/``.parquet``, ``report.json``,
``report.md`` and the figures from every row recorded so far.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .design import RunPoint
from .execute import RunTask
from .executors import Executor, make_executor
from .plan import CampaignPlan, prepare_campaign
from .plots import ENVELOPE, FAILURE_MAP, HISTOGRAMS, plot_envelope, plot_failure_map, \
    plot_histograms
from .report import build_report, write_report
from .store import CampaignStore

log = logging.getLogger("orchestrator.campaign")
CAMPAIGN_LOG = "campaign.log"


@dataclass(frozen=True)
class SweepOptions:
    """Options of a campaign run (the ``sweep`` flags); None: the campaign file's setting."""

    campaign: Path
    """Campaign YAML file."""
    out: Path | None = None
    """Output folder; default ``results/<campaign name>``."""
    executor: str | None = None
    """``local`` or ``dask``."""
    workers: int | None = None
    """Runs at a time / Dask LocalCluster workers; default: the campaign's, else the CPU count."""
    scheduler: str | None = None
    """Address of an existing Dask scheduler."""
    resume: bool = False
    """Continue the campaign in ``out`` (only the runs without a row are run)."""
    retry_failed: bool = False
    """With ``resume``: run the failed runs again too."""
    limit: int | None = None
    """Run at most this many new runs, then stop (resume later)."""
    progress: str = "off"
    """``bar`` (tqdm), ``lines`` (one line per run on stderr) or ``off``."""
    fmu_dir: Path | None = None
    """FMU override folder (else ``$SCV_FMU_DIR``)."""
    plots: bool = True
    """Write the campaign figures."""


@dataclass(frozen=True)
class SweepReport:
    """What a campaign run did."""

    out: Path
    plan: CampaignPlan
    report: dict[str, Any]
    new_runs: int
    interrupted: bool
    executor: str
    workers: int
    wall_time_s: float


class Progress:
    """Runs done, failures and ETA: a tqdm bar, a line per run, or nothing."""

    def __init__(self, mode: str, name: str, total: int, done: int, failed: int) -> None:
        self.mode, self.name, self.total = mode, name, total
        self.done, self.failed, self.start_done = done, failed, done
        self.t0 = time.monotonic()
        self.bar = None
        if mode == "bar":
            from tqdm import tqdm
            self.bar = tqdm(total=total, initial=done, unit="run", desc=name, file=sys.stderr,
                            dynamic_ncols=True, smoothing=0.0)
            self.bar.set_postfix_str(f"failed={failed}")

    def update(self, status: str) -> None:
        self.done += 1
        self.failed += status != "ok"
        if self.bar is not None:
            self.bar.set_postfix_str(f"failed={self.failed}", refresh=False)
            self.bar.update(1)
        elif self.mode == "lines":
            new = self.done - self.start_done
            eta = (time.monotonic() - self.t0) / new * (self.total - self.done)
            print(f"{self.name}: {self.done}/{self.total} runs, {self.failed} failed, "
                  f"ETA {eta:.0f} s", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@contextlib.contextmanager
def _campaign_log(out: Path) -> Iterator[None]:
    handler = logging.FileHandler(out / CAMPAIGN_LOG, encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)-8s %(message)s"))
    handler.setLevel(logging.INFO)
    log.addHandler(handler)
    log.setLevel(logging.DEBUG)
    try:
        yield
    finally:
        log.removeHandler(handler)
        handler.close()


def _task(plan: CampaignPlan, store: CampaignStore, point: RunPoint) -> RunTask:
    c = plan.campaign
    run_id = point.run_id
    return RunTask(run_id, plan.document(point), plan.metrics,
                   keep_dir=str(store.run_dir(run_id)) if c.keep_runs else None,
                   trace_signals=tuple(c.trace.signals) if c.trace.signals else None,
                   max_points=c.trace.max_points, timeout_s=c.executor.timeout_s,
                   plots=c.run_plots)


def finish(store: CampaignStore, plan: CampaignPlan, plots: bool,
           wall_time_s: float | None) -> dict[str, Any]:
    """Write the table, the figures and the report from every recorded row."""
    store.write_table()
    rows = [store.rows[k] for k in sorted(store.rows)]
    figures = []
    if plots and rows:
        traces = {}
        for r in rows:
            t = store.read_trace(r["run_id"])
            if t is not None:
                traces[r["run_id"]] = (r["status"], t)
        jobs = [(ENVELOPE, lambda p: plot_envelope(p, plan.name, traces)),
                (HISTOGRAMS, lambda p: plot_histograms(p, plan, rows)),
                (FAILURE_MAP, lambda p: plot_failure_map(p, plan, rows))]
        for name, draw in jobs:
            try:
                if draw(store.out / name):
                    figures.append(name)
            except Exception as exc:  # noqa: BLE001 - a figure must never cost the results
                log.warning("%s not written: %s: %s", name, type(exc).__name__, exc)
    report = build_report(plan, rows, wall_time_s)
    write_report(store.out, report, figures)
    return report


def _execute(executor: Executor, tasks: list[RunTask], store: CampaignStore,
             progress: Progress) -> tuple[int, bool]:
    """Record each result as it arrives; returns (new rows, interrupted)."""
    new = 0
    try:
        for result in executor.run(tasks):
            if store.record(result) is None:
                continue                   # interrupted: not recorded, redone on resume
            new += 1
            progress.update(result.status)
            log.info("%s %s%s (%.1f s)", result.run_id, result.status,
                     f" [{result.failure_kind}] {result.failure}" if result.failure else "",
                     result.wall_time_s)
    except KeyboardInterrupt:
        log.info("interrupted after %d new runs", new)
        executor.cancel()
        return new, True
    return new, False


def run_campaign(options: SweepOptions) -> SweepReport:
    """Run (or continue) a campaign and write its outputs.

    Nothing is written before the plan, the output folder and the executor are all good.

    Raises
    ------
    CampaignError, ScenarioError
        The campaign, its base scenario or one of its runs does not pass the checks.
    CampaignStateError
        The output folder holds something else (see :class:`CampaignStore`).
    ExecutorError
        The executor cannot start.
    """
    plan = prepare_campaign(options.campaign, options.fmu_dir)
    ex = plan.campaign.executor
    kind = options.executor or ("dask" if options.scheduler else ex.kind)
    workers = options.workers or ex.workers or os.cpu_count() or 1
    out = options.out or Path("results") / plan.name
    store = CampaignStore(out, plan, options.resume)
    retried = store.forget_failed() if options.retry_failed else 0
    pending = [p for p in plan.runs if p.run_id not in store.rows][:options.limit]
    tasks = [_task(plan, store, point) for point in pending]
    executor = make_executor(kind, min(workers, len(tasks)), options.scheduler or ex.scheduler) \
        if tasks else None
    t0 = time.monotonic()
    new, interrupted = 0, False
    try:
        store.open()
        with _campaign_log(out):
            log.info("campaign %s: %d runs, %d done (%d failed ones to retry), %d to run now "
                     "(%s, %d workers)", plan.name, len(plan.runs), len(store.rows), retried,
                     len(tasks), kind, executor.workers if executor else 0)
            failed = sum(r["status"] != "ok" for r in store.rows.values())
            progress = Progress(options.progress, plan.name, len(plan.runs), len(store.rows),
                                failed)
            try:
                if executor is not None:
                    new, interrupted = _execute(executor, tasks, store, progress)
            finally:
                progress.close()
            wall = time.monotonic() - t0
            report = finish(store, plan, options.plots, wall)
    finally:
        if executor is not None:
            executor.close()
    return SweepReport(out, plan, report, new, interrupted, kind,
                       executor.workers if executor else 0, wall)
