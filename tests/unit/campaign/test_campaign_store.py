"""The output folder: manifest guard, rows that survive interruptions, the results table."""

from __future__ import annotations

import json

import numpy as np
import pytest

from orchestrator.campaign.errors import CampaignStateError
from orchestrator.campaign.execute import RunResult, Trace
from orchestrator.campaign.plan import prepare_campaign
from orchestrator.campaign.store import CampaignStore

CAMPAIGN = """
name: camp
base: base.yaml
vary:
  k: {target: plant.k, values: [0.5, 1.0, 1.5]}
  mode: {target: controller.mode, values: [p]}
metrics: [settling_time_s, fallback_count, completed]
"""


@pytest.fixture()
def plan(write_campaign):
    return prepare_campaign(write_campaign(CAMPAIGN))


def opened(out, plan, resume=False):
    store = CampaignStore(out, plan, resume=resume)
    store.open()
    return store


def result(run_id, ok=True, settling=0.5):
    trace = Trace(("plant.z",), np.array([0.0, 0.5, 1.0]), np.array([[0.0], [0.7], [1.0]]))
    if ok:
        return RunResult(run_id, "ok", metrics={"settling_time_s": settling,
                                                "fallback_count": 0, "completed": True},
                         summary_metrics={"settling_time_s": settling, "fallback_count": 0},
                         trace=trace, wall_time_s=0.1)
    return RunResult(run_id, "failed", "fatal", "plant, stopped", {
        "settling_time_s": None, "fallback_count": None, "completed": False}, trace=trace)


def test_a_new_folder_gets_a_manifest_and_refuses_a_second_start(plan, tmp_path):
    out = tmp_path / "out"
    CampaignStore(out, plan, resume=False)
    assert not out.exists()                            # nothing written before open()
    store = opened(out, plan)
    manifest = json.loads((out / "campaign.json").read_text())
    assert manifest["digest"] == plan.digest and manifest["runs"] == 3
    assert manifest["factors"] == ["k", "mode"] and store.rows == {}
    with pytest.raises(CampaignStateError, match="already holds campaign 'camp'; pass --resume"):
        CampaignStore(out, plan, resume=False)
    CampaignStore(out, plan, resume=True)


def test_resume_refuses_a_different_campaign_and_says_what_differs(plan, tmp_path,
                                                                   write_campaign):
    out = tmp_path / "out"
    opened(out, plan)
    other = prepare_campaign(write_campaign(CAMPAIGN.replace("1.5]", "2.0]"), "c2.yaml"))
    with pytest.raises(CampaignStateError, match=r"differs in the runs \(factors, targets"):
        CampaignStore(out, other, resume=True)


def test_a_folder_with_other_files_is_refused(plan, tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "precious.txt").write_text("x")
    with pytest.raises(CampaignStateError, match="not empty and holds no campaign"):
        CampaignStore(tmp_path / "out", plan, resume=True)


def test_rows_survive_a_reopen_and_a_cut_line_is_dropped(plan, tmp_path):
    out = tmp_path / "out"
    store = opened(out, plan)
    store.record(result("run0001"))
    store.record(result("run0000", ok=False))
    with open(out / "rows.jsonl", "a") as fh:
        fh.write('{"run_id": "run0002", "val')          # interrupted mid-write
    again = opened(out, plan, resume=True)
    assert sorted(again.rows) == ["run0000", "run0001"]
    assert (out / "rows.jsonl").read_text().count("\n") == 2
    assert again.read_trace("run0001").column("plant.z").tolist() == [0.0, 0.7, 1.0]
    assert again.forget_failed() == 1 and sorted(again.rows) == ["run0001"]
    assert len(CampaignStore(out, plan, resume=True).rows) == 2     # on disk only at open()
    again.open()
    assert sorted(CampaignStore(out, plan, resume=True).rows) == ["run0001"]


def test_the_table_is_sorted_by_run_id_with_typed_cells(plan, tmp_path):
    store = opened(tmp_path / "out", plan)
    for r in (result("run0002", settling=0.1), result("run0000", ok=False), result("run0001")):
        store.record(r)
    written = store.write_table()
    lines = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert lines == [
        "run_id,k,mode,settling_time_s,fallback_count,completed,status,failure_kind,failure",
        'run0000,0.5,p,,,false,failed,fatal,"plant, stopped"',
        "run0001,1.0,p,0.5,0,true,ok,,",
        "run0002,1.5,p,0.1,0,true,ok,,"]
    pq = pytest.importorskip("pyarrow.parquet")
    assert written[-1].name == "results.parquet"
    table = pq.read_table(written[-1]).to_pydict()
    assert table["run_id"] == ["run0000", "run0001", "run0002"]
    assert table["settling_time_s"] == [None, 0.5, 0.1] and table["completed"] == [False, True,
                                                                                     True]
    assert table["fallback_count"] == [None, 0, 0]


def test_interrupted_results_are_never_kept(plan, tmp_path):
    out = tmp_path / "out"
    store = opened(out, plan)
    store.record(RunResult("run0000", "failed", "interrupted", "the campaign was interrupted"))
    assert CampaignStore(out, plan, resume=True).rows == {}
