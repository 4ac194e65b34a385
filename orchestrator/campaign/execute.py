"""One campaign run: a scenario run with the run's values, in a fresh process.

:func:`execute` writes the run's scenario to ``<run folder>/scenario.yaml`` and runs it with the
orchestrator's own command line (``orchestrate SCENARIO --out FOLDER --force --quiet --outcome
FOLDER/outcome.json``) in a new Python process (:mod:`orchestrator.campaign.child`), so every
run gets a fresh interpreter: pythonfmu FMUs share the host interpreter and its module cache, a
crashing FMU takes only its own process down, and runs on threads would serialise on the GIL.
The process's outcome becomes a :class:`RunResult`: the collected metrics from
``summary.json``, the status and, for a failed run, why -- from the structured outcome file the
process writes (:mod:`orchestrator.outcome`); only a process that died before writing it (a
crash, a kill) is classified from its exit status and stderr. ``execute`` never raises: every failure is data. It is the function the executors
(local pool, Dask) call; it only needs picklable arguments.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..outcome import read_outcome
from ..recorder import read_csv
from ..resolve import FMU_DIR_ENV

#: Environment variables set to 1 in a run's process unless already set: one BLAS/OpenMP
#: thread per run, so parallel runs do not oversubscribe the cores (and results do not depend
#: on the thread count).
SINGLE_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
_REPO = Path(__file__).resolve().parents[2]
_POLL_S = 0.05
#: Seconds a run's process has to end after SIGTERM (timeout, cancel) before SIGKILL.
_GRACE_S = 5.0


@dataclass(frozen=True)
class RunTask:
    """What a worker needs to execute one run (picklable; no open handles).

    Attributes
    ----------
    run_id : str
    scenario : dict
        The run's scenario document (absolute FMU paths).
    metrics : tuple of str
        ``summary.json`` names to collect (see :func:`summary_value`).
    keep_dir : str or None
        Folder kept for this run (``<out>/runs/<run id>``); None: a temporary folder, removed.
    trace_signals : tuple of str or None
        ``result.csv`` columns of the trace; None: the summary's depth and reference signals.
    max_points : int
        Trace points at most.
    timeout_s : float or None
        Wall-time limit of the run's process.
    plots : bool
        Let the run write its fig1/fig2 plots.
    """

    run_id: str
    scenario: dict[str, Any]
    metrics: tuple[str, ...]
    keep_dir: str | None = None
    trace_signals: tuple[str, ...] | None = None
    max_points: int = 501
    timeout_s: float | None = None
    plots: bool = False


@dataclass(frozen=True)
class Trace:
    """Decimated time series of one run: time [s], shape (n,); values, shape (n, len(names))."""

    names: tuple[str, ...]
    time: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class RunResult:
    """The outcome of one run.

    Attributes
    ----------
    run_id : str
    status : str
        ``ok`` (the run completed) or ``failed``.
    failure_kind : str or None
        ``discard``, ``error``, ``fatal`` (an FMU stopped the run), ``condition`` (a
        ``run.stop_when`` condition of the scenario ended it), ``load`` (an FMU could not
        be instantiated), ``input`` (the orchestrator refused the run), ``crash`` (the process
        died), ``timeout``, ``internal``, ``worker`` (the executor lost the run), or
        ``interrupted`` (never recorded: the run is redone on resume).
    failure : str or None
        Why, in one line.
    metrics : dict
        The collected metrics (None where the summary has no value; all None without summary).
    summary_metrics : dict or None
        The whole ``metrics`` section of ``summary.json`` (for the report).
    trace : Trace or None
    wall_time_s : float
        Wall time of the run's process [s].
    """

    run_id: str
    status: str
    failure_kind: str | None = None
    failure: str | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    summary_metrics: dict[str, Any] | None = None
    trace: Trace | None = None
    wall_time_s: float = 0.0


def summary_value(summary: dict[str, Any], name: str) -> Any:
    """Look a metric up in a summary: a dotted name is a path, ``x`` is ``metrics.x`` if that
    exists, else the top-level key ``x``; None when absent."""
    if "." in name:
        node: Any = summary
        for part in name.split("."):
            if not isinstance(node, dict) or part not in node:
                return None
            node = node[part]
        return node
    metrics = summary.get("metrics") or {}
    return metrics[name] if name in metrics else summary.get(name)


def decimate(n: int, max_points: int) -> np.ndarray:
    """Row indices keeping every k-th of n rows (k as small as fits) plus the last one."""
    if n <= max_points:
        return np.arange(n)
    stride = -(-(n - 1) // (max_points - 1))
    idx = np.arange(0, n, stride)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def read_trace(csv_path: Path, summary: dict[str, Any] | None, signals: tuple[str, ...] | None,
               max_points: int) -> Trace | None:
    """The decimated trace from a run's ``result.csv`` (None when nothing can be read)."""
    if not csv_path.is_file():
        return None
    table = read_csv(csv_path)
    if signals is None:
        used = (summary or {}).get("signals") or {}
        output = used.get("depth") or used.get("output")       # vehicle or generic report
        signals = tuple(s for s in (output, used.get("reference")) if s)
    names = tuple(s for s in signals if s in table.names)
    if not names or len(table.time) == 0:
        return None
    idx = decimate(len(table.time), max_points)
    cols = [table.names.index(n) for n in names]
    return Trace(names, table.time[idx].copy(), table.values[np.ix_(idx, cols)].copy())


