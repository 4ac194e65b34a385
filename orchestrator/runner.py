"""One scenario run, from the YAML file to ``result.csv``, ``summary.json`` and the plots.

Data flows one way: scenario file -> :func:`prepare` (schema, FMU lookup, checks) -> RunPlan ->
:func:`open_slaves` -> :class:`Master` with observers (CSV recorder, full-rate metrics recorder,
progress bar, pacer) -> outputs. The outputs are written also when an FMU stopped the run.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__, signals
from .checks import build_plan
from .errors import OutputError, OutputExistsError
from .fmu import open_slaves
from .master import Master, Observer, RunOutcome
from .logfiles import file_handler, log_handlers
from .metrics import (STEP_RESPONSE_KEYS, compute_segments, core_metrics, end_reason,
                      null_reasons, segment_starts)
from .observers import ProgressBar, RealtimePacer
from .plan import RunPlan, VarRef
from .recorder import Recorder, Table, write_csv
from .reports import load_report, report_class
from .resolve import override_dir, read_descriptions
from .schema import load_scenario

log = logging.getLogger("orchestrator")

RESULT_CSV = "result.csv"
SUMMARY_JSON = "summary.json"
RUN_LOG = "orchestrator.log"


@dataclass(frozen=True)
class RunOptions:
    """Options of one run (the CLI flags)."""

    scenario: Path
    """Scenario YAML file."""
    out: Path | None = None
    """Output folder; default ``run.output`` of the scenario, else ``results/<name>``."""
    force: bool = False
    """Overwrite the orchestrator's files in an existing, non-empty output folder."""
    progress: bool = False
    """Show the tqdm progress bar (the CLI enables it on a TTY unless ``--quiet``)."""
    realtime: bool = False
    """Pace the loop to wall-clock time and count overruns."""
    fmu_dir: Path | None = None
    """FMU override folder (else ``$SCV_FMU_DIR``)."""
    plots: bool = True
    """Write the PNG plots."""
    allow_any_out: bool = False
    """Write also into ``/``, the home folder or a parent of the current folder."""


@dataclass(frozen=True)
class RunReport:
    """What a run produced."""

    out_dir: Path
    summary: dict[str, Any]
    outcome: RunOutcome


def prepare(scenario: str | Path, fmu_dir: str | Path | None = None) -> RunPlan:
    """Load, validate and check a scenario against its FMUs (no FMU code is run).

    Raises
    ------
    ScenarioError
        Every problem of the file and of its fit to the FMUs, together.
    """
    path = Path(scenario)
    spec = load_scenario(path)
    paths, mds, problems = read_descriptions(spec, path.resolve().parent, override_dir(fmu_dir))
    return build_plan(spec, str(path), paths, mds, problems)


def output_files(plan: RunPlan) -> list[str]:
    """Names of the files a run writes into its output folder."""
    return [RESULT_CSV, SUMMARY_JSON, *report_class(plan.report).files, RUN_LOG,
            *(f"{f.instance}.log" for f in plan.fmus)]


def folder_name(name: str) -> str:
    """A scenario name as the name of one folder under ``results/``: characters other than
    letters, digits, ``_ . -`` and leading dots become ``_`` (``..`` must not name the
    current folder)."""
    safe = "".join(c if c.isalnum() or c in "_.-" else "_" for c in name)
    stripped = safe.lstrip(".")
    return "_" * (len(safe) - len(stripped)) + stripped or "scenario"


def output_folder(plan: RunPlan, out: Path | None) -> Path:
    """``--out``, else ``run.output`` of the scenario, else ``results/<name as a folder>``."""
    return out or Path(plan.output or Path("results") / folder_name(plan.name))


def guard_output(out: Path, allow_any: bool = False) -> None:
    """Refuse an output folder a run must not write into: ``/``, the home folder, a parent of
    the current folder (unless ``allow_any``), a dangling symbolic link, a path below a file.

    Raises
    ------
    OutputError
    """
    try:
        if out.is_symlink() and not out.exists():
            raise OutputError(f"output {out} is a symbolic link to nothing; choose another --out")
        resolved = out.resolve()
        ancestor = next((p for p in (resolved, *resolved.parents) if p.exists()), None)
        if ancestor is not None and not ancestor.is_dir():
            raise OutputError(f"output {out}: {ancestor} is a file, not a folder; choose "
                              "another --out")
        if allow_any:
            return
        cwd = Path.cwd().resolve()
        home = Path.home().resolve() if os.environ.get("HOME") else None
        if resolved == Path(resolved.anchor) or resolved == home or resolved in cwd.parents:
            what = ("the root folder" if resolved == Path(resolved.anchor) else
                    "your home folder" if resolved == home else "a parent of the current folder")
            raise OutputError(f"output {out} is {what}; a run writes result files there. "
                              "Choose a folder of its own, or pass --allow-any-out to insist")
    except (OSError, RuntimeError, ValueError) as exc:  # a symlink loop, a NUL byte, ...
        raise OutputError(f"output {out} cannot be used: {exc}") from None


