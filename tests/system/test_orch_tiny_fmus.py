"""The orchestrator end to end with two tiny pythonfmu FMUs (no project FMU needed).

The FMUs (``tiny_fmus/OrchTinyPlant.py``, ``tiny_fmus/OrchTinyController.py``) are built into a
temporary folder; every run is ``python orchestrate.py`` in a subprocess (pythonfmu FMUs run in
the host interpreter, never in the pytest process). The closed loop is a P controller on an
Euler integrator, so the expected results are exact: with Gauss-Seidel (controller first)
e_{k+1} = (1 - h k kp) e_k.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orchestrator.recorder import read_csv

REPO = Path(__file__).resolve().parents[2]
TINY = Path(__file__).resolve().parent / "tiny_fmus"
H, KP = 0.01, 10.0

SCENARIO = """
name: {name}
system:
  instances:
    controller:
      fmu: {fmu_dir}/OrchTinyController.fmu
      parameters: {{kp: 10.0, mode: p}}
    plant:
      fmu: {fmu_dir}/OrchTinyPlant.fmu
      parameters: {{k: 1.0, z0: 0.0, label: hello{plant_extra}}}
  connections:
    - {{from: plant.z, to: controller.z}}
    - {{from: controller.delta_f, to: plant.delta_f}}
  coupling: {{scheme: {scheme}}}