def _last_errors(stderr: str, run_dir: Path) -> str:
    """The ``error:`` lines of a run's stderr, in one line, with the run folder elided."""
    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith(("error:", "internal error:", "- "))]
    text = " ".join(errors or lines[-2:])
    return text.replace(str(run_dir), "<run>") or "no message"


#: Characters of an FMU's own error messages kept in a failure reason.
MAX_FMU_MESSAGE = 600


def fmu_errors(run_dir: Path, instance: str, known: str) -> str:
    """The error and fatal messages an FMU logged in a run (``<run>/<instance>.log``), in one
    line, without the logger's category prefix and without those already in ``known``."""
    path = run_dir / f"{instance}.log"
    if not path.is_file():
        return ""
    found = []
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        head, sep, message = line.partition(f" orchestrator.fmu.{instance}: ")
        if not sep or not head.rstrip().endswith(("ERROR", "CRITICAL")):
            continue
        if message.startswith("[logStatus") and "] " in message:
            message = message.split("] ", 1)[1]
        if message and message not in known and message not in found:
            found.append(message)
    text = "; ".join(found)
    return text if len(text) <= MAX_FMU_MESSAGE else text[:MAX_FMU_MESSAGE - 3] + "..."


def _stopped_reason(stopped: dict[str, Any], run_dir: Path) -> str:
    """The orchestrator's message (it names the instance, the call and the time), the phase,
    and what the FMU itself logged as errors (its reason, e.g. a rejected parameter value)."""
    message = str(stopped.get("message"))
    said = fmu_errors(run_dir, str(stopped.get("instance")), message)
    return f"{message} (in {stopped.get('phase')})" + \
        (f"; {stopped.get('instance')} logged: {said}" if said else "")


def classify(code: int | None, summary: dict[str, Any] | None, stderr: str,
             run_dir: Path) -> tuple[str, str | None, str | None]:
    """(status, failure kind, failure) from the exit code of ``orchestrate`` and its summary.

    Codes as documented for ``orchestrate``: 0 done (or ended cleanly by a ``run.stop_when``
    condition: ``completed`` false, ``stopped.status`` ``condition``; for a campaign that is a
    failed run of kind ``condition``, e.g. a diverging loop), 2 bad input, 3 an FMU stopped the
    run (or could not be instantiated), 130 interrupted, 1 internal error; negative: killed by a
    signal.
    """
    if code == 0 and summary is not None and summary.get("completed"):
        return "ok", None, None
    stopped = (summary or {}).get("stopped")
    if code == 0 and stopped and stopped.get("status") == "condition":
        return "failed", "condition", f"ended by the scenario's {stopped.get('message')}"
    if code == 3 and stopped:
        return "failed", str(stopped.get("status")), _stopped_reason(stopped, run_dir)
    if code == 3:
        return "failed", "load", _last_errors(stderr, run_dir)
    if code == 2:
        return "failed", "input", _last_errors(stderr, run_dir)
    if code == 130 or (stopped or {}).get("status") == "interrupted":
        return "failed", "interrupted", "the run was interrupted"
    if code is not None and code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = str(-code)
        return "failed", "crash", f"the run's process was killed by {name}: " \
                                  f"{_last_errors(stderr, run_dir)}"
    if code == 1:
        return "failed", "internal", _last_errors(stderr, run_dir)
    return "failed", "crash", f"the run's process exited with status {code}: " \
                              f"{_last_errors(stderr, run_dir)}"


