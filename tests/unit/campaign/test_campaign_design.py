"""The runs of a campaign: grid order, reproducible draws, applying values to a scenario."""

from __future__ import annotations

import copy

import pytest

from orchestrator.campaign.design import apply_target, expand, merge, parse_target, \
    run_document
from orchestrator.campaign.schema import parse_campaign


def campaign(vary, **kw):
    return parse_campaign({"base": "b.yaml", "vary": vary, **kw}, "c.yaml")


def test_grid_is_crossed_in_declaration_order_first_factor_slowest():
    runs = expand(campaign({"a": {"target": "p.a", "values": [1, 2]},
                            "b": {"target": "p.b", "linspace": {"start": 0.0, "stop": 1.0,
                                                                "num": 3}}}))
    assert [r.run_id for r in runs] == [f"run{i:04d}" for i in range(6)]
    assert [tuple(r.values.values()) for r in runs] == [
        (1, 0.0), (1, 0.5), (1, 1.0), (2, 0.0), (2, 0.5), (2, 1.0)]


def test_random_draws_are_reproducible_in_bounds_and_seed_dependent():
    vary = {"k": {"target": "p.k", "uniform": {"low": 0.8, "high": 1.2}}}
    one = [r.values["k"] for r in expand(campaign(vary, samples=16, seed=1))]
    again = [r.values["k"] for r in expand(campaign(vary, samples=16, seed=1))]
    other = [r.values["k"] for r in expand(campaign(vary, samples=16, seed=2))]
    assert one == again and one != other
    assert all(0.8 <= k < 1.2 for k in one) and len(set(one)) == 16
    assert all(isinstance(k, float) for k in one)


def test_each_factor_has_its_own_stream():
    k = {"target": "p.k", "uniform": {"low": 0.8, "high": 1.2}}
    alone = [r.values["k"] for r in expand(campaign({"k": k}, samples=5, seed=7))]
    w = {"target": "p.w", "normal": {"mean": 0.0, "std": 1.0}}
    both = [r.values["k"] for r in expand(campaign({"w": w, "k": k}, samples=5, seed=7))]
    assert alone == both


def test_grid_points_share_the_random_draws_and_choice_picks_from_the_list():
    runs = expand(campaign({"g": {"target": "p.g", "values": ["x", "y"]},
                            "c": {"target": "c.mode", "choice": ["a", "b", "c"]},
                            "k": {"target": "p.k", "uniform": {"low": 0.0, "high": 1.0}}},
                           samples=3, seed=0))
    assert len(runs) == 6
    first = [(r.values["c"], r.values["k"]) for r in runs[:3]]
    second = [(r.values["c"], r.values["k"]) for r in runs[3:]]
    assert first == second and all(c in "abc" for c, _ in first)
    assert [r.values["g"] for r in runs] == ["x"] * 3 + ["y"] * 3


def test_run_ids_widen_beyond_ten_thousand_runs():
    runs = expand(campaign({"a": {"target": "p.a", "linspace": {"start": 0, "stop": 1,
                                                                "num": 10001}}}))
    assert runs[0].run_id == "run00000" and runs[-1].run_id == "run10000"


def test_merge_is_deep_for_mappings_and_replaces_lists():
    base = {"run": {"stop_time": 10.0, "events": [1, 2]}, "x": 1}
    out = merge(base, {"run": {"stop_time": 3.0, "events": [3]}, "y": {"z": 1}})
    assert out == {"run": {"stop_time": 3.0, "events": [3]}, "x": 1, "y": {"z": 1}}
    assert base["run"]["stop_time"] == 10.0


DOC = {"system": {"instances": {"plant": {"fmu": "p.fmu", "parameters": {"k": 1.0}},
                                "controller": {"fmu": "c.fmu"}}},
       "run": {"stop_time": 1.0, "events": [{"time": 0.0, "set": {"controller.z_ref": 1.0}},
                                             {"time": 0.5, "set": {"controller.z_ref": 2.0}}]}}


def test_apply_start_values_and_event_values():
    doc = copy.deepcopy(DOC)
    apply_target(doc, parse_target("plant.k"), 0.8)
    apply_target(doc, parse_target("plant.w0"), 0.1)
    inp = parse_target("controller.z_ref")
    apply_target(doc, type(inp)(inp.text, inp.instance, inp.variable, None, "inputs"), 0.5)
    apply_target(doc, parse_target("events[1].controller.z_ref"), 1.5)
    assert doc["system"]["instances"]["plant"]["parameters"] == {"k": 0.8, "w0": 0.1}
    assert doc["system"]["instances"]["controller"]["inputs"] == {"z_ref": 0.5}
    assert [e["set"]["controller.z_ref"] for e in doc["run"]["events"]] == [1.0, 1.5]
    apply_target(doc, parse_target("events[*].controller.z_ref"), 3.0)
    assert [e["set"]["controller.z_ref"] for e in doc["run"]["events"]] == [3.0, 3.0]
    assert DOC["run"]["events"][1]["set"]["controller.z_ref"] == 2.0


@pytest.mark.parametrize("target, message", [
    ("events[2].controller.z_ref", r"run.events has 2 events; there is no events\[2\]"),
    ("events[0].controller.kp", r"run.events\[0\] does not set controller.kp \(it sets "
                                r"controller.z_ref\)"),
    ("events[*].plant.k", "no event of run.events sets plant.k"),
    ("nope.k", "the scenario has no instance 'nope'"),
])
def test_apply_refuses_targets_that_do_not_fit(target, message):
    with pytest.raises(ValueError, match=message):
        apply_target(copy.deepcopy(DOC), parse_target(target), 1.0)


def test_run_document_names_the_run_and_leaves_the_base_alone():
    runs = expand(campaign({"k": {"target": ["plant.k", "plant.z0"], "values": [0.9]}}))
    targets = {"k": (parse_target("plant.k"), parse_target("plant.z0"))}
    doc = run_document(DOC, targets, runs[0], "camp.run0000")
    assert doc["name"] == "camp.run0000"
    assert doc["system"]["instances"]["plant"]["parameters"] == {"k": 0.9, "z0": 0.9}
    assert DOC["system"]["instances"]["plant"]["parameters"] == {"k": 1.0}
