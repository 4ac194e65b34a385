"""Result CSV format, reference comparison, output-folder rules, FMU path override."""

from __future__ import annotations

import json

import numpy as np
import pytest
from orch_testkit import CTRL_R, CTRL_U, CTRL_Y, PLANT_U, PLANT_Y, loop_pair

from orchestrator.errors import OutputExistsError
from orchestrator.master import Master
from orchestrator.metrics import compute_metrics
from orchestrator.plan import FmuInfo, Link, MasterConfig, RunPlan, VarRef
from orchestrator.recorder import Recorder, Table, read_csv, write_csv
from orchestrator.reference import Tolerance, compare_tables
from orchestrator.resolve import FMU_DIR_ENV, override_dir, resolve_fmu_path
from orchestrator.runner import build_summary, claim_output


def table():
    t = np.array([0.0, 0.008, 0.016])
    v = np.array([[0.1, 0.0], [1 / 3, 1.0], [np.pi, -1.0]])
    return Table(("plant.z", "plant.contact"), t, v, (False, True))


def test_csv_is_cross_check_style_and_round_trips_exactly(tmp_path):
    path = tmp_path / "r.csv"
    write_csv(table(), path)
    lines = path.read_text().splitlines()
    assert lines[0] == '"time","plant.z","plant.contact"'
    assert lines[1] == "0.0,0.1,0"
    assert lines[2].endswith(",1") and lines[3].endswith(",-1")
    back = read_csv(path)
    assert back.names == ("plant.z", "plant.contact") and back.integer == (False, True)
    np.testing.assert_array_equal(back.values, table().values)
    np.testing.assert_array_equal(back.time, table().time)


def test_csv_cells_are_the_repr_of_every_value(tmp_path):
    """Each distinct value of a column is formatted once (issue 15): the text is still
    ``repr`` of each cell, -0.0 and 0.0 apart, non-finite values included, in columns that
    repeat a few values and in columns of distinct ones."""
    rng = np.random.default_rng(15)
    n = 301
    few = rng.choice([0.0, -0.0, 1 / 3, np.nan, np.inf, -np.inf, 1e-300, 2.5e17], n)
    t = np.arange(n) * 0.008
    v = np.column_stack([few, rng.standard_normal(n), np.full(n, -0.0), few * 1e-9])
    path = tmp_path / "r.csv"
    write_csv(Table(("a.few", "a.distinct", "a.negzero", "a.scaled"), t, v), path)
    rows = [line.split(",") for line in path.read_text().splitlines()[1:]]
    assert rows == [[repr(x) for x in row] for row in np.column_stack([t, v]).tolist()]
    ints = np.zeros((n, 1), dtype=np.int64)            # not a recorder's: as it comes
    write_csv(Table(("a.int",), t, ints), path)
    assert path.read_text().splitlines()[1:3] == ["0.0,0", "0.008,0"]


def test_read_csv_refuses_bad_files(tmp_path):
    (tmp_path / "a.csv").write_text('"t","x"\n0,1\n')
    (tmp_path / "b.csv").write_text('"time","x"\n0,1,2\n')
    (tmp_path / "c.csv").write_text('"time","x"\n0,abc\n')
    for name, pattern in [("a", "first column must be 'time'"), ("b", "row 2 has 3 cells"),
                          ("c", "non-number")]:
        with pytest.raises(ValueError, match=pattern):
            read_csv(tmp_path / f"{name}.csv")


def test_compare_tables_tolerances_integer_columns_and_ignores():
    ref = table()
    assert compare_tables(ref, ref) == []
    v = ref.values.copy()
    v[1, 0] += 1e-5                                    # 1e-5 < 1e-4 * pi
    assert compare_tables(Table(ref.names, ref.time, v, ref.integer), ref) == []
    v[1, 0] += 1e-3
    (msg,) = compare_tables(Table(ref.names, ref.time, v, ref.integer), ref)
    assert msg.startswith("plant.z: max |error| 0.00101 at t = 0.008 s exceeds")
    v = ref.values.copy()
    v[2, 1] = 0.0
    (msg,) = compare_tables(Table(ref.names, ref.time, v, ref.integer), ref)
    assert msg == "plant.contact: differs in 1 of 3 rows (first at t = 0.016 s: 0 vs -1)"
    assert compare_tables(Table(ref.names, ref.time, v, ref.integer), ref,
                          Tolerance(int_mismatch=0.5)) == []
    assert compare_tables(Table(ref.names, ref.time, v, ref.integer), ref,
                          ignore=("*.contact",)) == []
    short = Table(ref.names, ref.time[:2], ref.values[:2], ref.integer)
    assert "time grid: 2 rows, reference has 3" in compare_tables(short, ref)[0]
    fewer = Table(("plant.z",), ref.time, ref.values[:, :1], (False,))
    assert compare_tables(fewer, ref) == ["plant.contact: missing column"]