#: The outcome file the run's process writes (:mod:`orchestrator.outcome`).
OUTCOME_JSON = "outcome.json"


def from_outcome(outcome: dict[str, Any], summary: dict[str, Any] | None,
                 run_dir: Path | None = None) -> tuple[str, str | None, str | None]:
    """(status, failure kind, failure) from the outcome file the run's process wrote.

    Kinds as documented for :class:`RunResult`; a failed run's reason is the orchestrator's
    one-line message (naming instance, call and time), the phase, and what the FMU itself
    logged as errors (its reason, e.g. a rejected parameter value). Refusals before the run
    (``input``, ``load``, ``internal``) read as the console's ``error: ...`` line, with the
    run's folder written ``<run>``.
    """
    kind = str(outcome.get("kind"))
    if kind == "ok" and summary is not None and summary.get("completed"):
        return "ok", None, None
    message = outcome.get("message") or "no message"
    if kind == "condition":
        return "failed", "condition", f"ended by the scenario's {message}"
    if kind == "interrupted":
        return "failed", "interrupted", "the run was interrupted"
    elide = (lambda text: text.replace(str(run_dir), "<run>")) if run_dir else (lambda t: t)
    if kind == "input":
        problems = outcome.get("problems") or []
        return "failed", "input", elide(" ".join([f"error: {message}",
                                                  *(f"- {p}" for p in problems)]))
    if kind in ("discard", "error", "fatal"):
        stopped = outcome.get("stopped") or {}
        instance = str(stopped.get("instance"))
        said = [m for m in (outcome.get("fmu_errors") or {}).get(instance, [])
                if m not in message]
        text = "; ".join(said)
        if len(text) > MAX_FMU_MESSAGE:
            text = text[:MAX_FMU_MESSAGE - 3] + "..."
        return "failed", kind, f"{message} (in {stopped.get('phase')})" + (
            f"; {instance} logged: {text}" if text else "")
    if kind == "load":
        return "failed", kind, elide(f"error: {message}")
    if kind == "internal":
        return "failed", kind, elide(f"internal error: {message}")
    return "failed", "crash", f"the run's process reported '{kind}': {message}"


def _command(scenario: Path, out: Path, plots: bool, temps: list[Path]) -> list[str]:
    cmd = [sys.executable, "-m", "orchestrator.campaign.child", str(os.getpid()),
           *[a for t in temps for a in ("--temp", str(t))], str(scenario), "--out", str(out),
           "--force", "--quiet", "--outcome", str(out / OUTCOME_JSON)]
    return cmd if plots else cmd + ["--no-plots"]


def repo_on_path() -> dict[str, str]:
    """``PYTHONPATH`` with this repository first (for run and Dask worker processes)."""
    path = os.environ.get("PYTHONPATH")
    return {"PYTHONPATH": os.pathsep.join([str(_REPO)] + ([path] if path else []))}


def _environment() -> dict[str, str]:
    env = dict(os.environ)
    env.pop(FMU_DIR_ENV, None)             # the run's scenario names its FMUs absolutely
    env.update(repo_on_path())
    for key in SINGLE_THREAD_ENV:
        env.setdefault(key, "1")
    return env


