"""Metrics for ``summary.json``: the run-level numbers and one segment per manoeuvre.

The run-level step-response and controller numbers are pure functions of
:mod:`orchestrator.response` (re-exported here under their old names); this module adds the
per-manoeuvre segments, why a value is null, and the end of a run. The core knows four generic
roles (tracked ``output``, ``reference``, controller ``status``, ``solve_time``); a report
plug-in (:mod:`orchestrator.reports`) adds its own numbers.

``METRIC_KEYS`` and ``compute_metrics`` are the vehicle report's
(:mod:`orchestrator.reports.supercav`: ``METRIC_KEYS``, ``vehicle_metrics``), kept here under
their old names for code written before reports existed. The vehicle report imports only
:mod:`orchestrator.response`, so there is no import cycle.
"""

from __future__ import annotations

import numpy as np

from .reports.supercav import METRIC_KEYS
from .reports.supercav import vehicle_metrics as compute_metrics
from .response import (_EQ_TOL, _finite, core_metrics, fallback_counts, last_nonzero_time,
                       overshoot_percent, peak_abs_deg, reference_change, settling_time,
                       solve_time_stats)

__all__ = ["METRIC_KEYS", "SEGMENT_KEYS", "STEP_RESPONSE_KEYS", "compute_metrics",
           "compute_segments", "core_metrics", "end_reason", "fallback_counts",
           "last_nonzero_time", "null_reasons", "overshoot_percent", "peak_abs_deg",
           "reference_change", "segment_starts", "settling_time", "solve_time_stats"]


# --- per-manoeuvre segments and the outcome of the run -------------------------------------

SEGMENT_KEYS = ("index", "start_time_s", "end_time_s", "target", "change", "settling_time_s",
                "overshoot_percent", "peak_abs_error", "samples", "samples_by_status",
                "null_reasons")
"""Keys of each entry of ``metrics.segments`` (before the report plug-in's own keys)."""

#: Run-level metrics that describe a step response; they do not apply to a run that ended early.
STEP_RESPONSE_KEYS = ("settling_time_s", "overshoot_percent")


def segment_starts(n: int, event_rows: list[int], t: np.ndarray, y: np.ndarray | None,
                   r: np.ndarray | None) -> list[int]:
    """Rows that open a segment: the rows of the events that set the reference.

    Parameters
    ----------
    n : int
        Number of sampled rows.
    event_rows : list of int
        Rows (= step indices, full-rate recording) of the events that assign the reference
        variable; those at or beyond ``n`` (never reached) are dropped.
    t, y, r : numpy.ndarray
        Time, output and reference (for the fallback below).

    Returns
    -------
    list of int
        Sorted, unique. Without any event on the reference (e.g. a reference driven by a
        connection), the single change :func:`reference_change` finds, if the reference
        changes at all; no reference or no output: no segment.
    """
    rows = sorted({k for k in event_rows if 0 <= k < n})
    if rows or r is None or y is None or n == 0:
        return rows if (r is not None and y is not None) else []
    i_c, _, delta = reference_change(t, y, r)
    return [i_c] if abs(delta) > _EQ_TOL else []


def _segment(t: np.ndarray, y: np.ndarray, r: np.ndarray, status: np.ndarray | None,
             i0: int, i_end: int, band: float, cut: str | None) -> dict[str, object]:
    """Metrics of one segment over rows [i0, i_end] (see :func:`compute_segments`)."""
    r_f = float(r[i0])
    delta = r_f - (float(y[0]) if i0 == 0 else float(r[i0 - 1]))
    err = y[i0:i_end + 1] - r_f
    reasons: dict[str, str] = {}
    settling: float | None = None
    overshoot: float | None = None
    if cut is not None:
        reasons["settling_time_s"] = reasons["overshoot_percent"] = cut
    elif abs(delta) <= _EQ_TOL * max(1.0, abs(r_f)):
        reasons["settling_time_s"] = reasons["overshoot_percent"] = (
            "no change: the target equals the value before")
    else:
        outside = np.flatnonzero(~(np.abs(err) <= band * abs(delta)))     # NaN counts outside
        if outside.size == 0:
            settling = 0.0
        elif outside[-1] == len(err) - 1:
            reasons["settling_time_s"] = (
                f"not settled: |error| = {abs(float(err[-1])):.4g} at t = {t[i_end]:.6g} s, "
                f"outside the {100 * band:g} % band ({band * abs(delta):.4g})")
        else:
            settling = float(t[i0 + int(outside[-1]) + 1] - t[i0])
        overshoot = float(100.0 * max(0.0, float(np.max(np.sign(delta) * err))) / abs(delta))
    codes = None if status is None else status[i0 + 1:i_end + 1].astype(np.int64)
    by_status = {} if codes is None else {
        str(int(v)): int(c) for v, c in zip(*np.unique(codes, return_counts=True))}
    if codes is None:
        reasons["samples_by_status"] = "no status signal"
    peak = float(np.max(np.abs(err))) if len(err) else None
    return {"index": 0, "start_time_s": float(t[i0]), "end_time_s": float(t[i_end]),
            "target": r_f, "change": delta, "settling_time_s": _finite(settling),
            "overshoot_percent": _finite(overshoot), "peak_abs_error": _finite(peak),
            "samples": int(i_end - i0), "samples_by_status": by_status, "null_reasons": reasons}


