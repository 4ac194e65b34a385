"""Checking a campaign against its base scenario and the FMUs' modelDescriptions."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.campaign.errors import CampaignError
from orchestrator.campaign.plan import prepare_campaign
from orchestrator.errors import ScenarioError

GOOD = """
name: camp
base: base.yaml
overrides: {run: {stop_time: 0.8}}
vary:
  k: {target: plant.k, uniform: {low: 0.5, high: 1.5}}
  z_cmd: {target: "events[0].controller.z_ref", values: [0.5, 1.0]}
  mode: {target: controller.mode, choice: [p, neg]}
samples: 3
seed: 1
"""


def test_a_good_campaign_gives_every_run_and_a_self_contained_base(write_campaign, tmp_path):
    plan = prepare_campaign(write_campaign(GOOD))
    assert plan.name == "camp" and len(plan.runs) == 6 and plan.steps == 80
    assert plan.factors == ("k", "z_cmd", "mode")
    fmu = plan.base_doc["system"]["instances"]["plant"]["fmu"]
    assert Path(fmu).is_absolute() and Path(fmu) == (tmp_path / "fmus" / "Plant.fmu").resolve()
    assert "output" not in plan.base_doc["run"] and plan.base_doc["run"]["stop_time"] == 0.8
    doc = plan.document(plan.runs[4])
    point = plan.runs[4].values
    assert doc["name"] == "camp.run0004"
    assert doc["system"]["instances"]["plant"]["parameters"]["k"] == point["k"]
    assert doc["system"]["instances"]["controller"]["parameters"]["mode"] == point["mode"]
    assert doc["run"]["events"][0]["set"]["controller.z_ref"] == point["z_cmd"] == 1.0
    assert doc["run"]["events"][1]["set"]["controller.z_ref"] == 2.0


def test_an_input_target_goes_to_the_inputs_map(write_campaign):
    plan = prepare_campaign(write_campaign(GOOD.replace(
        '"events[0].controller.z_ref"', "controller.z_ref")))
    doc = plan.document(plan.runs[0])
    assert doc["system"]["instances"]["controller"]["inputs"] == {"z_ref": 0.5}
    assert plan.targets["z_cmd"][0].section == "inputs"


def test_digest_is_stable_and_tracks_what_the_campaign_computes(write_campaign, tmp_path):
    path = write_campaign(GOOD)
    one, two = prepare_campaign(path), prepare_campaign(path)
    assert one.digest == two.digest and len(one.digest) == 64
    other = prepare_campaign(write_campaign(GOOD.replace("seed: 1", "seed: 2"), "c2.yaml"))
    assert other.parts["runs"] != one.parts["runs"]
    assert other.parts["scenario"] == one.parts["scenario"]
    executor = prepare_campaign(write_campaign(GOOD + "executor: {kind: dask, workers: 3}\n"
                                               "report: {percentiles: [50]}\n", "c3.yaml"))
    assert executor.digest == one.digest            # where and how it is reported: same results
    (tmp_path / "fmus" / "Plant.fmu").write_bytes((tmp_path / "fmus" / "Plant.fmu").read_bytes()
                                                  + b"\0")
    assert prepare_campaign(path).parts["scenario"] != one.parts["scenario"]


def errors(write_campaign, text):
    with pytest.raises(CampaignError) as info:
        prepare_campaign(write_campaign(text))
    return [str(p) for p in info.value.problems]


def test_targets_are_checked_against_the_fmus(write_campaign):
    found = errors(write_campaign, GOOD.replace("plant.k,", "plant.kk,")
                   .replace("controller.mode", "controler.mode")
                   .replace('"events[0].controller.z_ref"', "plant.z"))
    assert found == [
        "vary.k.target: plant has no variable 'kk'; did you mean 'k'?",
        "vary.z_cmd.target: plant.z has causality output; a factor sets a parameter, an input's "
        "start value or an event's value",
        "vary.mode.target: the base scenario has no instance 'controler'; did you mean "
        "'controller'?"]


def test_values_are_type_checked_per_value(write_campaign):
    found = errors(write_campaign, GOOD.replace("choice: [p, neg]", "choice: [p, 3.5]")
                   .replace("values: [0.5, 1.0]", "values: [0.5, x]"))
    assert found == ["vary.z_cmd.values[1]: controller.z_ref is a Real variable and expects a "
                     "number, got 'x'",
                     "vary.mode.choice[1]: controller.mode is a String variable and expects a "
                     "string (or an integer, written as its digits), got 3.5"]


def test_event_targets_must_fit_the_events(write_campaign):
    found = errors(write_campaign, GOOD.replace("events[0].controller.z_ref",
                                                "events[0].controller.kp"))
    assert found == ["vary.z_cmd.target: run.events[0] does not set controller.kp (it sets "
                     "controller.z_ref)"]


def test_overrides_problems_carry_the_overrides_path(write_campaign):
    found = errors(write_campaign, GOOD.replace("{stop_time: 0.8}", "{stop_tme: 0.8}"))
    assert found == ["overrides.run.stop_tme: unknown key 'stop_tme'; did you mean 'stop_time'?"]


def test_every_run_passes_the_orchestrator_checks(write_campaign):
    text = GOOD.replace("overrides: {run: {stop_time: 0.8}}", "") \
        .replace("k: {target: plant.k, uniform: {low: 0.5, high: 1.5}}",
                 "k: {target: plant.k, values: [1.0]}\n  stop: {target: plant.z0, values: [0.0]}")
    text = text.replace("samples: 3", "samples: 1")
    assert len(prepare_campaign(write_campaign(text)).runs) == 2
    # an event time beyond a shortened run: every run fails the checks the same way, once
    found = errors(write_campaign, GOOD.replace("stop_time: 0.8", "stop_time: 0.3"))
    assert len(found) == 1 and found[0].startswith("overrides: run.events[1].time:")
    assert "(run run0000, run0001, run0002 and 3 more; run0000: k=" in found[0]


def test_unknown_metric_names_get_a_suggestion(write_campaign):
    found = errors(write_campaign, GOOD + "metrics: [setling_time_s, run.steps_done]\n")
    assert found == ["metrics[0]: unknown metric 'setling_time_s'; did you mean "
                     "'settling_time_s'?; a dotted name is a path into summary.json (e.g. "
                     "run.steps_done)"]


def test_missing_base_or_fmu(write_campaign, tmp_path):
    assert errors(write_campaign, GOOD.replace("base.yaml", "nope.yaml"))[0].startswith(
        "base: base scenario not found:")
    (tmp_path / "fmus" / "Plant.fmu").unlink()
    with pytest.raises(ScenarioError, match="FMU file not found"):
        prepare_campaign(write_campaign(GOOD))
