"""CLI behaviour that needs no FMU binary (modelDescription-only .fmu files are enough)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from orch_testkit import TINY_XML, fake_fmu

from orchestrator.cli import EXIT_INPUT, EXIT_OK, EXIT_SIMULATION, main

PACKAGE = Path(__file__).resolve().parents[3] / "orchestrator"

SCENARIO = """
name: tiny
system:
  instances:
    a: {fmu: fmus/Tiny.fmu, parameters: {k: 2.0}}
run: {stop_time: 0.1}
"""


@pytest.fixture()
def scenario(tmp_path):
    (tmp_path / "fmus").mkdir()
    fake_fmu(tmp_path / "fmus" / "Tiny.fmu", TINY_XML)
    path = tmp_path / "s.yaml"
    path.write_text(SCENARIO)
    return path


def test_check_mode_validates_without_running(scenario, capsys):
    assert main([str(scenario), "--check"]) == EXIT_OK
    assert "tiny: OK (1 instances, 0 connections, 10 steps of 0.01 s)" in capsys.readouterr().out


def test_bad_scenario_is_one_message_no_traceback(scenario, capsys):
    scenario.write_text(SCENARIO.replace("k: 2.0", "kk: 2.0").replace("0.1}", "-1.0}"))
    assert main([str(scenario), "--check"]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert "error: scenario" in err and "has 2 problems" in err
    assert "system.instances.a.parameters.kk: a has no variable 'kk'; did you mean 'k'?" in err
    assert "run.stop_time: stop_time -1 s must be after start_time 0 s" in err
    assert "Traceback" not in err


def test_missing_fmu_names_the_path_and_the_override(scenario, capsys):
    scenario.write_text(SCENARIO.replace("Tiny.fmu", "Nope.fmu"))
    assert main([str(scenario), "--check"]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert "system.instances.a.fmu: FMU file not found" in err and "--fmu-dir" in err


def test_not_a_zip_is_reported(scenario, capsys):
    (scenario.parent / "fmus" / "Tiny.fmu").write_text("not a zip")
    assert main([str(scenario), "--check"]) == EXIT_INPUT
    assert "is not an FMU (not a zip archive)" in capsys.readouterr().err


def test_fmu_dir_override_is_used(scenario, tmp_path, capsys):
    scenario.write_text(SCENARIO.replace("fmus/Tiny.fmu", "../build/fmus/Tiny.fmu"))
    assert main([str(scenario), "--check"]) == EXIT_INPUT
    capsys.readouterr()
    assert main([str(scenario), "--check", "--fmu-dir", str(tmp_path / "fmus")]) == EXIT_OK


def test_existing_results_are_not_overwritten(scenario, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.csv").write_text("precious")
    assert main([str(scenario), "--out", str(out)]) == EXIT_INPUT
    assert "already holds results; pass --force" in capsys.readouterr().err
    assert (out / "result.csv").read_text() == "precious"


def test_fmu_without_binary_fails_at_instantiation_readably(scenario, tmp_path, capsys):
    out = tmp_path / "out"
    assert main([str(scenario), "--out", str(out), "--quiet"]) == EXIT_SIMULATION
    err = capsys.readouterr().err
    assert "a: cannot instantiate" in err and "Traceback" not in err
    assert (out / "orchestrator.log").is_file()


def test_orchestrator_never_imports_the_cores_or_pythonfmu():
    """ARCHITECTURE.md: the orchestrator only talks FMI (works with anyone's FMUs)."""
    banned = {"scv_plant", "scv_qmm", "fmu_plant", "fmu_controller", "fmu_common", "pythonfmu"}
    for path in PACKAGE.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not {n.split(".")[0] for n in names} & banned, path.name


def test_check_skips_the_probe_of_an_fmu_without_a_binary_for_this_platform(scenario, capsys):
    assert main([str(scenario), "--check"]) == EXIT_OK
    out = capsys.readouterr().out
    assert out.strip().endswith("; probe skipped: no binary for this platform in the FMU of a")


def test_outcome_file_carries_the_kind_and_every_problem(scenario, tmp_path):
    import json
    outcome = tmp_path / "outcome.json"
    scenario.write_text(SCENARIO.replace("k: 2.0", "kk: 2.0").replace("0.1}", "-1.0}"))
    assert main([str(scenario), "--check", "--outcome", str(outcome)]) == EXIT_INPUT
    data = json.loads(outcome.read_text())
    assert data["format"] == "orchestrate-outcome/1" and data["exit_code"] == EXIT_INPUT
    assert data["kind"] == "input" and data["message"].endswith("has 2 problems:")
    assert data["problems"] == [
        "system.instances.a.parameters.kk: a has no variable 'kk'; did you mean 'k'?",
        "run.stop_time: stop_time -1 s must be after start_time 0 s"]
    assert data["stopped"] is None and data["summary"] is None
    scenario.write_text(SCENARIO)
    assert main([str(scenario), "--check", "--outcome", str(outcome)]) == EXIT_OK
    assert json.loads(outcome.read_text())["kind"] == "ok"


@pytest.mark.parametrize("change, message", [
    (lambda p: p.write_bytes(b"name: tiny\n\xff\n"), "the file is not UTF-8 text"),
    (lambda p: p.write_text(SCENARIO.replace("{stop_time: 0.1}", "{stop_time: 1.0e-9}")),
     "run.stop_time: the run (1e-09 s) is shorter than one step"),
    (lambda p: p.write_text(SCENARIO.replace("{stop_time: 0.1}", "{stop_time: 1.0e+308}")),
     "run.stop_time: the run (1e+308 s) has"),
    (lambda p: p.write_text(SCENARIO.replace("k: 2.0", "k: 2.0, k: 3.0")),
     "key 'k' is given twice"),
    (lambda p: p.write_text(SCENARIO.replace("fmus/Tiny.fmu", "'fmus/Ti\\0ny.fmu'")),
     "system.instances.a.fmu: "),
])
@pytest.mark.parametrize("check", [True, False])
def test_hostile_scenarios_exit_2_with_the_path_in_check_and_run(scenario, tmp_path, capsys,
                                                                 change, message, check):
    change(scenario)
    out = tmp_path / "out"
    args = [str(scenario), "--out", str(out)] + (["--check"] if check else [])
    assert main(args) == EXIT_INPUT
    err = capsys.readouterr().err
    assert message in err and "internal error" not in err
    assert not out.exists()


@pytest.mark.parametrize("check", [[], ["--check"]])
@pytest.mark.parametrize("out", ["/", "..", "dangling", "file/below"])
def test_dangerous_or_unusable_out_is_refused_before_writing(scenario, tmp_path, monkeypatch,
                                                             capsys, out, check):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    (work / "dangling").symlink_to(work / "nowhere")
    (work / "file").write_text("x")
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main([str(scenario), "--out", out, "--force", "--no-plots", *check]) == EXIT_INPUT
    assert "error: output" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert sorted(p.name for p in work.iterdir()) == ["dangling", "file"]


def test_a_call_in_this_process_leaves_the_collector_and_blas_alone(scenario, capsys,
                                                                    monkeypatch):
    """process_gc() and single_threaded_blas() are for the CLI's own process only
    (orchestrate.py, a campaign run), not for a call in someone else's."""
    import gc
    import os
    from orchestrator.console import BLAS_THREAD_VARIABLES
    for name in BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    frozen = gc.get_freeze_count()
    assert main([str(scenario), "--check"]) == EXIT_OK
    assert gc.get_freeze_count() == frozen and gc.isenabled()
    assert not set(BLAS_THREAD_VARIABLES) & set(os.environ)


def test_the_program_sets_up_its_process_and_keeps_a_chosen_blas_thread_count(tmp_path):
    """main() as the program (no argv): the collector frozen, OpenBLAS to one thread unless
    the user set a count."""
    import os
    import subprocess
    import sys
    code = """
import gc, os, sys
from orchestrator import cli
sys.argv = ["orchestrate", sys.argv[1]]
code = cli.main()
print(code, os.environ.get("OPENBLAS_NUM_THREADS"), gc.get_freeze_count() > 1000)
"""
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")}

    def run(**extra):
        proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "missing.yaml")],
                              capture_output=True, text=True, timeout=120, env={**env, **extra},
                              cwd=Path(__file__).resolve().parents[3])
        assert proc.returncode == 0, proc.stderr
        return proc.stdout.split()

    assert run() == [str(EXIT_INPUT), "1", "True"]
    assert run(OMP_NUM_THREADS="2") == [str(EXIT_INPUT), "None", "True"]
    assert run(OPENBLAS_NUM_THREADS="3") == [str(EXIT_INPUT), "3", "True"]


def test_process_gc_freezes_now_and_at_exit_and_the_exit_still_flushes(tmp_path):
    """The exit after process_gc(): atexit handlers (logging's) run, an unclosed file outside
    any reference cycle is still flushed."""
    import subprocess
    import sys
    code = """
import gc, logging, sys
from orchestrator.console import process_gc
process_gc()
assert gc.get_freeze_count() > 1000 and gc.isenabled()
handler = logging.FileHandler(sys.argv[1] + "/log.txt")
logging.getLogger("t").addHandler(handler)
logging.getLogger("t").warning("last words")
fh = open(sys.argv[1] + "/data.txt", "w")
fh.write("buffered")                # not closed: flushed when the module's globals go
"""
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True,
                          text=True, timeout=120, cwd=Path(__file__).resolve().parents[3])
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "log.txt").read_text() == "last words\n"
    assert (tmp_path / "data.txt").read_text() == "buffered"