def _plan(tmp_path):
    cfg = MasterConfig(start_time=0.0, step_size=0.1, n_steps=4, order=("controller", "plant"),
                       links=(Link(PLANT_Y, CTRL_Y), Link(CTRL_U, PLANT_U)))
    fmus = (FmuInfo("controller", "/c.fmu", "C", "g1", "C"), FmuInfo("plant", "/p.fmu", "P",
                                                                     "g2", "P"))
    return RunPlan(name="t", source="t.yaml", fmus=fmus, master=cfg,
                   record=(PLANT_Y, CTRL_U), metric_signals={"depth": PLANT_Y,
                                                             "reference": CTRL_R})


def test_claim_output_never_loses_foreign_files(tmp_path):
    plan = _plan(tmp_path)
    out = tmp_path / "out"
    claim_output(out, plan, force=False)            # absent: fine
    out.mkdir()
    claim_output(out, plan, force=False)            # empty: fine
    (out / "result.csv").write_text("old")
    (out / "plant.log").write_text("old")
    (out / "notes.txt").write_text("mine")
    with pytest.raises(OutputExistsError, match="already holds results; pass --force"):
        claim_output(out, plan, force=False)
    assert (out / "result.csv").read_text() == "old"
    claim_output(out, plan, force=True)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputExistsError, match="is not a folder"):
        claim_output(tmp_path / "file", plan, force=True)


def test_summary_from_a_mock_run_is_json_serialisable(tmp_path):
    plan = _plan(tmp_path)
    rec = Recorder(tuple(plan.metric_signals.values()), 4)
    outcome = Master(loop_pair(), plan.master, [rec]).run()
    t = rec.table()
    metrics = compute_metrics(t.time, {"depth": t.column("plant.y"),
                                       "reference": t.column("controller.r")})
    summary = build_summary(plan, outcome, metrics, None, len(t.time))
    text = json.dumps(summary)
    assert summary["completed"] is True and summary["final_time_s"] == pytest.approx(0.4)
    assert summary["run"]["steps_done"] == 4 and summary["stopped"] is None
    assert summary["signals"] == {"depth": "plant.y", "reference": "controller.r"}
    assert summary["timing"]["real_time_factor"] > 0 and "NaN" not in text


def test_fmu_paths_resolve_against_the_scenario_folder_and_the_override(tmp_path, monkeypatch):
    scen = tmp_path / "scenarios"
    build = tmp_path / "elsewhere"
    scen.mkdir()
    build.mkdir()
    assert resolve_fmu_path("../build/fmus/P.fmu", scen) == (tmp_path / "build/fmus/P.fmu")
    (build / "P.fmu").write_text("x")
    assert resolve_fmu_path("../build/fmus/P.fmu", scen, build) == build / "P.fmu"
    # a file not in the override folder keeps its own path
    assert resolve_fmu_path("../build/fmus/Q.fmu", scen, build) == tmp_path / "build/fmus/Q.fmu"
    monkeypatch.setenv(FMU_DIR_ENV, str(build))
    assert override_dir(None) == build
    assert override_dir(tmp_path) == tmp_path         # the CLI option wins
    monkeypatch.setenv(FMU_DIR_ENV, "")
    assert override_dir(None) is None


def test_recorder_keeps_integer_columns_marked():
    ref = VarRef("plant", "n", 5, "Integer")
    rec = Recorder((PLANT_Y, ref), 3)
    assert rec.table().integer == (False, True) and rec.table().values.shape == (0, 2)


def test_what_fmus_print_to_stderr_goes_to_the_log_not_the_console(caplog, capsys):
    import contextlib
    import logging
    import sys
    from orchestrator.fmu import FmuStderr
    caplog.set_level(logging.INFO, logger="orchestrator.fmu.stderr")
    stream = FmuStderr()
    with contextlib.redirect_stderr(stream):
        print("QMMController error: [controller] failed\nTraceback (most recent call last):",
              file=sys.stderr)
        sys.stderr.write("  File \"x.py\", line 1")
    stream.flush()
    assert capsys.readouterr().err == ""
    assert [r.getMessage() for r in caplog.records] == [
        "QMMController error: [controller] failed", "Traceback (most recent call last):",
        "  File \"x.py\", line 1"]