def compute_segments(t: np.ndarray, y: np.ndarray | None, r: np.ndarray | None,
                     status: np.ndarray | None, starts: list[int], band: float = 0.02,
                     ended_early: str | None = None) -> list[dict[str, object]]:
    """One entry per manoeuvre: every change of the reference opens a segment.

    A segment runs from its start row i0 (the row of the event: it shows the new target r_f)
    to the start row of the next segment, or to the last row; the boundary row belongs to both
    (it is the end state of the one and the start of the other).

    - ``change``: r_f minus the reference before (for a segment at row 0, the initial output:
      a step at t0 is measured against where the output starts, as the run-level metric);
    - ``settling_time_s``: from the start until |y - r_f| <= band |change| holds to the
      segment's end; null when outside at the end (not settled), when the change is 0;
    - ``overshoot_percent``: largest excursion beyond r_f in the direction of the change;
    - ``peak_abs_error``: max |y - r_f| over the segment (applies also when the others do not);
    - ``samples``: the steps in the segment; ``samples_by_status``: their count per status code
      (the status of the step computed at t_k shows in the row t_{k+1});
    - ``null_reasons``: for every null value, why.

    Parameters
    ----------
    t, y, r, status : numpy.ndarray
        Full-rate time [s], output, reference and (Integer) status, shape (n,).
    starts : list of int
        Rows opening a segment (:func:`segment_starts`).
    band : float
        Settling band, fraction of |change|.
    ended_early : str or None
        Why the run ended before its stop time; the last segment is then cut short and its
        step-response metrics are null with this reason.

    Returns
    -------
    list of dict
        JSON-ready, keys :data:`SEGMENT_KEYS`.
    """
    if y is None or r is None or not starts or len(t) == 0:
        return []
    n = len(t)
    starts = sorted({k for k in starts if 0 <= k < n})     # rows never reached open nothing
    out = []
    for i, i0 in enumerate(starts):
        last = i == len(starts) - 1
        i_end = n - 1 if last else starts[i + 1]
        seg = _segment(t, y, r, status, i0, i_end, band, ended_early if last else None)
        seg["index"] = i
        out.append(seg)
    return out


def null_reasons(metrics: dict[str, object], segments: list[dict[str, object]],
                 ended_early: str | None, missing: dict[str, str]) -> dict[str, str]:
    """Why each null run-level metric is null.

    Parameters
    ----------
    metrics : dict
        Run-level metrics (already with the step-response keys nulled for an early end).
    segments : list of dict
        :func:`compute_segments` output (its last entry explains the final settling).
    ended_early : str or None
        Why the run ended early.
    missing : dict of str to str
        Metric key -> the report's reason for a null value (its signal is absent, e.g.
        "no status signal", or the report knows why, e.g. "never in contact").
    """
    out: dict[str, str] = {}
    last = segments[-1]["null_reasons"] if segments else {}
    for key, value in metrics.items():
        if value is not None:
            continue
        if key in STEP_RESPONSE_KEYS and ended_early is not None:
            out[key] = ended_early
        elif key in missing:
            out[key] = missing[key]
        elif key in STEP_RESPONSE_KEYS and isinstance(last, dict) and key in last:
            out[key] = str(last[key])
        elif key in STEP_RESPONSE_KEYS and not segments:
            out[key] = "no reference change"
        else:
            out[key] = "no value"
    return out


def end_reason(completed: bool, final_time: float, stop_message: str | None) -> str | None:
    """The reason step-response metrics do not apply (None for a completed run)."""
    if completed:
        return None
    return (f"the run did not complete: it ended at t = {final_time:.6g} s"
            + (f" ({stop_message})" if stop_message else ""))