def claim_output(out: Path, plan: RunPlan, force: bool) -> None:
    """Make sure writing to ``out`` loses nothing.

    An absent or empty folder is used as is. A non-empty one is refused unless ``force``; with
    ``force`` only the files this run writes are removed (anything else is left alone).

    Raises
    ------
    OutputExistsError
        ``out`` is a file, or a non-empty folder and ``force`` is false.
    """
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"output {out} exists and is not a folder; choose another --out")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise OutputExistsError(f"output folder {out} already holds results; pass --force to "
                                    "overwrite them or --out DIR to write elsewhere")
        for name in output_files(plan):
            (out / name).unlink(missing_ok=True)


@contextlib.contextmanager
def _log_files(out: Path, plan: RunPlan) -> Iterator[None]:
    """Route the orchestrator's log to ``orchestrator.log`` and each FMU's to ``<inst>.log``."""
    root = logging.getLogger("orchestrator")
    root.setLevel(logging.DEBUG)
    targets = [(root, out / RUN_LOG)] + [(logging.getLogger(f"orchestrator.fmu.{f.instance}"),
                                          out / f"{f.instance}.log") for f in plan.fmus]
    with log_handlers([(logger, file_handler(path)) for logger, path in targets]):
        yield


def _signals(plan: RunPlan, table: Table) -> dict[str, Any]:
    return {role: table.column(ref.key) for role, ref in plan.metric_signals.items()}


def build_summary(plan: RunPlan, outcome: RunOutcome, metrics: dict[str, Any],
                  pacer: RealtimePacer | None, rows: int) -> dict[str, Any]:
    """The content of ``summary.json`` (keys documented in docs/orchestrator.md)."""
    cfg = plan.master
    simulated = outcome.final_time - cfg.start_time
    rtf = simulated / outcome.wall_time if outcome.wall_time > 0 else None
    stop = outcome.stop
    return {
        "scenario": plan.name, "scenario_file": plan.source, "report": plan.report,
        "completed": outcome.completed,
        "final_time_s": outcome.final_time,
        "stopped": None if stop is None else {
            "time_s": stop.time, "instance": stop.instance, "status": stop.status,
            "function": stop.function, "phase": stop.phase, "message": stop.message,
            "signal": None if stop.signum is None else signals.name(stop.signum)},
        "run": {"start_time_s": cfg.start_time, "stop_time_s": cfg.stop_time,
                "step_size_s": cfg.step_size, "steps_planned": cfg.n_steps,
                "steps_done": outcome.steps_done, "scheme": cfg.scheme, "order": list(cfg.order),
                "step_multiples": {n: cfg.multiple(n) for n in cfg.order},
                "decimation": plan.decimation, "rows_written": rows},
        "metrics": metrics,
        "signals": {role: ref.key for role, ref in plan.metric_signals.items()},
        "timing": {"wall_time_s": outcome.wall_time, "init_wall_time_s": outcome.init_wall_time,
                   "real_time_factor": rtf if rtf is None or math.isfinite(rtf) else None,
                   "realtime": pacer.report() if pacer else None},
        "fmus": {f.instance: {"path": f.path, "model_name": f.model_name, "guid": f.guid}
                 for f in plan.fmus},
        "warnings": list(plan.warnings),
        "orchestrator_version": __version__,
    }


def _reference_event_rows(plan: RunPlan, role: str) -> list[int]:
    """Steps (= rows of the full-rate recording) of the events that set the reference."""
    ref = plan.metric_signals.get(role)
    if ref is None:
        return []
    return [e.step for e in plan.master.events if any(a.ref == ref for a in e.assignments)]


def compute_run_metrics(plan: RunPlan, outcome: RunOutcome, t: Any,
                        signals: dict[str, Any]) -> dict[str, Any]:
    """The ``metrics`` section of ``summary.json``: the run-level numbers (the core's and the
    report's), ``null_reasons`` (why each null value is null) and ``segments`` (one per change
    of the reference).

    A run that did not complete (a stop condition, an FMU error, Ctrl-C) has no step-response
    metrics: settling time and overshoot are null with the reason; the last segment is cut
    short and says so too.
    """
    report = load_report(plan.report, plan.report_options)
    core = report.core_signals(signals)
    metrics, missing = report.run_metrics(t, signals, core_metrics(t, core, plan.settling_band))
    stop = outcome.stop
    ended = end_reason(outcome.completed, outcome.final_time,
                       None if stop is None else stop.message)
    if ended is not None:
        for key in STEP_RESPONSE_KEYS:
            metrics[key] = None
    y, r = core.get("output"), core.get("reference")
    starts = segment_starts(len(t), _reference_event_rows(plan, report.role("reference")),
                            t, y, r)
    cut = None if ended is None else f"cut short: the run ended at t = {outcome.final_time:.6g} s"
    segments = compute_segments(t, y, r, core.get("status"), starts, plan.settling_band, cut)
    bounds = [s for s in starts if s < len(t)] + [len(t) - 1]
    for seg in segments:
        i0, i_end = bounds[seg["index"]], bounds[seg["index"] + 1]
        report.segment_metrics(t, signals, seg, i0, i_end)
    metrics["null_reasons"] = null_reasons(metrics, segments, ended, missing)
    metrics["segments"] = segments
    return metrics


