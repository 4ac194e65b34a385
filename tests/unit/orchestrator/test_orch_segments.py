"""Per-manoeuvre segments and the outcome rules of the metrics, on signals with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from orch_testkit import CTRL_R, CTRL_U, CTRL_Y, PLANT_U, PLANT_Y

from orchestrator.master import RunOutcome, StopInfo
from orchestrator.metrics import (SEGMENT_KEYS, compute_segments, end_reason, null_reasons,
                                  segment_starts)
from orchestrator.plan import (Assignment, FmuInfo, Link, MasterConfig, RunPlan, TimedEvent)
from orchestrator.runner import compute_run_metrics

H = 0.008
T = np.round(np.arange(0, 4 * 1000 + 1) * H, 12)        # 32 s, four manoeuvres of 8 s
TARGETS = (1.0, 0.0, -1.0, 2.0)
STARTS = [0, 1000, 2000, 3000]
TAU = 0.5


def staircase():
    """Reference with a step at each start and a first-order response to it."""
    r = np.empty_like(T)
    y = np.empty_like(T)
    before_y = 0.0
    for i, (i0, target) in enumerate(zip(STARTS, TARGETS)):
        i1 = STARTS[i + 1] if i + 1 < len(STARTS) else len(T)
        r[i0:i1] = target
        y[i0:i1] = target + (before_y - target) * np.exp(-(T[i0:i1] - T[i0]) / TAU)
        before_y = target + (before_y - target) * math.exp(-(T[i1 - 1] + H - T[i0]) / TAU)
    return y, r


def expected_settling():
    """First multiple of H after which exp(-t/tau) <= 0.02 for good."""
    k = np.arange(0, 1000)
    return float(k[np.argmax(np.exp(-k * H / TAU) <= 0.02)] * H)


def test_every_reference_change_opens_a_segment_with_its_own_numbers():
    y, r = staircase()
    status = np.zeros_like(T)
    status[2001:2011] = 2                                      # 10 fallback steps in segment 3
    segs = compute_segments(T, y, r, status, STARTS)
    assert [s["index"] for s in segs] == [0, 1, 2, 3]
    assert tuple(segs[0]) == SEGMENT_KEYS
    assert [s["start_time_s"] for s in segs] == pytest.approx([0.0, 8.0, 16.0, 24.0])
    assert [s["end_time_s"] for s in segs] == pytest.approx([8.0, 16.0, 24.0, 32.0])
    assert [s["target"] for s in segs] == list(TARGETS)
    # changes: the first against the initial output, the others against the target before
    assert [s["change"] for s in segs] == pytest.approx([1.0, -1.0, -1.0, 3.0])
    for s in segs:
        assert s["settling_time_s"] == pytest.approx(expected_settling(), abs=1e-9)
        assert s["overshoot_percent"] == 0.0 and s["null_reasons"] == {}
        assert s["samples"] == 1000
    assert segs[3]["peak_abs_error"] == pytest.approx(3.0, abs=1e-3)
    assert segs[2]["samples_by_status"] == {"0": 990, "2": 10}
    assert segs[0]["samples_by_status"] == {"0": 1000}


def test_a_segment_that_does_not_settle_or_does_not_change_says_why():
    y, r = staircase()
    y = y.copy()
    y[1990:2001] = 0.5                                        # segment 2 ends 0.5 off target
    r2 = r.copy()
    r2[3000:] = -1.0                                          # the last event repeats -1
    segs = compute_segments(T, y, r2, None, STARTS)
    assert segs[1]["settling_time_s"] is None
    assert segs[1]["null_reasons"]["settling_time_s"].startswith(
        "not settled: |error| = 0.5 at t = 16 s, outside the 2 % band (0.02)")
    assert segs[1]["overshoot_percent"] is not None           # 0.5 above 0 on a downward step
    assert segs[3]["settling_time_s"] is None and segs[3]["overshoot_percent"] is None
    assert segs[3]["null_reasons"]["settling_time_s"] == ("no change: the target equals the "
                                                          "value before")
    assert segs[0]["samples_by_status"] == {}
    assert segs[0]["null_reasons"]["samples_by_status"] == "no status signal"


def test_the_last_segment_of_a_run_ended_early_has_no_step_response():
    y, r = staircase()
    n = 2500                                                   # ended in segment 3
    diverging = y[:n].copy()
    diverging[2001:] = np.linspace(-1.0, 9.0, n - 2001)     # row 2000 still ends segment 2
    segs = compute_segments(T[:n], diverging, r[:n], None, STARTS, ended_early="cut short")
    assert len(segs) == 3
    assert segs[2]["settling_time_s"] is None and segs[2]["overshoot_percent"] is None
    assert segs[2]["null_reasons"] == {"settling_time_s": "cut short",
                                       "overshoot_percent": "cut short",
                                       "samples_by_status": "no status signal"}
    assert segs[2]["peak_abs_error"] == pytest.approx(10.0)  # the fact, not a percentage
    assert segs[1]["settling_time_s"] == pytest.approx(expected_settling(), abs=1e-9)


def test_segment_starts_come_from_the_events_else_from_the_reference_change():
    y, r = staircase()
    assert segment_starts(len(T), [3000, 0, 1000, 2000, 1000, 9999], T, y, r) == STARTS
    step = np.where(T >= 8.0 - 1e-12, 1.0, 0.0)               # driven, no event: one change
    assert segment_starts(len(T), [], T, np.zeros_like(T), step) == [1000]
    assert segment_starts(len(T), [], T, np.zeros_like(T), np.zeros_like(T)) == []
    assert segment_starts(len(T), [0], T, y, None) == []
    assert compute_segments(T, y, None, None, STARTS) == []


def test_null_reasons_explain_every_null_run_level_value():
    metrics = {"settling_time_s": None, "overshoot_percent": 3.0, "peak_abs_delta_c_deg": None,
               "last_contact_time_s": None, "fallback_count": 0}
    reasons = null_reasons(metrics, [], None, {"peak_abs_delta_c_deg": "no delta_c signal",
                                               "last_contact_time_s": "never in contact"})
    assert reasons == {"settling_time_s": "no reference change",
                       "peak_abs_delta_c_deg": "no delta_c signal",
                       "last_contact_time_s": "never in contact"}
    ended = end_reason(False, 0.504, "stop condition plant.z |.| > 10 met")
    assert ended == ("the run did not complete: it ended at t = 0.504 s (stop condition "
                     "plant.z |.| > 10 met)")
    assert end_reason(True, 10.0, None) is None
    assert null_reasons({"settling_time_s": None}, [], ended, {}) == {"settling_time_s": ended}


def _plan(n_steps):
    cfg = MasterConfig(start_time=0.0, step_size=H, n_steps=n_steps,
                       order=("controller", "plant"),
                       links=(Link(PLANT_Y, CTRL_Y), Link(CTRL_U, PLANT_U)),
                       events=(TimedEvent(0, 0.0, (Assignment(CTRL_R, 1.0),)),
                               TimedEvent(1000, 8.0, (Assignment(CTRL_R, 0.0),))))
    fmus = (FmuInfo("controller", "/c.fmu", "C", "g1", "C"),
            FmuInfo("plant", "/p.fmu", "P", "g2", "P"))
    return RunPlan(name="t", source="t.yaml", fmus=fmus, master=cfg, record=(PLANT_Y,),
                   metric_signals={"depth": PLANT_Y, "reference": CTRL_R})


def test_a_run_ended_by_a_stop_condition_has_null_step_response_metrics():
    t = T[:1501]
    y = np.where(t < 8.0, 1.0 - np.exp(-t / TAU), 1.0 - 9.0 * (t - 8.0))   # diverges after 8 s
    r = np.where(t < 8.0 - 1e-12, 1.0, 0.0)
    stop = StopInfo(12.0, "plant", "condition", "", "step", "stop condition plant.y < -30 met")
    outcome = RunOutcome(False, 1500, 12.0, stop, 1.0, 0.1)
    m = compute_run_metrics(_plan(2000), outcome, t, {"depth": y, "reference": r})
    assert m["settling_time_s"] is None and m["overshoot_percent"] is None
    assert m["null_reasons"]["overshoot_percent"] == (
        "the run did not complete: it ended at t = 12 s (stop condition plant.y < -30 met)")
    first, last = m["segments"]
    assert first["settling_time_s"] == pytest.approx(expected_settling(), abs=1e-9)
    assert last["start_time_s"] == pytest.approx(8.0) and last["overshoot_percent"] is None
    assert last["null_reasons"]["overshoot_percent"] == "cut short: the run ended at t = 12 s"
    assert m["null_reasons"]["peak_abs_delta_f_deg"] == "no delta_f signal"
    completed = RunOutcome(True, 1500, 12.0, None, 1.0, 0.1)
    m = compute_run_metrics(_plan(1500), completed, t, {"depth": y, "reference": r})
    assert m["overshoot_percent"] == pytest.approx(100 * 35.0)   # a completed run: the number
