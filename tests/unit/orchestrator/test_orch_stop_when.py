"""Scenario stop conditions: schema, checks against the modelDescription, master timing."""

from __future__ import annotations

import pytest
from orch_testkit import PLANT_Y, loop_pair
from test_orch_checks import data, plan, problems
from test_orch_master import config, run

from orchestrator.errors import ScenarioError
from orchestrator.plan import StopWhen
from orchestrator.schema import parse_scenario


def with_stop(*conds):
    d = data()
    d["run"]["stop_when"] = list(conds)
    return d


def test_stop_condition_needs_exactly_one_bound():
    for bad in ({"signal": "plant.z"}, {"signal": "plant.z", "above": 1.0, "below": 0.0}):
        with pytest.raises(ScenarioError, match=r"run\.stop_when\[0\].*exactly one of above"):
            parse_scenario(with_stop(bad), "t.yaml")


def test_stop_condition_signal_is_checked_with_a_suggestion():
    found = problems(with_stop({"signal": "plant.zz", "abs_above": 10.0}))
    assert any(p.path == "run.stop_when[0].signal" and "did you mean 'z'" in p.message
               for p in found)


def test_stop_condition_resolves_into_the_master_config():
    p = plan(with_stop({"signal": "plant.z", "abs_above": 10.0, "reason": "diverged"}))
    (cond,) = p.master.stop_when
    assert cond.ref.key == "plant.z" and cond.kind == "abs_above" and cond.threshold == 10.0
    assert cond.violated(-10.5) and not cond.violated(9.9) and cond.violated(float("nan"))


def test_master_stops_at_the_first_point_past_the_bound_and_keeps_the_rows():
    # y_{k+1} = y_k + h (1 - y_k) from 0: 0, 0.1, 0.19, 0.271, 0.3439 ...
    cond = StopWhen(PLANT_Y, "above", 0.25, "test bound")
    outcome, table = run(loop_pair(y0=0.0), config(n=10, stop_when=(cond,)))
    assert not outcome.completed
    assert outcome.stop.status == "condition" and outcome.stop.instance == "plant"
    assert outcome.steps_done == 3 and outcome.stop.time == pytest.approx(0.3)
    assert "plant.y > 0.25" in outcome.stop.message and "test bound" in outcome.stop.message
    assert table.column("plant.y")[-1] == pytest.approx(0.271)