run:
  stop_time: {stop}
  step_size: 0.01
  events:
    - {{time: 0.0, set: {{controller.z_ref: 1.0}}}}
{more_events}
"""


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny_fmus")
    for script in ("OrchTinyPlant.py", "OrchTinyController.py"):
        subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(TINY / script),
                        "-d", str(out)], check=True, capture_output=True, cwd=out)
    return out


def write(tmp_path, name="tiny", fmu_dir="fmus", scheme="gauss-seidel", stop=1.0,
          plant_extra="", more_events=""):
    path = tmp_path / f"{name}.yaml"
    path.write_text(SCENARIO.format(name=name, fmu_dir=fmu_dir, scheme=scheme, stop=stop,
                                    plant_extra=plant_extra, more_events=more_events))
    return path


def orchestrate(*args, cwd, env=None):
    run_env = {**os.environ, **(env or {})}
    if "SCV_FMU_DIR" not in (env or {}):
        run_env.pop("SCV_FMU_DIR", None)
    return subprocess.run([sys.executable, str(REPO / "orchestrate.py"), *map(str, args)],
                          cwd=cwd, capture_output=True, text=True, env=run_env, timeout=120)


def test_gauss_seidel_run_matches_the_exact_discrete_loop(fmu_dir, tmp_path):
    scen = write(tmp_path, fmu_dir=fmu_dir)
    proc = orchestrate(scen, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    out = tmp_path / "results" / "tiny"                     # default: results/<name> in cwd
    assert {"result.csv", "summary.json", "fig1_states.png", "fig2_controls.png",
            "orchestrator.log", "plant.log", "controller.log"} <= {p.name for p in out.iterdir()}
    table = read_csv(out / "result.csv")
    assert table.names == ("controller.delta_f", "controller.status", "controller.solve_time",
                           "controller.z_ref", "plant.z", "plant.contact")
    k = np.arange(101)
    np.testing.assert_allclose(table.time, k * H, atol=1e-15)
    np.testing.assert_allclose(table.column("plant.z"), 1 - (1 - H * KP) ** k, atol=1e-12)
    assert table.column("controller.z_ref")[0] == 1.0        # the event at t0 shows at t0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is True and summary["final_time_s"] == pytest.approx(1.0)
    m = summary["metrics"]
    assert m["settling_time_s"] == pytest.approx(0.38)      # 0.9^k <= 0.02 from k = 38
    assert m["overshoot_percent"] == 0.0 and m["fallback_count"] == 0
    assert m["solve_time_median_s"] == pytest.approx(1e-3)
    assert m["peak_abs_delta_f_deg"] == pytest.approx(10.0 * 180 / np.pi)
    plant_log, ctrl_log = (out / "plant.log").read_text(), (out / "controller.log").read_text()
    assert "initialised z0=0.0 label=hello" in plant_log and "mode=p" not in plant_log
    assert "controller initialised mode=p" in ctrl_log and "label=hello" not in ctrl_log
    assert "settling 0.38 s" in proc.stdout


def test_jacobi_run_has_the_one_step_delay(fmu_dir, tmp_path):
    proc = orchestrate(write(tmp_path, fmu_dir=fmu_dir, scheme="jacobi", stop=0.5), "--quiet",
                       "--no-plots", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr and proc.stdout == ""
    z = read_csv(tmp_path / "results/tiny/result.csv").column("plant.z")
    expected, u_prev = [0.0], 0.0
    for _ in range(50):
        u = KP * (1.0 - expected[-1])
        expected.append(expected[-1] + H * u_prev)
        u_prev = u
    np.testing.assert_allclose(z, expected, atol=1e-12)


def test_tunable_parameter_event_and_decimation(fmu_dir, tmp_path):
    scen = write(tmp_path, fmu_dir=fmu_dir, stop=0.2,
                 more_events="    - {time: 0.1, set: {plant.k: 0.0}}\n  record: {decimation: 4}")
    proc = orchestrate(scen, "--quiet", "--no-plots", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    table = read_csv(tmp_path / "results/tiny/result.csv")
    np.testing.assert_allclose(table.time, [0.0, 0.04, 0.08, 0.12, 0.16, 0.2], atol=1e-12)
    z = table.column("plant.z")
    assert z[3] == z[4] == z[5] == pytest.approx(1 - 0.9 ** 10)   # frozen from t = 0.1


@pytest.mark.parametrize("extra, status", [(", discard_at: 0.5", "discard"),
                                           (", fail_at: 0.25", "fatal")])
def test_fmu_failure_mid_run_keeps_partial_results(fmu_dir, tmp_path, extra, status):
    stop_at = 0.5 if status == "discard" else 0.25
    proc = orchestrate(write(tmp_path, fmu_dir=fmu_dir, plant_extra=extra), "--quiet",
                       "--no-plots", cwd=tmp_path)
    assert proc.returncode == 3
    assert f"error: run stopped at t = {stop_at:g} s (step)" in proc.stderr
    assert "plant" in proc.stderr and "partial results" in proc.stderr
    assert "Traceback" not in proc.stderr
    out = tmp_path / "results/tiny"
    table = read_csv(out / "result.csv")
    assert table.time[-1] == pytest.approx(stop_at) and len(table.time) == round(stop_at / H) + 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False
    assert summary["stopped"]["instance"] == "plant" and summary["stopped"]["status"] == status
    assert summary["stopped"]["time_s"] == pytest.approx(stop_at)
    assert summary["final_time_s"] == pytest.approx(stop_at)


def test_results_are_not_overwritten_without_force(fmu_dir, tmp_path):
    scen = write(tmp_path, fmu_dir=fmu_dir, stop=0.1)
    assert orchestrate(scen, "--quiet", "--no-plots", cwd=tmp_path).returncode == 0
    csv = tmp_path / "results/tiny/result.csv"
    before = csv.read_text()
    proc = orchestrate(scen, "--quiet", cwd=tmp_path)
    assert proc.returncode == 2 and "pass --force" in proc.stderr
    assert csv.read_text() == before
    assert orchestrate(scen, "--quiet", "--force", "--no-plots", cwd=tmp_path).returncode == 0
    assert orchestrate(scen, "--quiet", "--out", tmp_path / "other", "--no-plots",
                       cwd=tmp_path).returncode == 0


def test_env_override_takes_fmus_by_file_name(fmu_dir, tmp_path):
    scen = write(tmp_path, fmu_dir="../build/fmus", stop=0.1)     # that folder does not exist
    proc = orchestrate(scen, "--check", cwd=tmp_path, env={"SCV_FMU_DIR": ""})
    assert proc.returncode == 2 and "FMU file not found" in proc.stderr
    proc = orchestrate(scen, "--quiet", "--no-plots", cwd=tmp_path,
                       env={"SCV_FMU_DIR": str(fmu_dir)})
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "results/tiny/summary.json").read_text())
    assert summary["fmus"]["plant"]["path"] == str(fmu_dir / "OrchTinyPlant.fmu")


def test_realtime_pacing_holds_the_run_to_wall_clock(fmu_dir, tmp_path):
    proc = orchestrate(write(tmp_path, fmu_dir=fmu_dir, stop=0.3), "--realtime", "--quiet",
                       "--no-plots", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    timing = json.loads((tmp_path / "results/tiny/summary.json").read_text())["timing"]
    assert timing["wall_time_s"] >= 0.3 - 0.02
    assert timing["realtime"]["overruns"] >= 0 and timing["real_time_factor"] <= 1.05


def _on_a_terminal(args, cwd):
    """Run orchestrate.py with stdout/stderr on a pseudo-terminal; returns (status, output)."""
    import pty
    import select
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, str(REPO / "orchestrate.py"), *map(str, args)],
                            stdout=slave, stderr=slave, stdin=slave, cwd=cwd)
    os.close(slave)
    out = b""
    while True:
        ready, _, _ = select.select([master], [], [], 0.5)
        if ready:
            try:
                chunk = os.read(master, 4096)
            except OSError:
                break
            if not chunk:
                break
            out += chunk
        elif proc.poll() is not None:
            break
    os.close(master)
    return proc.wait(timeout=60), out.decode("utf-8", "replace")


@pytest.mark.skipif(sys.platform == "win32", reason="needs a POSIX pseudo-terminal")
def test_progress_bar_on_a_terminal_and_quiet_silences_it(fmu_dir, tmp_path):
    scen = write(tmp_path, fmu_dir=fmu_dir, stop=0.5)
    status, out = _on_a_terminal([scen, "--no-plots", "--realtime"], tmp_path)
    assert status == 0 and "RTF=" in out and "50/50" in out
    status, out = _on_a_terminal([scen, "--no-plots", "--force", "--quiet"], tmp_path)
    assert status == 0 and "RTF=" not in out and "tiny:" not in out


def test_semantic_errors_against_a_real_model_description(fmu_dir, tmp_path):
    scen = write(tmp_path, fmu_dir=fmu_dir,
                 more_events="    - {time: 0.5, set: {plant.z0: 1.0, controller.mdoe: x}}")
    proc = orchestrate(scen, cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "run.events[1].set.plant.z0: plant.z0 has variability fixed" in proc.stderr
    assert "run.events[1].set.controller.mdoe: controller has no variable 'mdoe'; did you " \
           "mean 'mode'?" in proc.stderr
    assert not (tmp_path / "results").exists()


def test_reference_regeneration_is_explicit_and_reproducible(fmu_dir, tmp_path):
    from orchestrator.reference import compare_csv
    scen = write(tmp_path, fmu_dir=fmu_dir, stop=0.3)
    dest = tmp_path / "reference"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.reference", str(scen), "--dest",
                           str(dest)], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert (dest / "tiny.csv").is_file() and (dest / "tiny.summary.json").is_file()
    assert orchestrate(scen, "--quiet", "--no-plots", cwd=tmp_path).returncode == 0
    assert compare_csv(tmp_path / "results/tiny/result.csv", dest / "tiny.csv") == []


@pytest.mark.parametrize("extra, said", [(", discard_at: 0.0", "discarding the step at t=0.0"),
                                         (", fail_at: 0.0", "Fatal py exception")])
def test_check_probes_the_fmus_and_reports_a_refusal_at_t0(fmu_dir, tmp_path, extra, said):
    scen = write(tmp_path, fmu_dir=fmu_dir, plant_extra=extra)
    proc = orchestrate(scen, "--check", "--outcome", tmp_path / "outcome.json", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    outcome = json.loads((tmp_path / "outcome.json").read_text())
    assert outcome["kind"] == "input" and outcome["exit_code"] == 2
    assert outcome["message"].startswith("plant refuses the scenario at t = 0 s: ")
    assert said in outcome["message"]
    if "fail_at" in extra:                                      # an Error/Fatal message
        assert any(said in m for m in outcome["fmu_errors"]["plant"])
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    (line,) = proc.stderr.strip().splitlines()                  # one clear line
    assert line.startswith(f"error: scenario {scen}: plant refuses it at t = 0 s (in step, "
                           "fmi2DoStep): ")
    assert said in line
    log_dir = Path(line.rsplit("The FMUs' messages: ", 1)[1])
    try:
        assert (log_dir / "plant.log").is_file() and (log_dir / "controller.log").is_file()
    finally:
        import shutil
        shutil.rmtree(log_dir, ignore_errors=True)
    assert not (tmp_path / "results").exists()                 # nothing written by --check


def test_check_passes_what_only_fails_later_and_leaves_nothing_behind(fmu_dir, tmp_path):
    scen = write(tmp_path, fmu_dir=fmu_dir, plant_extra=", fail_at: 0.5")
    private = tmp_path / "tmp"          # its own TMPDIR: other tests' probes run in parallel
    private.mkdir()
    proc = orchestrate(scen, "--check", cwd=tmp_path, env={"TMPDIR": str(private)})
    assert proc.returncode == 0, proc.stderr
    assert "tiny: OK (2 instances, 2 connections, 100 steps of 0.01 s); probe: initialised and " \
           "did the first step" in proc.stdout
    assert not list(private.glob("orchestrator-*"))            # the probe's folder is removed
    assert orchestrate(scen, "--quiet", "--no-plots", cwd=tmp_path).returncode == 3  # at 0.5 s


def test_every_reference_change_is_a_segment_of_the_summary(fmu_dir, tmp_path):
    events = ("    - {time: 1.0, set: {controller.z_ref: 0.0}}\n"
              "    - {time: 2.0, set: {controller.z_ref: 3.0}}")
    proc = orchestrate(write(tmp_path, fmu_dir=fmu_dir, stop=3.0, more_events=events),
                       "--no-plots", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "results/tiny/summary.json").read_text())
    segs = summary["metrics"]["segments"]
    assert [s["start_time_s"] for s in segs] == pytest.approx([0.0, 1.0, 2.0])
    assert [s["target"] for s in segs] == [1.0, 0.0, 3.0]
    # every manoeuvre of the P loop: e_k = 0.9^k e_0, inside 2 % from k = 38
    assert [s["settling_time_s"] for s in segs] == pytest.approx([0.38, 0.38, 0.38])
    assert [s["samples_by_status"] for s in segs] == [{"0": 100}] * 3
    assert summary["metrics"]["settling_time_s"] == pytest.approx(0.38)   # the last one
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("  segment ")]
    assert lines[1].startswith("  segment 2 at t = 1 s -> 0: settling 0.38 s, overshoot 0 %")
    assert len(lines) == 3


def test_a_scenario_for_other_fmus_runs_with_the_generic_report(fmu_dir, tmp_path):
    scen = write(tmp_path, fmu_dir=fmu_dir, stop=2.0,
                 more_events="    - {time: 1.0, set: {controller.z_ref: 0.5}}")
    scen.write_text(scen.read_text() + "report: generic\nmetrics: {output: plant.z, "
                                       "reference: controller.z_ref, status: controller.status}\n")
    proc = orchestrate(scen, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "results/tiny"
    names = {p.name for p in out.iterdir()}
    assert "fig_output.png" in names and not {"fig1_states.png", "fig2_controls.png"} & names
    summary = json.loads((out / "summary.json").read_text())
    assert summary["report"] == "generic"
    assert summary["signals"] == {"output": "plant.z", "reference": "controller.z_ref",
                                  "status": "controller.status"}
    m = summary["metrics"]
    assert not [k for k in m if "delta" in k or "contact" in k]
    assert m["settling_time_s"] == pytest.approx(0.38) and m["fallback_count"] == 0
    assert [s["change"] for s in m["segments"]] == pytest.approx([1.0, -0.5])
    assert "delta" not in proc.stdout and "steps with status != 0 0" in proc.stdout
