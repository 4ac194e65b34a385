"""The aggregate report: statistics over the ok runs, failures, fallbacks, markdown."""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.campaign.plan import prepare_campaign
from orchestrator.campaign.report import build_report, render_markdown, stats

CAMPAIGN = """
name: camp
base: base.yaml
vary:
  k: {target: plant.k, linspace: {start: 0.5, stop: 1.5, num: 5}}
metrics: [settling_time_s, overshoot_percent, completed, run.steps_done]
"""


def row(i, k, status="ok", settling=None, fallbacks=0, by_status=None, contact=None):
    sm = {"settling_time_s": settling, "overshoot_percent": 10.0 * i,
          "peak_abs_delta_f_deg": 1.0 + i, "peak_abs_delta_c_deg": None,
          "last_contact_time_s": contact, "fallback_count": fallbacks,
          "fallbacks_by_status": by_status or {}}
    return {"run_id": f"run{i:04d}", "values": {"k": k}, "status": status,
            "failure_kind": None if status == "ok" else "fatal",
            "failure": None if status == "ok" else "plant: boom",
            "metrics": {"settling_time_s": settling, "overshoot_percent": 10.0 * i,
                        "completed": status == "ok", "run.steps_done": 100},
            "summary_metrics": sm if status == "ok" else None, "wall_time_s": 1.0}


@pytest.fixture()
def report(write_campaign):
    plan = prepare_campaign(write_campaign(CAMPAIGN))
    rows = [row(0, 0.5, settling=0.8), row(1, 0.75, settling=1.0, fallbacks=2,
                                           by_status={"3": 2}, contact=0.4),
            row(2, 1.0, settling=None), row(3, 1.25, status="failed"),
            row(4, 1.5, settling=0.9, fallbacks=1, by_status={"3": 1})]
    return build_report(plan, rows, 12.5)


def test_stats_percentiles_and_the_worst_run():
    s = stats([3.0, 1.0, 2.0], ["a", "b", "c"], 1, [5, 50, 95])
    assert s == {"n": 3, "missing": 1, "mean": 2.0, "std": 1.0, "min": 1.0,
                 "p5": pytest.approx(1.1), "p50": 2.0, "p95": pytest.approx(2.9), "max": 3.0,
                 "max_run": "a"}
    assert stats([], [], 2, [50]) == {"n": 0, "missing": 2}


def test_runs_failures_and_fallbacks(report):
    r = report["runs"]
    assert r == {"planned": 5, "done": 5, "ok": 4, "failed": 1, "failure_rate": 0.2,
                 "failures_by_kind": {"fatal": 1}, "not_settled": 1, "with_planing_contact": 1,
                 "with_fallbacks": 2}
    assert report["complete"] is True and report["fallbacks_by_status"] == {"3": 3}
    assert report["failed_runs"] == [{"run_id": "run0003", "values": {"k": 1.25},
                                      "failure_kind": "fatal", "failure": "plant: boom"}]
    assert report["factors"]["k"]["min"] == 0.5 and report["factors"]["k"]["max"] == 1.5


def test_metric_distributions_are_over_the_ok_runs(report):
    m = report["metrics"]
    assert list(m) == ["settling_time_s", "overshoot_percent", "peak_abs_delta_f_deg",
                       "peak_abs_delta_c_deg", "last_contact_time_s", "fallback_count",
                       "run.steps_done"]                       # completed: not a number
    assert m["settling_time_s"]["n"] == 3 and m["settling_time_s"]["missing"] == 1
    assert m["settling_time_s"]["p50"] == pytest.approx(0.9)
    assert m["settling_time_s"]["max_run"] == "run0001"
    assert m["overshoot_percent"]["max"] == 40.0               # run0003 (failed) left out
    assert m["peak_abs_delta_f_deg"]["mean"] == pytest.approx(np.mean([1, 2, 3, 5]))
    assert m["peak_abs_delta_c_deg"] == {"n": 0, "missing": 4}
    assert m["fallback_count"]["max"] == 2.0


def test_markdown_has_the_tables(report):
    md = render_markdown(report, ["envelope_z.png"])
    assert md.startswith("# Campaign camp\n")
    assert "**Runs**: 5 of 5 done; 4 ok, 1 failed (failure rate 20.0 %, by kind: fatal 1)" in md
    assert "1 not settled, 1 with planing contact, 2 with controller fallbacks (steps by " \
           "status: 3: 3)" in md
    assert "| settling_time_s | 3 | 1 | 0.8 | 0.81 | 0.85 | 0.9 | 0.95 | 0.99 | 1 | run0001 |" \
        in md
    assert "| run0003 | k=1.25 | fatal | plant: boom |" in md
    assert "![envelope_z.png](envelope_z.png)" in md
