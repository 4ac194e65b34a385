"""Step-response and controller metrics of one run (pure numpy functions).

:mod:`orchestrator.metrics` adds the per-manoeuvre segments and re-exports these names.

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
    """Median and 99th percentile [s] of per-step solve times (row 0 excluded).

    The values of ``np.median`` and ``np.percentile(.., 99)`` (numpy's default ``linear``
    method), NaN when a value is NaN, computed from one sorted copy: both numpy functions
    import ``numpy.ma`` at their first call, 12-15 ms that nothing else of a run needs
    (issue 15, start-up; ``test_solve_time_stats_are_numpys_median_and_percentile`` pins
    the equality bit for bit).
    """
    if s is None or len(s) < 2:
        return None, None
    v = np.sort(s[1:])
    if math.isnan(v[-1]):           # np.sort puts NaN last; numpy's answer is then NaN
        return math.nan, math.nan
    n, mid = len(v), len(v) // 2
    median = float(v[mid]) if n % 2 else (float(v[mid - 1]) + float(v[mid])) / 2.0
    return median, linear_quantile(v, 0.99)


def linear_quantile(v: np.ndarray, q: float) -> float:
    """Quantile ``q`` in [0, 1] of sorted finite values ``v``, shape (n,), n >= 1, as
    ``np.quantile(v, q)`` computes it (method ``linear``, its two-sided interpolation)."""
    virtual = (len(v) - 1) * q
    if virtual >= len(v) - 1:
        return float(v[-1])
    i = math.floor(virtual)
    a, b = float(v[i]), float(v[i + 1])
    gamma = virtual - i
    return b - (b - a) * (1.0 - gamma) if gamma >= 0.5 else a + (b - a) * gamma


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
