"""Campaign file schema: shapes, cross-key rules, messages with YAML paths."""

from __future__ import annotations

import pytest

from orchestrator.campaign.errors import CampaignError
from orchestrator.campaign.schema import DEFAULT_METRICS, load_campaign, parse_campaign

GOOD = {"base": "base.yaml", "vary": {"k": {"target": "plant.k",
                                            "uniform": {"low": 0.8, "high": 1.2}}},
        "samples": 4, "seed": 1}


def problems(data):
    with pytest.raises(CampaignError) as info:
        parse_campaign(data, "c.yaml")
    return [str(p) for p in info.value.problems]


def test_minimal_random_campaign_gets_defaults():
    c = parse_campaign(GOOD, "c.yaml", default_name="c")
    assert c.name == "c" and c.metrics == list(DEFAULT_METRICS)
    assert c.vary["k"].kind == "uniform" and c.vary["k"].is_random
    assert c.vary["k"].targets == ("plant.k",)
    assert c.executor.kind == "local" and c.keep_runs is False and c.trace.max_points == 501


def test_unknown_key_gets_a_suggestion_with_its_path():
    data = {**GOOD, "vary": {"k": {"target": "plant.k", "unifrom": {"low": 0, "high": 1}}}}
    found = problems(data)
    assert "vary.k.unifrom: unknown key 'unifrom'; did you mean 'uniform'?" in found
    assert any(p.startswith("samplez: unknown key 'samplez'; did you mean 'samples'?")
               for p in problems({**GOOD, "samplez": 3}))


def test_a_factor_takes_exactly_one_kind_of_values():
    data = {**GOOD, "vary": {"k": {"target": "plant.k", "values": [1.0],
                                   "uniform": {"low": 0, "high": 1}}}}
    assert problems(data) == ["vary.k: give exactly one of values, linspace (grid) or uniform, "
                              "normal, choice (random); got values, uniform"]


def test_random_factors_need_samples_and_seed_and_a_grid_refuses_them():
    found = problems({"base": "b.yaml", "vary": GOOD["vary"]})
    assert found == ["samples: required with random factors (k)",
                     "seed: required with random factors (k)"]
    grid = {"base": "b.yaml", "vary": {"k": {"target": "plant.k", "values": [1, 2]}},
            "samples": 3}
    assert problems(grid)[0].startswith("samples: only used with random factors")


@pytest.mark.parametrize("target", ["k", "plant", "events[x].plant.k", "events[0]plant.k"])
def test_bad_target_strings_are_refused(target):
    data = {**GOOD, "vary": {"k": {"target": target, "uniform": {"low": 0, "high": 1}}}}
    assert problems(data) == [f"vary.k.target: '{target}' is not a target: write "
                              "instance.variable or events[i].instance.variable"]


def test_targets_as_a_list_and_event_targets_are_accepted():
    data = {"base": "b.yaml", "vary": {
        "V": {"target": ["plant.V", "controller.V"], "values": [70.0, 80.0]},
        "z": {"target": "events[0].controller.z_ref", "linspace": {"start": 0.5, "stop": 1.5,
                                                                   "num": 3}},
        "all": {"target": "events[*].controller.kp", "values": [1.0]}}}
    c = parse_campaign(data, "c.yaml")
    assert c.vary["V"].targets == ("plant.V", "controller.V") and c.random_factors == []


def test_value_rules():
    bad_range = {**GOOD, "vary": {"k": {"target": "plant.k",
                                        "uniform": {"low": 1.2, "high": 0.8}}}}
    assert problems(bad_range) == ["vary.k.uniform: high (0.8) must be greater than low (1.2)"]
    assert problems({**GOOD, "vary": {"k": {"target": "plant.k", "values": []}}})[0] == \
        "vary.k.values: give at least one value"
    assert "vary.k.normal.std" in problems({**GOOD, "vary": {"k": {
        "target": "plant.k", "normal": {"mean": 1.0, "std": 0.0}}}})[0]
    assert problems({**GOOD, "vary": {}})[0].startswith("vary:")


def test_names_and_cross_references():
    found = problems({**GOOD, "vary": {"status": GOOD["vary"]["k"]},
                      "report": {"failure_map": ["kk"]}})
    assert "vary.status: factor name 'status' is also a column of the results (fixed column " \
           "or metric)" in found
    assert "report.failure_map[0]: unknown factor 'kk'" in found
    assert problems({**GOOD, "executor": {"scheduler": "tcp://x:1"}}) == \
        ["executor.scheduler: a scheduler address needs kind: dask"]
    assert problems({**GOOD, "metrics": ["a", "a"]}) == ["metrics: a metric is listed twice"]


def test_file_level_errors(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("")
    with pytest.raises(CampaignError, match="the file is empty, expected a mapping"):
        load_campaign(path)
    path.write_text("base: [unclosed\n")
    with pytest.raises(CampaignError, match=r"malformed YAML, line 2, column 1"):
        load_campaign(path)
    with pytest.raises(CampaignError, match="cannot read the file"):
        load_campaign(tmp_path / "missing.yaml")
    path.write_text("base: b.yaml\nvary: {k: {target: p.k, values: [1]}}\n")
    assert load_campaign(path).name == "c"


def test_a_bad_value_of_a_list_is_named_by_its_index():
    data = {"base": "base.yaml", "vary": {"k": {"target": "plant.k",
                                                "values": [1.0, float("nan"), 2.0]}}}
    assert problems(data) == ["vary.k.values[1]: value must be finite, got nan"]


@pytest.mark.parametrize("change, path", [
    ({"samples": 10**400}, "samples"), ({"samples": 100_001}, "samples"),
    ({"vary": {"k": {"target": "plant.k", "linspace": {"start": 0, "stop": 1, "num": 10**12}}},
      "samples": None, "seed": None}, "vary"),
])
def test_a_design_beyond_the_run_limit_is_refused_before_expanding(change, path):
    data = {k: v for k, v in {**GOOD, **change}.items() if v is not None}
    found = problems(data)
    assert any(p.startswith(f"{path}: the campaign has ") and "more than the limit of 100000"
               in p for p in found), found


def test_a_design_at_the_run_limit_is_accepted():
    assert parse_campaign({**GOOD, "samples": 100_000}, "c.yaml").samples == 100_000