def _stop(proc: subprocess.Popen[str]) -> str:
    """SIGTERM (the run stops between two steps, frees its FMUs, writes what it has), then
    SIGKILL after :data:`_GRACE_S` when it does not end (an FMU hangs in a call)."""
    proc.terminate()
    try:
        _, err = proc.communicate(timeout=_GRACE_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err or ""


def _wait(proc: subprocess.Popen[str], timeout_s: float | None,
          cancel: threading.Event | None) -> tuple[int | None, str, str | None]:
    """Wait for the process; stop it on timeout or cancel. Returns (code, stderr, why)."""
    start = time.monotonic()
    why = None
    while True:
        try:
            _, err = proc.communicate(timeout=_POLL_S)
            return proc.returncode, err or "", why
        except subprocess.TimeoutExpired:
            pass
        if cancel is not None and cancel.is_set():
            why = "interrupted"
        elif timeout_s is not None and time.monotonic() - start > timeout_s:
            why = "timeout"
        if why:
            err = _stop(proc)
            return proc.returncode, err, why


def execute(task: RunTask, cancel: threading.Event | None = None) -> RunResult:
    """Run one campaign run in a fresh process and collect its result (never raises)."""
    start = time.monotonic()
    run_dir = Path(task.keep_dir) if task.keep_dir else Path(
        tempfile.mkdtemp(prefix=f"scv-{task.run_id}-"))
    # the run's own TMPDIR (its unpacked FMUs): removed here however the process ended, and by
    # the process's watchdog when this one is gone
    child_tmp = Path(tempfile.mkdtemp(prefix=f"scv-tmp-{task.run_id}-"))
    temps = [child_tmp] + ([] if task.keep_dir else [run_dir])
    try:
        if task.keep_dir and run_dir.exists():
            shutil.rmtree(run_dir)         # left over from an interrupted attempt
        run_dir.mkdir(parents=True, exist_ok=True)
        scenario = run_dir / "scenario.yaml"
        scenario.write_text(yaml.safe_dump(task.scenario, sort_keys=False), encoding="utf-8")
        with subprocess.Popen(_command(scenario, run_dir, task.plots, temps),
                              cwd=run_dir,
                              env={**_environment(), "TMPDIR": str(child_tmp)},
                              stdin=subprocess.DEVNULL,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True) as proc:
            code, stderr, why = _wait(proc, task.timeout_s, cancel)
        return _collect(task, run_dir, code, stderr, why, time.monotonic() - start)
    except Exception as exc:  # noqa: BLE001 - a run's failure must never stop the campaign
        return RunResult(task.run_id, "failed", "internal", f"{type(exc).__name__}: {exc}",
                         {m: None for m in task.metrics}, wall_time_s=time.monotonic() - start)
    finally:
        shutil.rmtree(child_tmp, ignore_errors=True)
        if not task.keep_dir:
            shutil.rmtree(run_dir, ignore_errors=True)


def _collect(task: RunTask, run_dir: Path, code: int | None, stderr: str, why: str | None,
             wall: float) -> RunResult:
    summary_path = run_dir / "summary.json"
    summary = None
    if summary_path.is_file():
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    if why == "timeout":
        status, kind, reason = "failed", "timeout", f"killed after the time limit of " \
                                                    f"{task.timeout_s:g} s"
        summary = None                     # a killed run's files are incomplete
    elif why == "interrupted":
        status, kind, reason = "failed", "interrupted", "the campaign was interrupted"
    else:
        outcome = read_outcome(run_dir / OUTCOME_JSON)
        # A process killed by a signal after it wrote its outcome (pythonfmu's interpreter can
        # abort at exit after an fmi2Fatal: SIGABRT) had finished the run: the outcome stands.
        if outcome is not None and (outcome.get("exit_code") == code
                                    or (code is not None and code < 0)):
            status, kind, reason = from_outcome(outcome, summary, run_dir)
        else:                              # no outcome file: the process died before the end
            status, kind, reason = classify(code, summary, stderr, run_dir)
    metrics = {m: (summary_value(summary, m) if summary else None) for m in task.metrics}
    trace = read_trace(run_dir / "result.csv", summary, task.trace_signals, task.max_points) \
        if summary else None
    return RunResult(task.run_id, status, kind, reason, metrics,
                     summary.get("metrics") if summary else None, trace, wall)
