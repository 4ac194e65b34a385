"""Report plug-ins: the generic core without the vehicle, the vehicle report, user reports,
and the figure pieces that must stay readable (status strip, envelopes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from orch_testkit import controller_md, plant_md
from test_orch_checks import data, plan, problems

from orchestrator.errors import ScenarioError
from orchestrator.master import RunOutcome
from orchestrator.plots import envelope, status_colour, status_strip
from orchestrator.recorder import Table
from orchestrator.reports import Report, load_report, report_class
from orchestrator.reports.supercav import METRIC_KEYS, SupercavReport
from orchestrator.runner import applied_inputs, compute_run_metrics, output_files
from orchestrator.schema import parse_scenario

T = np.round(np.arange(0, 251) * 0.008, 12)


def doc(report=None, metrics=None, **over):
    """A scenario of the test loop, with ``report`` and ``metrics`` at the top level."""
    d = data(**over)
    if report is not None:
        d["report"] = report
    if metrics is not None:
        d["metrics"] = metrics
    return d


def test_without_report_the_vehicle_report_keeps_every_older_scenario_as_it_was():
    p = plan(data())
    assert p.report == "supercav"
    assert p.metric_signals["depth"].key == "plant.z"
    assert p.metric_signals["delta_f"].key == "controller.delta_f"
    assert output_files(p)[2:4] == ["fig1_states.png", "fig2_controls.png"]


def test_the_generic_report_knows_no_vehicle_names():
    p = plan(doc("generic", {"output": "plant.z", "reference": "controller.z_ref",
                             "status": "controller.status"}))
    assert p.report == "generic"
    assert {r: v.key for r, v in p.metric_signals.items()} == {
        "output": "plant.z", "reference": "controller.z_ref", "status": "controller.status"}
    assert plan(doc("generic")).metric_signals == {}              # no lookup by the vehicle's names
    y = 1.0 - np.exp(-T / 0.3)
    outcome = RunOutcome(True, 250, 2.0, None, 0.1, 0.1)
    generic = plan(doc("generic", {"output": "plant.z", "reference": "controller.z_ref"}))
    m = compute_run_metrics(generic, outcome, T, {"output": y, "reference": np.ones_like(T)})
    assert "peak_abs_delta_f_deg" not in m and "last_contact_time_s" not in m
    assert m["settling_time_s"] == pytest.approx(T[np.argmax(np.exp(-T / 0.3) <= 0.02)])
    assert set(m["segments"][0]) == {"index", "start_time_s", "end_time_s", "target", "change",
                                     "settling_time_s", "overshoot_percent", "peak_abs_error",
                                     "samples", "samples_by_status", "null_reasons"}
    assert m["null_reasons"]["fallback_count"] == "no status signal"


def test_report_names_and_metrics_keys_are_checked_against_the_report():
    (p,) = problems(doc("supercv"))
    assert p.path == "report" and p.message.startswith("unknown report 'supercv'; shipped: "
                                                       "generic, supercav")
    msgs = [str(p) for p in problems(doc("generic", {"depth": "plant.z",
                                                     "deflection_limit_deg": -1.0}))]
    assert msgs[0].startswith("metrics.depth: unknown key 'depth' for report 'generic'; "
                              "allowed: settling_band, output, reference, status, solve_time")
    assert msgs[1].startswith("metrics.deflection_limit_deg: unknown key")
    with pytest.raises(ScenarioError, match=r"metrics\.deflection_limit_deg: Input should be "
                                            r"greater than 0"):
        plan(doc(metrics={"deflection_limit_deg": -1.0}))
    with pytest.raises(ScenarioError, match=r"metrics\.delta_ff: unknown key 'delta_ff' for "
                                            r"report 'supercav'; did you mean 'delta_f'\?"):
        parse_scenario(doc(metrics={"delta_ff": "controller.delta_f"}), "t.yaml")


def test_a_report_of_ones_own_is_named_module_colon_class():
    assert report_class("orchestrator.reports.supercav:SupercavReport") is SupercavReport
    with pytest.raises(ValueError, match="is not a subclass of orchestrator.reports.Report"):
        report_class("pathlib:Path")
    with pytest.raises(ValueError, match="cannot load report 'nope.nothing:X'"):
        report_class("nope.nothing:X")
    assert isinstance(load_report("generic"), Report)


def test_vehicle_metrics_keep_their_order_and_the_old_import_path():
    from orchestrator.metrics import METRIC_KEYS as OLD_KEYS, compute_metrics
    assert OLD_KEYS == METRIC_KEYS
    assert tuple(compute_metrics(T, {})) == METRIC_KEYS


def test_the_plant_input_is_the_applied_command_when_it_differs():
    p = plan(data(system__coupling={"scheme": "jacobi"}))
    u = np.sin(T)
    later = np.r_[u[0], u[:-1]]                        # what a Jacobi plant got: one step later
    table = Table(("controller.delta_f", "plant.delta_f", "controller.delta_c", "plant.delta_c"),
                  T, np.c_[u, later, u, u])
    applied = applied_inputs(p, table)
    assert list(applied) == ["delta_f"]                # delta_c: the same values, not drawn
    np.testing.assert_array_equal(applied["delta_f"], later)


def test_status_strip_gives_any_integer_a_colour_and_a_legend_entry():
    from matplotlib.figure import Figure
    status = np.r_[0, np.zeros(100), np.full(50, 6), np.full(50, 17), np.full(50, -3)]
    t = np.arange(len(status)) * 0.008
    ax = Figure().subplots()
    handles = status_strip(ax, t, status, {0: "certified"})
    labels = [h.get_label() for h in handles]
    assert labels == ["status 0: certified (40 % of the steps)", "status 6 (20 % of the steps)",
                      "status 17 (20 % of the steps)", "status -3 (20 % of the steps)"]
    colours = [h.get_facecolor() for h in handles]
    assert len(set(colours)) == 4                      # -3 and 17 share no colour in one strip
    assert status_colour(0) == "#2ca02c" and status_colour(6) == status_colour(6)
    assert len(ax.collections) == 4                    # one bar collection per code
    assert status_strip(Figure().subplots(), t, None) == []


def test_envelope_keeps_the_extremes_of_a_chattering_command():
    from matplotlib.figure import Figure
    t = np.arange(0, 1251) * 0.008
    x = np.where(np.arange(1251) % 2, 20.0, -20.0)     # bang-bang every sample
    ax = Figure().subplots()
    envelope(ax, t, x, "delta_f", "C0")
    (band,) = ax.collections
    ys = np.concatenate([p.vertices[:, 1] for p in band.get_paths()])
    assert ys.min() == -20.0 and ys.max() == 20.0
    (mean,) = ax.lines
    assert np.all(np.abs(mean.get_ydata()) <= 20.0 / 3 + 1e-9)   # bins of 3 samples or more