def applied_targets(plan: RunPlan) -> dict[str, VarRef]:
    """Role -> the input its signal drives (the first connection from it), to record what
    the receiving FMU applied."""
    out = {}
    for role, ref in plan.metric_signals.items():
        link = next((lk for lk in plan.master.links if lk.source == ref), None)
        if link is not None:
            out[role] = link.target
    return out


def applied_inputs(plan: RunPlan, full: Table) -> dict[str, Any]:
    """Role -> the receiving input's values where they differ from the role's own signal
    (Jacobi coupling: the plant applies the command of the step before). The row at t_k of
    a connected input holds what it was given for [t_{k-1}, t_k)."""
    out = {}
    for role, target in applied_targets(plan).items():
        values = full.get(target.key)
        source = full.get(plan.metric_signals[role].key)
        if values is not None and source is not None and len(values) > 1 and \
                np.max(np.abs(values[1:] - source[1:])) > 0.0:
            out[role] = values
    return out


def plot_context(plan: RunPlan, outcome: RunOutcome, summary: dict[str, Any]) -> dict[str, Any]:
    """What a report's figures show besides the signals: titles, stop time, segments."""
    cfg = plan.master
    parameters: dict[str, Any] = dict(plan.parameter_starts)
    parameters.update({a.ref.key: a.value for a in (*cfg.pre_init, *cfg.init)})
    return {
        "title": plan.name, "scheme": cfg.scheme, "parameters": parameters,
        "signal_keys": {role: ref.key for role, ref in plan.metric_signals.items()},
        "stop_time": None if outcome.completed else outcome.final_time,
        "stop_reason": None if outcome.stop is None else outcome.stop.message,
        "segment_times": [s["start_time_s"] for s in summary["metrics"]["segments"]],
    }


def _write_outputs(out: Path, plan: RunPlan, outcome: RunOutcome, csv_rec: Recorder,
                   metric_rec: Recorder, pacer: RealtimePacer | None, plots: bool
                   ) -> dict[str, Any]:
    table = csv_rec.table()
    write_csv(table, out / RESULT_CSV)
    full = metric_rec.table()
    signals = _signals(plan, full)
    metrics = compute_run_metrics(plan, outcome, full.time, signals)
    summary = build_summary(plan, outcome, metrics, pacer, len(table.time))
    (out / SUMMARY_JSON).write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    if plots:
        try:
            context = plot_context(plan, outcome, summary)
            context["applied"] = applied_inputs(plan, full)
            load_report(plan.report, plan.report_options).plots(full.time, signals, out,
                                                                 context)
        except Exception as exc:  # noqa: BLE001 - a plot must never cost the results
            log.warning("plots not written: %s: %s", type(exc).__name__, exc)
    return summary


def run(options: RunOptions) -> RunReport:
    """Run one scenario and write its outputs.

    Parameters
    ----------
    options : RunOptions

    Returns
    -------
    RunReport
        Also when an FMU stopped the run (``report.outcome.stop`` says where); the partial
        results are written.

    Raises
    ------
    ScenarioError, OutputExistsError, FmuLoadError
        Before anything is simulated.
    """
    plan = prepare(options.scenario, options.fmu_dir)
    for warning in plan.warnings:
        log.warning("%s", warning)
    out = output_folder(plan, options.out)
    guard_output(out, options.allow_any_out)
    claim_output(out, plan, options.force)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the output folder {out}: {exc.strerror or exc}"
                          ) from None
    cfg = plan.master
    csv_rec = Recorder(plan.record, cfg.n_steps, plan.decimation, spool_dir=out)
    metric_rec = Recorder(tuple(dict.fromkeys([*plan.metric_signals.values(),
                                               *applied_targets(plan).values()])),
                          cfg.n_steps, 1, spool_dir=out)
    pacer = RealtimePacer() if options.realtime else None
    observers: list[Observer] = [csv_rec, metric_rec]
    if options.progress:
        observers.append(ProgressBar(cfg.n_steps))
    if pacer is not None:
        observers.append(pacer)
    with _log_files(out, plan):
        log.info("scenario %s (%s): %d steps of %g s from t = %g s, %s", plan.name, plan.source,
                 cfg.n_steps, cfg.step_size, cfg.start_time, cfg.scheme)
        with signals.deferred():   # SIGINT/SIGTERM stop the loop between steps, never in a call
            with open_slaves(plan.fmus) as slaves:
                outcome = Master(slaves, cfg, observers).run()
            summary = _write_outputs(out, plan, outcome, csv_rec, metric_rec, pacer,
                                     options.plots)
            log.info("results written to %s", out)
    return RunReport(out, summary, outcome)
