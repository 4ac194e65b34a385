"""Step-response and controller metrics for ``summary.json`` (pure numpy functions).

The core's metrics know four generic roles: the tracked ``output``, its ``reference``, the
controller ``status`` and ``solve_time``; a report plug-in (:mod:`orchestrator.reports`) adds
its own numbers (the vehicle's deflections and planing contact).

Definitions (t, y, r sampled at every communication point; an event at t_e shows in the row t_e):

- reference change: the first sample i_c from which the reference keeps its final value r_f
  marks the change; t_c = t[i_c] and the change is delta = r_f - r[i_c - 1]. When the reference
  holds r_f from the first row (a step at t0, the paper's case), t_c = t[0] and
  delta = r_f - y[0] (the set point against the initial output);
- settling time: t_s - t_c, t_s the first sample after which |y - r_f| <= band |delta| holds to the
  end; None when |y - r_f| is outside the band at the last sample (not settled) or delta = 0;
- overshoot [%]: 100 max(0, max_{t >= t_c} sign(delta) (y - r_f)) / |delta|;
- peak |x| [deg]: max |x| * 180 / pi (for a report's angle signals);
- last nonzero time: the last t with x != 0 (e.g. a contact flag), None if never;
- solve times: median and 99th percentile of the per-step values (the row at t0, before any
  step, is excluded), fallbacks: number of steps with status != 0.

References
----------
.. [1] "Predictive control of supercavitating vehicles based on time-delay LPV model" (the
   QMM robust MPC paper; the scenario and Figs. 1-2 these metrics summarise).
.. [2] Dzielski, J. and Kurdila, A., "A benchmark control problem for supercavitating vehicles
   and an initial investigation of solutions", Journal of Vibration and Control, 2003.
"""

from __future__ import annotations

import math

import numpy as np

_EQ_TOL = 1e-12


def reference_change(t: np.ndarray, y: np.ndarray,
                     r: np.ndarray | None) -> tuple[int, float, float]:
    """Return (i_c, r_f, delta): index of the change, final reference, size of the change.

    Parameters
    ----------
    t, y : numpy.ndarray
        Time [s] and output, shape (n,), n >= 1.
    r : numpy.ndarray or None
        Reference, shape (n,); None: the final output is taken as the set point.
    """
    if r is None:
        return 0, float(y[-1]), float(y[-1] - y[0])
    r_f = float(r[-1])
    differs = np.flatnonzero(np.abs(r - r_f) > _EQ_TOL * max(1.0, abs(r_f)))
    if differs.size == 0:
        return 0, r_f, r_f - float(y[0])
    i_c = int(differs[-1]) + 1
    return i_c, r_f, r_f - float(r[i_c - 1])


def settling_time(t: np.ndarray, y: np.ndarray, r: np.ndarray | None,
                  band: float = 0.02) -> float | None:
    """Settling time [s] to ``band`` times the final reference change, or None.

    Examples
    --------
    >>> t = np.linspace(0, 10, 1001); y = 1 - np.exp(-t)
    >>> round(settling_time(t, y, np.ones_like(t)), 2)   # ln(50) = 3.91
    3.92
    """
    if len(t) == 0:
        return None
    i_c, r_f, delta = reference_change(t, y, r)
    if abs(delta) <= _EQ_TOL:
        return None
    err = np.abs(y[i_c:] - r_f)
    outside = np.flatnonzero(err > band * abs(delta))
    if outside.size == 0:
        return 0.0
    j = int(outside[-1]) + i_c
    if j == len(t) - 1:
        return None
    return float(t[j + 1] - t[i_c])


def overshoot_percent(t: np.ndarray, y: np.ndarray, r: np.ndarray | None) -> float | None:
    """Overshoot [%] beyond the final reference, relative to the change; None if no change."""
    if len(t) == 0:
        return None
    i_c, r_f, delta = reference_change(t, y, r)
    if abs(delta) <= _EQ_TOL:
        return None
    beyond = np.max(np.sign(delta) * (y[i_c:] - r_f))
    return float(100.0 * max(0.0, beyond) / abs(delta))


def peak_abs_deg(x: np.ndarray | None) -> float | None:
    """Largest |x| converted from rad to deg; None for a missing or empty signal."""
    if x is None or len(x) == 0:
        return None
    return float(np.max(np.abs(x)) * 180.0 / math.pi)


def last_nonzero_time(t: np.ndarray, c: np.ndarray | None) -> float | None:
    """Last time [s] with c != 0 (e.g. planing contact), None if never (or no signal)."""
    if c is None:
        return None
    idx = np.flatnonzero(c != 0)
    return float(t[idx[-1]]) if idx.size else None


def solve_time_stats(s: np.ndarray | None) -> tuple[float | None, float | None]:
    """Median and 99th percentile [s] of per-step solve times (row 0 excluded)."""
    if s is None or len(s) < 2:
        return None, None
    s = s[1:]
    return float(np.median(s)), float(np.percentile(s, 99))


def fallback_counts(status: np.ndarray | None) -> tuple[int | None, dict[str, int]]:
    """Number of steps with status != 0 (row 0 excluded) and the count per status code."""
    if status is None or len(status) < 2:
        return None, {}
    codes = status[1:].astype(np.int64)
    values, counts = np.unique(codes[codes != 0], return_counts=True)
    return int(np.count_nonzero(codes)), {str(int(v)): int(n) for v, n in zip(values, counts)}


def _finite(x: float | None) -> float | None:
    """JSON-safe: NaN/inf become None."""
    return x if x is None or math.isfinite(x) else None


def core_metrics(t: np.ndarray, signals: dict[str, np.ndarray],
                 band: float = 0.02) -> dict[str, object]:
    """The generic run-level metrics from full-rate signals by core role.

    Parameters
    ----------
    t : numpy.ndarray
        Time [s], shape (n,).
    signals : dict of str to numpy.ndarray
        Core role (``output``, ``reference``, ``status``, ``solve_time``) -> values, shape
        (n,); a missing role gives None metrics.
    band : float
        Settling band as a fraction of the reference change.

    Returns
    -------
    dict
        JSON-ready: ``settling_time_s``, ``settling_band``, ``overshoot_percent``,
        ``solve_time_median_s``, ``solve_time_p99_s``, ``fallback_count`` (steps with
        status != 0), ``fallbacks_by_status``.
    """
    y = signals.get("output")
    r = signals.get("reference")
    has_y = y is not None and len(t) > 0
    median, p99 = solve_time_stats(signals.get("solve_time"))
    fallbacks, by_status = fallback_counts(signals.get("status"))
    return {
        "settling_time_s": _finite(settling_time(t, y, r, band)) if has_y else None,
        "settling_band": band,
        "overshoot_percent": _finite(overshoot_percent(t, y, r)) if has_y else None,
        "solve_time_median_s": _finite(median),
        "solve_time_p99_s": _finite(p99),
        "fallback_count": fallbacks,
        "fallbacks_by_status": by_status,
    }


def __getattr__(name: str) -> object:
    """``METRIC_KEYS`` and ``compute_metrics`` moved to the vehicle report
    (:mod:`orchestrator.reports.supercav`: ``METRIC_KEYS``, ``vehicle_metrics``); kept here
    under their old names for code written before reports existed."""
    if name == "METRIC_KEYS":
        from .reports.supercav import METRIC_KEYS
        return METRIC_KEYS
    if name == "compute_metrics":
        from .reports.supercav import vehicle_metrics
        return vehicle_metrics
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
