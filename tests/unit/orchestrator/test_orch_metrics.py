"""Metrics on synthetic signals with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orchestrator.metrics import (METRIC_KEYS, compute_metrics, fallback_counts,
                                  last_nonzero_time, overshoot_percent, peak_abs_deg,
                                  reference_change, settling_time, solve_time_stats)
from orchestrator.response import linear_quantile

T = np.round(np.arange(0, 1251) * 0.008, 12)          # 10 s at 8 ms


def first_order(tau=0.5, t0=0.0):
    return np.where(T >= t0, 1.0 - np.exp(-(T - t0) / tau), 0.0)


def test_settling_time_of_a_first_order_step_at_t0():
    y = first_order(0.5)
    r = np.ones_like(T)                          # step at t0: shows in the first row
    expected = T[np.argmax(np.exp(-T / 0.5) <= 0.02)]     # first sample inside the 2 % band
    assert settling_time(T, y, r) == pytest.approx(expected, abs=1e-12)
    assert abs(expected - 0.5 * math.log(50)) < 0.008
    assert overshoot_percent(T, y, r) == 0.0


def test_step_in_the_middle_is_measured_from_the_change():
    y = first_order(0.5, t0=2.0)
    r = np.where(T >= 2.0 - 1e-12, 1.0, 0.0)
    i_c, r_f, delta = reference_change(T, y, r)
    assert T[i_c] == pytest.approx(2.0) and r_f == 1.0 and delta == 1.0
    assert settling_time(T, y, r) == pytest.approx(0.5 * math.log(50), abs=0.008)


def test_second_order_overshoot_matches_the_analytic_value():
    zeta, wn = 0.3, 6.0
    wd = wn * math.sqrt(1 - zeta ** 2)
    phi = math.acos(zeta)
    y = 2.0 * (1 - np.exp(-zeta * wn * T) * np.sin(wd * T + phi) / math.sqrt(1 - zeta ** 2))
    r = np.full_like(T, 2.0)
    expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2))
    assert overshoot_percent(T, y, r) == pytest.approx(expected, rel=2e-3)
    ts = settling_time(T, y, r)
    envelope = -math.log(0.02 * math.sqrt(1 - zeta ** 2)) / (zeta * wn)   # upper bound
    assert 0 < ts <= envelope + 0.008


def test_downward_step_overshoot_uses_the_sign_of_the_change():
    y = np.interp(T, [0.0, 1.0, 2.0, 10.0], [1.0, -0.05, 0.0, 0.0])  # 5 % below the target
    r = np.zeros_like(T)
    r[0] = 1.0                                                    # reference 1 -> 0 at t = 0.008
    i_c, _, delta = reference_change(T, y, r)
    assert i_c == 1 and delta == -1.0
    assert overshoot_percent(T, y, r) == pytest.approx(5.0)
    # back inside |y| <= 0.02 for good once y >= -0.02, at t = 1.6 s; measured from t_c = 0.008 s
    assert settling_time(T, y, r) == pytest.approx(1.6 - 0.008, abs=0.0081)


def test_not_settled_and_no_change_give_none():
    y = 0.5 * np.ones_like(T)
    assert settling_time(T, y, np.ones_like(T)) is None          # 50 % off at the end
    assert settling_time(T, np.zeros_like(T), np.zeros_like(T)) is None   # no change at all
    assert overshoot_percent(T, np.zeros_like(T), np.zeros_like(T)) is None


def test_reference_missing_uses_the_final_output():
    y = first_order(0.5)
    assert settling_time(T, y, None) == pytest.approx(0.5 * math.log(50), abs=0.02)


def test_already_inside_the_band_settles_at_zero():
    y = np.ones_like(T)
    y[0] = 0.0
    r = np.ones_like(T)
    assert settling_time(T, y, r) == pytest.approx(0.008)
    y2 = 1.0 + 0.001 * np.sin(T)
    r2 = np.r_[0.0, np.ones(len(T) - 1)]
    assert settling_time(T, y2, r2) == 0.0


def test_peaks_contact_solve_times_fallbacks():
    assert peak_abs_deg(np.array([0.1, -math.pi / 9])) == pytest.approx(20.0)
    assert peak_abs_deg(None) is None
    c = np.zeros_like(T)
    assert last_nonzero_time(T, c) is None
    c[[100, 200]] = [1, -1]
    assert last_nonzero_time(T, c) == pytest.approx(T[200])
    s = np.r_[0.0, np.linspace(0.001, 0.1, 100)]
    med, p99 = solve_time_stats(s)
    assert med == pytest.approx(np.median(s[1:])) and p99 == pytest.approx(np.percentile(s[1:], 99))
    status = np.array([5, 0, 1, 1, 0, 2])                   # row 0 (t0) is not counted
    assert fallback_counts(status) == (3, {"1": 2, "2": 1})


def test_solve_time_stats_are_numpys_median_and_percentile():
    """Bit for bit what np.median and np.percentile(.., 99) give (computed without them: they
    import numpy.ma, issue 15), on lengths odd and even, ties, magnitudes over decades."""
    rng = np.random.default_rng(15)
    for n in [2, 3, 4, 5, 100, 101, 1250, 1251, 5001]:
        for s in (rng.lognormal(-8, 2, n), rng.integers(0, 4, n) * 1e-4,
                  np.full(n, 3e-4), rng.standard_normal(n)):
            med, p99 = solve_time_stats(s)
            assert med == float(np.median(s[1:])) and p99 == float(np.percentile(s[1:], 99))
            v = np.sort(s[1:])
            for q in (0.0, 0.25, 0.5, 0.9, 0.99, 1.0):
                assert linear_quantile(v, q) == float(np.quantile(v, q))
    s = np.r_[0.0, 1e-3, np.nan, 2e-3]
    assert all(math.isnan(x) for x in solve_time_stats(s))
    with np.errstate(invalid="ignore"):
        assert math.isnan(np.median(s[1:])) and math.isnan(np.percentile(s[1:], 99))


def test_compute_metrics_is_json_ready_and_tolerates_missing_signals():
    y = first_order(0.5)
    out = compute_metrics(T, {"depth": y, "reference": np.ones_like(T),
                              "delta_f": np.full_like(T, 0.1), "status": np.zeros_like(T)})
    assert out["settling_time_s"] == pytest.approx(settling_time(T, y, np.ones_like(T)))
    assert out["peak_abs_delta_c_deg"] is None and out["solve_time_median_s"] is None
    assert out["fallback_count"] == 0 and out["last_contact_time_s"] is None
    empty = compute_metrics(np.array([]), {})
    assert all(v in (None, {}, 0.02) for v in empty.values())


def test_metric_keys_name_what_compute_metrics_returns():
    assert tuple(compute_metrics(np.linspace(0.0, 1.0, 11), {})) == METRIC_KEYS
