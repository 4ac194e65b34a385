"""One run's outcome: exit codes and summaries into status and reason, traces, lookups."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from orchestrator.campaign.execute import MAX_FMU_MESSAGE, classify, decimate, fmu_errors, \
    read_trace, summary_value
from orchestrator.recorder import Table, write_csv

RUN = Path("/tmp/scv-run0001-abc")
STOPPED = {"time_s": 0.25, "instance": "plant", "status": "fatal", "function": "fmi2DoStep",
           "phase": "step", "message": "plant: fmi2DoStep returned fatal at t = 0.25 s"}


@pytest.mark.parametrize("code, summary, stderr, expected", [
    (0, {"completed": True}, "", ("ok", None, None)),
    (3, {"completed": False, "stopped": STOPPED}, "error: run stopped ...",
     ("failed", "fatal", "plant: fmi2DoStep returned fatal at t = 0.25 s (in step)")),
    (0, {"completed": False, "stopped": {**STOPPED, "status": "condition", "message":
                                         "stop condition plant.z |.| > 10 met (plant.z = 11)"}},
     "", ("failed", "condition", "ended by the scenario's stop condition plant.z |.| > 10 met "
                                 "(plant.z = 11)")),
    (3, None, f"error: cannot instantiate {RUN}/x", ("failed", "load",
                                                      "error: cannot instantiate <run>/x")),
    (2, None, f"error: scenario {RUN}/scenario.yaml has 1 problem:\n  - run.stop_time: bad\n",
     ("failed", "input", "error: scenario <run>/scenario.yaml has 1 problem: - run.stop_time: "
                         "bad")),
    (130, {"completed": False, "stopped": {**STOPPED, "status": "interrupted"}}, "",
     ("failed", "interrupted", "the run was interrupted")),
    (1, None, "internal error: KeyError: 'x' (rerun ...)",
     ("failed", "internal", "internal error: KeyError: 'x' (rerun ...)")),
    (-11, None, "Fatal Python error\nSegmentation fault",
     ("failed", "crash", "the run's process was killed by SIGSEGV: Fatal Python error "
                         "Segmentation fault")),
    (7, None, "", ("failed", "crash", "the run's process exited with status 7: no message")),
])
def test_classify(code, summary, stderr, expected):
    assert classify(code, summary, stderr, RUN) == expected


def test_summary_value_lookup_order():
    summary = {"completed": True, "final_time_s": 3.0, "metrics": {"settling_time_s": 0.8,
                                                                   "fallback_count": 0},
               "run": {"steps_done": 375}, "timing": {"wall_time_s": 1.5}}
    assert summary_value(summary, "settling_time_s") == 0.8
    assert summary_value(summary, "fallback_count") == 0
    assert summary_value(summary, "final_time_s") == 3.0
    assert summary_value(summary, "run.steps_done") == 375
    assert summary_value(summary, "run.nope") is None and summary_value(summary, "nope") is None


@pytest.mark.parametrize("n, max_points, expected", [
    (5, 10, [0, 1, 2, 3, 4]), (10, 4, [0, 3, 6, 9]), (11, 4, [0, 4, 8, 10]), (1, 2, [0])])
def test_decimate_keeps_the_last_row(n, max_points, expected):
    idx = decimate(n, max_points)
    assert idx.tolist() == expected and len(idx) <= max(max_points, 1)


def test_read_trace_takes_the_summary_signals_and_decimates(tmp_path):
    t = np.arange(11) * 0.1
    values = np.column_stack([t, t ** 2, np.ones_like(t)])
    write_csv(Table(("plant.z", "plant.w", "controller.z_ref"), t, values), tmp_path / "r.csv")
    summary = {"signals": {"depth": "plant.z", "reference": "controller.z_ref"}}
    trace = read_trace(tmp_path / "r.csv", summary, None, 4)
    assert trace.names == ("plant.z", "controller.z_ref")
    np.testing.assert_array_equal(trace.time, t[[0, 4, 8, 10]])
    np.testing.assert_array_equal(trace.values[:, 0], t[[0, 4, 8, 10]])
    only = read_trace(tmp_path / "r.csv", summary, ("plant.w", "plant.nope"), 100)
    assert only.names == ("plant.w",) and len(only.time) == 11
    assert read_trace(tmp_path / "missing.csv", summary, None, 4) is None


def test_a_stopped_run_gets_the_fmus_own_error_messages(tmp_path):
    """The orchestrator's stop message says 'reported an error (above)'; the reason adds what
    the FMU logged as ERROR/CRITICAL in <run>/<instance>.log, once, without the prefix."""
    (tmp_path / "plant.log").write_text(
        "2026-12-15 06:04:55,010 INFO     orchestrator.fmu.plant: initialised\n"
        "2026-12-15 06:04:55,013 ERROR    orchestrator.fmu.plant: [logStatusError] [plant] "
        "R = 0.05 m: the vehicle does not fit its cavity\n"
        "2026-12-15 06:04:55,013 ERROR    orchestrator.fmu.plant: [logStatusError] "
        "fmi2ExitInitializationMode: the model reported an error (above)\n"
        "2026-12-15 06:04:55,014 CRITICAL orchestrator.fmu.plant: [logStatusFatal] boom\n")
    stopped = {**STOPPED, "status": "error", "phase": "initialisation",
               "message": "plant: fmi2ExitInitializationMode returned error "
                          "(fmi2ExitInitializationMode: the model reported an error (above))"}
    assert classify(3, {"completed": False, "stopped": stopped}, "", tmp_path) == (
        "failed", "error", stopped["message"] + " (in initialisation); plant logged: [plant] "
        "R = 0.05 m: the vehicle does not fit its cavity; boom")
    assert fmu_errors(tmp_path, "controller", "") == ""
    (tmp_path / "plant.log").write_text(
        "t ERROR    orchestrator.fmu.plant: " + "x" * (2 * MAX_FMU_MESSAGE) + "\n")
    long = fmu_errors(tmp_path, "plant", "")
    assert len(long) == MAX_FMU_MESSAGE and long.endswith("...")


def _outcome(kind, message=None, **extra):
    return {"format": "orchestrate-outcome/1", "exit_code": 0, "kind": kind, "message": message,
            "stopped": None, "problems": [], "fmu_errors": {}, "summary": None, **extra}


@pytest.mark.parametrize("outcome, summary, expected", [
    (_outcome("ok"), {"completed": True}, ("ok", None, None)),
    (_outcome("condition", "stop condition plant.z |.| > 10 met (plant.z = 11)"), None,
     ("failed", "condition", "ended by the scenario's stop condition plant.z |.| > 10 met "
                             "(plant.z = 11)")),
    (_outcome("input", f"scenario {RUN}/s.yaml has 1 problem:", problems=["run.stop_time: bad"]),
     None, ("failed", "input", "error: scenario <run>/s.yaml has 1 problem: - run.stop_time: bad")),
    (_outcome("load", f"plant: cannot instantiate {RUN}/p.fmu: no binary"), None,
     ("failed", "load", "error: plant: cannot instantiate <run>/p.fmu: no binary")),
    (_outcome("interrupted", "interrupted by the user"), None,
     ("failed", "interrupted", "the run was interrupted")),
    (_outcome("internal", "KeyError: 'x'"), None,
     ("failed", "internal", "internal error: KeyError: 'x'")),
])
def test_the_outcome_file_is_read_instead_of_the_process_text(outcome, summary, expected):
    from orchestrator.campaign.execute import from_outcome
    assert from_outcome(outcome, summary, RUN) == expected


def test_an_fmu_failure_reason_has_the_fmus_own_words_once():
    from orchestrator.campaign.execute import from_outcome
    stopped = {**STOPPED, "status": "error", "phase": "initialisation",
               "message": "plant: fmi2ExitInitializationMode returned error (the model reported "
                          "an error (above))"}
    outcome = _outcome("error", stopped["message"], stopped=stopped, fmu_errors={
        "plant": ["[plant] R = 0.05 m: the vehicle does not fit its cavity",
                  "the model reported an error (above)"],
        "controller": ["unrelated"]})
    assert from_outcome(outcome, {"completed": False}) == (
        "failed", "error", stopped["message"] + " (in initialisation); plant logged: [plant] "
        "R = 0.05 m: the vehicle does not fit its cavity")


def test_a_process_that_aborts_after_writing_its_outcome_keeps_that_outcome(tmp_path):
    """pythonfmu can abort the interpreter at exit after an fmi2Fatal (SIGABRT): the run had
    ended and written its outcome, so the row must not depend on that teardown crash."""
    from orchestrator.campaign.execute import OUTCOME_JSON, RunTask, _collect
    from orchestrator.outcome import write_outcome
    stopped = {**STOPPED, "status": "fatal", "message": "plant: fmi2DoStep returned fatal"}
    write_outcome(tmp_path / OUTCOME_JSON, 3, "fatal", stopped["message"], stopped=stopped)
    task = RunTask("run0001", {}, ())
    clean = _collect(task, tmp_path, 3, "", None, 1.0)
    aborted = _collect(task, tmp_path, -6, "Fatal Python error: Aborted", None, 1.0)
    assert (aborted.status, aborted.failure_kind, aborted.failure) == \
        (clean.status, clean.failure_kind, clean.failure)
    assert aborted.failure_kind == "fatal"
    (tmp_path / OUTCOME_JSON).unlink()           # no outcome: the signal is what is known
    died = _collect(task, tmp_path, -6, "Fatal Python error: Aborted", None, 1.0)
    assert died.failure_kind == "crash" and "SIGABRT" in died.failure
