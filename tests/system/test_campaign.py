"""``orchestrate sweep`` end to end: the tiny pythonfmu FMUs, and the project's FMUs.

The tiny FMUs (``tiny_fmus/``) are built once into a temporary folder; every campaign runs as
``python orchestrate.py sweep`` in a subprocess (with a timeout, so nothing can hang), and each
of its runs in a process of its own. The closed loop is a P controller on an Euler integrator
(see test_orch_tiny_fmus.py), so the metrics are exact: with k = 1, kp = 10 and h = 0.01 the 2 %
settling time is 0.38 s. Each campaign has a few runs of 1 s simulated time (about 0.1 s of
stepping each), so the cost is the process start-up of the campaign and of each run. Tests that
start a Dask cluster or run the project's FMUs (``fmu``) are marked ``slow``.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
TINY = Path(__file__).resolve().parent / "tiny_fmus"

BASE = """
name: tiny
system:
  instances:
    controller:
      fmu: fmus/OrchTinyController.fmu
      parameters: {kp: 10.0, mode: p}
    plant:
      fmu: fmus/OrchTinyPlant.fmu
      parameters: {k: 1.0, z0: 0.0}
  connections:
    - {from: plant.z, to: controller.z}
    - {from: controller.delta_f, to: plant.delta_f}
run:
  stop_time: 2.0
  step_size: 0.01
  events:
    - {time: 0.0, set: {controller.z_ref: 1.0}}
"""

CAMPAIGN = """
name: tinycamp
base: base.yaml
overrides: {run: {stop_time: 1.0}}
vary:
  k: {target: plant.k, values: [0.5, 1.0]}
  fail_at: {target: plant.fail_at, values: [-1.0, 0.25]}
metrics: [settling_time_s, overshoot_percent, peak_abs_delta_f_deg, fallback_count,
          final_time_s, run.steps_done]
trace: {max_points: 51}
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A folder with base.yaml and fmus/ (the two tiny FMUs, built once)."""
    root = tmp_path_factory.mktemp("campaign")
    fmus = root / "fmus"
    fmus.mkdir()
    for script in ("OrchTinyPlant.py", "OrchTinyController.py"):
        subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(TINY / script),
                        "-d", str(fmus)], check=True, capture_output=True, cwd=fmus)
    (root / "base.yaml").write_text(BASE)
    return root


def sweep(*args, cwd, env=None):
    env = {**{k: v for k, v in os.environ.items() if k != "SCV_FMU_DIR"}, **(env or {})}
    return subprocess.run([sys.executable, str(REPO / "orchestrate.py"), "sweep", *map(str, args)],
                          cwd=cwd, capture_output=True, text=True, env=env, timeout=300)


def write(folder: Path, text: str, name: str = "camp.yaml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def rows(out: Path) -> list[dict[str, str]]:
    with open(out / "results.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def traces(out: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in sorted((out / "traces").iterdir())}


@pytest.fixture(scope="module")
def local_run(tiny):
    """The campaign once with the local executor (2 workers): (process, output folder)."""
    out = tiny / "local"
    proc = sweep(write(tiny, CAMPAIGN), "--out", out, "--workers", 2, cwd=tiny)
    return proc, out


def test_local_campaign_records_every_run_and_its_failures(local_run):
    proc, out = local_run
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stdout.startswith("tinycamp: 4/4 runs, 4 new in ")
    assert "(local, 2 workers); 2 failed, 0 not settled; settling p50 0.575 s" in proc.stdout
    assert {"campaign.json", "rows.jsonl", "results.csv", "results.parquet", "report.json",
            "report.md", "campaign.log", "envelope_z.png", "histograms.png",
            "failure_map.png"} <= {p.name for p in out.iterdir()}
    table = rows(out)
    assert [r["run_id"] for r in table] == ["run0000", "run0001", "run0002", "run0003"]
    assert [(r["k"], r["fail_at"], r["status"]) for r in table] == [
        ("0.5", "-1.0", "ok"), ("0.5", "0.25", "failed"), ("1.0", "-1.0", "ok"),
        ("1.0", "0.25", "failed")]
    assert float(table[2]["settling_time_s"]) == pytest.approx(0.38)
    assert float(table[0]["settling_time_s"]) == pytest.approx(0.77)   # 0.95^77 <= 0.02
    assert table[2]["run.steps_done"] == "100" and table[2]["failure_kind"] == ""
    failed = table[1]
    assert failed["failure_kind"] == "fatal" and failed["final_time_s"] == "0.25"
    assert failed["failure"].startswith("plant: fmi2DoStep returned fatal at t = 0.25 s")
    assert failed["settling_time_s"] == ""
    assert len(traces(out)) == 4                      # the failed runs' partial traces too
    trace = (out / "traces" / "run0002.csv").read_text().splitlines()
    assert trace[0] == '"time","plant.z","controller.z_ref"' and len(trace) == 1 + 51
    report = json.loads((out / "report.json").read_text())
    assert report["runs"]["failure_rate"] == 0.5 and report["complete"] is True
    assert report["runs"]["failures_by_kind"] == {"fatal": 2}
    assert report["metrics"]["settling_time_s"]["max_run"] == "run0000"
    assert "| run0001 | k=0.5, fail_at=0.25 | fatal |" in (out / "report.md").read_text()


@pytest.mark.slow
def test_dask_local_cluster_gives_identical_rows(tiny, local_run):
    pytest.importorskip("dask.distributed")
    out = tiny / "dask"
    proc = sweep(write(tiny, CAMPAIGN), "--out", out, "--workers", 2, "--executor", "dask",
                 "--quiet", cwd=tiny)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == ""
    assert (out / "results.csv").read_text() == (local_run[1] / "results.csv").read_text()
    assert traces(out) == traces(local_run[1])


@pytest.mark.slow
def test_a_dask_worker_lost_mid_run_is_one_failed_worker_row(tiny):
    """The run kills its Dask worker process (SIGKILL) half-way, once (a re-run would succeed):
    the row says "worker" and the task is not silently run again elsewhere (docs/campaigns.md).
    """
    pytest.importorskip("dask.distributed")
    marker = tiny / "killed-once"
    marker.unlink(missing_ok=True)
    camp = CAMPAIGN.replace("name: tinycamp", "name: tinylost").replace(
        "fail_at: {target: plant.fail_at, values: [-1.0, 0.25]}",
        "lost: {target: plant.kill_parent_at, values: [-1.0, 0.5]}").replace(
        "values: [0.5, 1.0]", "values: [1.0]").replace(
        "overrides: {run: {stop_time: 1.0}}",
        f"overrides: {{run: {{stop_time: 1.0}}, system: {{instances: {{plant: {{parameters: "
        f"{{kill_marker: '{marker}'}}}}}}}}}}")
    out = tiny / "lost"
    proc = sweep(write(tiny, camp, "lost.yaml"), "--out", out, "--workers", 2,
                 "--executor", "dask", "--quiet", cwd=tiny)
    table = {r["lost"]: r for r in rows(out)}
    assert table["-1.0"]["status"] == "ok", (proc.stderr, table)
    lost = table["0.5"]
    assert lost["status"] == "failed" and lost["failure_kind"] == "worker", lost
    assert "KilledWorker" in lost["failure"] and marker.is_file()


@pytest.mark.slow
def test_resumed_campaign_equals_an_uninterrupted_one(tiny, local_run):
    out, camp = tiny / "resumed", write(tiny, CAMPAIGN)
    proc = sweep(camp, "--out", out, "--limit", 1, "--workers", 1, "--quiet", cwd=tiny)
    assert proc.returncode == 0, proc.stderr
    assert [r["run_id"] for r in rows(out)] == ["run0000"]
    assert json.loads((out / "report.json").read_text())["complete"] is False
    again = sweep(camp, "--out", out, cwd=tiny)
    assert again.returncode == 2 and "pass --resume to continue it" in again.stderr
    proc = sweep(camp, "--out", out, "--resume", "--workers", 2, cwd=tiny)
    assert proc.returncode == 0, proc.stderr
    assert "4/4 runs, 3 new" in proc.stdout
    assert (out / "results.csv").read_text() == (local_run[1] / "results.csv").read_text()
    assert traces(out) == traces(local_run[1])
    # lose two rows (and cut the last line short, as an interruption mid-write would)
    lines = (out / "rows.jsonl").read_text().splitlines()
    (out / "rows.jsonl").write_text("\n".join(lines[:2]) + "\n" + lines[3][:40])
    proc = sweep(camp, "--out", out, "--resume", "--quiet", cwd=tiny)
    assert proc.returncode == 0, proc.stderr
    assert (out / "results.csv").read_text() == (local_run[1] / "results.csv").read_text()
    other = write(tiny, CAMPAIGN.replace("[0.5, 1.0]", "[0.5, 2.0]"), "other.yaml")
    proc = sweep(other, "--out", out, "--resume", cwd=tiny)
    assert proc.returncode == 2
    assert "cannot resume" in proc.stderr and "differs in the runs" in proc.stderr


def test_ctrl_c_keeps_the_finished_rows_and_resume_completes(tiny, local_run):
    """SIGINT to the campaign's process group (as Ctrl-C in a terminal): exit 130, the runs
    in flight are stopped and not recorded, no run process is left, --resume completes."""
    out = tiny / "interrupted"
    code = ("import signal, runpy, sys; signal.signal(signal.SIGINT, signal.default_int_handler);"
            f" sys.argv = [{str(REPO / 'orchestrate.py')!r}, 'sweep', 'camp.yaml', '--out', "
            f"{str(out)!r}, "
            "'--workers', '1', '--quiet']; runpy.run_path(sys.argv[0], run_name='__main__')")
    env = {k: v for k, v in os.environ.items() if k != "SCV_FMU_DIR"}
    env["PYTHONPATH"] = str(REPO)
    write(tiny, CAMPAIGN)
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=tiny, env=env,
                            start_new_session=True, stderr=subprocess.PIPE, text=True)
    rows_file = out / "rows.jsonl"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (rows_file.is_file() and rows_file.read_text()):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "continue with --resume" in err and "Traceback" not in err
    done = rows_file.read_text().splitlines()
    assert 1 <= len(done) < 4
    assert all(json.loads(line)["failure_kind"] != "interrupted" for line in done)
    # run processes carry the campaign's pid (execute._command); the campaign ran in proc
    left = subprocess.run(["pgrep", "-f", f"orchestrator.campaign.child {proc.pid} "],
                          capture_output=True, text=True)
    assert left.returncode == 1 and left.stdout == "", left.stdout
    proc = sweep(tiny / "camp.yaml", "--out", out, "--resume", "--quiet", cwd=tiny)
    assert proc.returncode == 0, proc.stderr
    assert (out / "results.csv").read_text() == (local_run[1] / "results.csv").read_text()


def test_keep_runs_keeps_each_run_folder(tiny):
    camp = write(tiny, CAMPAIGN.replace("values: [0.5, 1.0]", "values: [1.0]")
                 .replace("[-1.0, 0.25]", "[-1.0]") + "keep_runs: true\n", "keep.yaml")
    proc = sweep(camp, "--out", tiny / "keep", "--quiet", "--no-plots", cwd=tiny)
    assert proc.returncode == 0, proc.stderr
    run = tiny / "keep" / "runs" / "run0000"
    assert {"scenario.yaml", "result.csv", "summary.json", "orchestrator.log", "plant.log",
            "controller.log"} <= {p.name for p in run.iterdir()}
    summary = json.loads((run / "summary.json").read_text())
    assert summary["scenario"] == "tinycamp.run0000" and summary["final_time_s"] == 1.0
    assert not (tiny / "keep" / "envelope_z.png").exists()


@pytest.mark.parametrize("busy_s, limit_s, least_s", [(0.0, 1.0, 1.0), (1000.0, 8.0, 8.0 + 5.0)])
def test_a_run_over_its_time_limit_is_killed_and_recorded(tiny, tmp_path, busy_s, limit_s,
                                                          least_s):
    """On its time limit a run gets SIGTERM (it stops between steps and frees its FMUs) and,
    when it hangs inside an FMI call (busy_s: a doStep of 1000 s), SIGKILL 5 s later; either
    way the campaign removes the run's temporary folders (issue 16). The hanging case has a
    limit long enough for the child to reach its first doStep on a loaded machine (with 1 s,
    a child still importing at the limit stops on SIGTERM and the SIGKILL path is not tested)."""
    camp = write(tiny, CAMPAIGN.replace("stop_time: 1.0", "stop_time: 2000.0")
                 .replace("values: [0.5, 1.0]", "values: [1.0]").replace("[-1.0, 0.25]", "[-1.0]")
                 .replace("overrides: {run: {stop_time: 2000.0}}",
                          "overrides: {run: {stop_time: 2000.0}, system: {instances: {plant: "
                          f"{{parameters: {{busy_s: {busy_s}}}}}}}}}}}")
                 + f"executor: {{timeout_s: {limit_s}}}\n", "slow.yaml")
    out = tmp_path / "slow"
    temp = tmp_path / "tmp"
    temp.mkdir()
    start = time.monotonic()
    proc = sweep(camp, "--out", out, "--quiet", cwd=tiny, env={"TMPDIR": str(temp)})
    assert proc.returncode == 0, proc.stderr
    assert least_s <= time.monotonic() - start
    (row,) = rows(out)
    assert row["status"] == "failed" and row["failure_kind"] == "timeout"
    assert row["failure"] == f"killed after the time limit of {limit_s:g} s"
    assert list(temp.iterdir()) == []


def test_runs_whose_fmus_cannot_load_are_failures_not_errors(tiny, tmp_path):
    """FMUs without binaries pass every check but fail to instantiate: each run fails."""
    shutil.copy(tiny / "base.yaml", tmp_path / "base.yaml")
    (tmp_path / "fmus").mkdir()
    import zipfile
    for name in ("OrchTinyPlant", "OrchTinyController"):
        with zipfile.ZipFile(tiny / "fmus" / f"{name}.fmu") as src, \
                zipfile.ZipFile(tmp_path / "fmus" / f"{name}.fmu", "w") as dst:
            dst.writestr("modelDescription.xml", src.read("modelDescription.xml"))
    camp = write(tmp_path, CAMPAIGN.replace("[-1.0, 0.25]", "[-1.0]"))
    proc = sweep(camp, "--out", tmp_path / "out", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    table = rows(tmp_path / "out")
    assert [r["failure_kind"] for r in table] == ["load", "load"]
    assert all(r["failure"].startswith("error: ") for r in table)
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["runs"]["failure_rate"] == 1.0
    assert not (tmp_path / "out" / "envelope_z.png").exists()


@pytest.mark.fmu
@pytest.mark.parametrize("name", ["krc_uniform", "krc_w0_grid"])
def test_shipped_campaigns_pass_the_checks(name, fmu_dir):
    proc = subprocess.run([sys.executable, str(REPO / "orchestrate.py"), "sweep",
                           str(REPO / "campaigns" / f"{name}.yaml"), "--check", "--fmu-dir",
                           str(fmu_dir)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    runs = {"krc_uniform": 16, "krc_w0_grid": 15}[name]
    assert proc.stdout.startswith(f"{name}: OK ({runs} runs of paper_nominal.yaml")


def test_stop_conditions_and_discards_are_failed_runs_with_their_reason(tiny):
    """A ``run.stop_when`` condition ends a run cleanly (the orchestrator exits 0) and an FMU
    that discards a step stops it (exit 3): both are failed runs, the campaign goes on."""
    camp = write(tiny, CAMPAIGN.replace(
        "overrides: {run: {stop_time: 1.0}}",
        "overrides:\n  run:\n    stop_time: 1.0\n    stop_when:\n"
        "      - {signal: plant.z, above: 0.5, reason: half way}")
        .replace("values: [0.5, 1.0]", "values: [1.0]")
        .replace("fail_at: {target: plant.fail_at, values: [-1.0, 0.25]}",
                 "discard_at: {target: plant.discard_at, values: [-1.0, 0.03]}"), "stops.yaml")
    proc = sweep(camp, "--out", tiny / "stops", "--workers", 2, cwd=tiny)
    assert proc.returncode == 0, proc.stderr
    assert "2 failed" in proc.stdout
    stopped, discarded = rows(tiny / "stops")
    assert (stopped["status"], stopped["failure_kind"]) == ("failed", "condition")
    # z_k = 1 - 0.9^k first exceeds 0.5 at k = 7
    assert stopped["failure"] == ("ended by the scenario's stop condition plant.z > 0.5 met "
                                  "(plant.z = 0.521703): half way")
    assert float(stopped["final_time_s"]) == pytest.approx(0.07)
    assert (discarded["status"], discarded["failure_kind"]) == ("failed", "discard")
    assert "plant" in discarded["failure"] and "0.03" in discarded["failure"]
    assert float(discarded["final_time_s"]) == pytest.approx(0.03)
    report = json.loads((tiny / "stops" / "report.json").read_text())
    assert report["runs"]["failures_by_kind"] == {"condition": 1, "discard": 1}


@pytest.mark.slow
def test_an_existing_dask_scheduler_gives_identical_rows(tiny, local_run, tmp_path):
    """``--scheduler ADDRESS``: a scheduler and a worker started as separate processes (as a
    user's cluster would be); every process is stopped at the end, whatever happens."""
    pytest.importorskip("dask.distributed")
    env = {k: v for k, v in os.environ.items() if k != "SCV_FMU_DIR"}
    env["PYTHONPATH"] = str(REPO)
    file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                               "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(file)], env=env, cwd=tmp_path,
                              start_new_session=True, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not (file.is_file() and file.read_text().strip()):
            assert time.monotonic() < deadline, "the Dask scheduler did not start in 60 s"
            time.sleep(0.2)
        address = json.loads(file.read_text())["address"]
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers", "2",
             "--nthreads", "1", "--no-dashboard"], env=env, cwd=tmp_path,
            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        out = tiny / "scheduler"
        proc = sweep(write(tiny, CAMPAIGN), "--out", out, "--scheduler", address, cwd=tiny)
        assert proc.returncode == 0, proc.stderr
        assert "(dask, 2 workers)" in proc.stdout
        assert (out / "results.csv").read_text() == (local_run[1] / "results.csv").read_text()
        assert traces(out) == traces(local_run[1])
    finally:
        for p in reversed(procs):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=30)


REAL = """
name: realcamp
base: {base}
overrides:
  system: {{instances: {{controller: {{parameters: {{mode: realtime}}}}}}}}
  run: {{stop_time: 0.4}}
vary:
  k_Rc: {{target: plant.k_Rc, values: [1.0, 0.5]}}
  w0: {{target: plant.w0, values: [0.0, 0.5]}}
metrics: [settling_time_s, peak_abs_delta_f_deg, last_contact_time_s, fallback_count,
          final_time_s, run.steps_done]
"""


@pytest.mark.fmu
@pytest.mark.slow
def test_project_fmus_local_and_dask_identical_and_a_rejected_value_fails(fmu_dir, tmp_path):
    """The supercavitating plant and the QMM controller: 4 short runs (0.4 s, realtime
    controller), with the local pool and a Dask LocalCluster. k_Rc = 0.5 makes the cavity too
    small for the vehicle: the plant FMU refuses it at initialisation, a failed run with the
    FMU's reason, and the campaign goes on."""
    pytest.importorskip("dask.distributed")
    camp = write(tmp_path, REAL.format(base=REPO / "scenarios" / "paper_nominal.yaml"))
    outs = {}
    for executor in ("local", "dask"):
        outs[executor] = tmp_path / executor
        proc = sweep(camp, "--out", outs[executor], "--workers", 2, "--executor", executor,
                     "--fmu-dir", fmu_dir, "--quiet", cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
    assert (outs["dask"] / "results.csv").read_text() == \
        (outs["local"] / "results.csv").read_text()
    assert traces(outs["dask"]) == traces(outs["local"])
    table = rows(outs["local"])
    assert [(r["k_Rc"], r["w0"], r["status"]) for r in table] == [
        ("1.0", "0.0", "ok"), ("1.0", "0.5", "ok"), ("0.5", "0.0", "failed"),
        ("0.5", "0.5", "failed")]
    assert all(r["run.steps_done"] == "50" and r["final_time_s"] == "0.4" for r in table[:2])
    assert table[0]["peak_abs_delta_f_deg"] != table[1]["peak_abs_delta_f_deg"]
    for r in table[2:]:
        assert r["failure_kind"] == "error"
        assert r["failure"].startswith("plant: fmi2ExitInitializationMode returned error")
        assert "(in initialisation); plant logged: [plant] R = 0.0508 m: vehicle radius must " \
               "be smaller than the cavity radius" in r["failure"]
        assert r["failure"].endswith("the vehicle does not fit its cavity")


def test_kill_9_leaves_no_run_behind_and_resume_completes(tiny, local_run, tmp_path):
    """SIGKILL of the campaign (no chance to clean up): its run processes notice that their
    parent is gone and end, removing their temporary folders; --resume completes the table."""
    out, temp = tiny / "killed", tmp_path / "tmp"
    temp.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "SCV_FMU_DIR"}
    env["TMPDIR"] = str(temp)                 # where the runs' temporary folders go
    write(tiny, CAMPAIGN)
    proc = subprocess.Popen([sys.executable, str(REPO / "orchestrate.py"), "sweep", "camp.yaml",
                             "--out", str(out), "--workers", "1", "--quiet"], cwd=tiny, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rows_file = out / "rows.jsonl"
    deadline = time.monotonic() + 60
    while not (rows_file.is_file() and rows_file.read_text()):
        assert time.monotonic() < deadline and proc.poll() is None, "no run finished in 60 s"
        time.sleep(0.05)
    pattern = f"orchestrator.campaign.child {proc.pid} "
    while subprocess.run(["pgrep", "-f", pattern], capture_output=True).returncode != 0:
        assert time.monotonic() < deadline and proc.poll() is None, "no second run started"
        time.sleep(0.02)                      # until the next run's process is up
    assert any(temp.iterdir())
    proc.kill()
    proc.wait(timeout=30)
    deadline = time.monotonic() + 10          # the watchdog polls every 0.5 s
    while subprocess.run(["pgrep", "-f", pattern], capture_output=True).returncode == 0 or \
            any(temp.iterdir()):
        assert time.monotonic() < deadline, "a run process or its folder outlived the campaign"
        time.sleep(0.1)
    assert 1 <= len(rows_file.read_text().splitlines()) < 4
    proc = sweep(tiny / "camp.yaml", "--out", out, "--resume", "--quiet", cwd=tiny)
    assert proc.returncode == 0, proc.stderr
    assert (out / "results.csv").read_text() == (local_run[1] / "results.csv").read_text()
    assert traces(out) == traces(local_run[1])


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("trial", [1, 2, 3])
def test_a_signal_to_the_campaign_stops_its_runs_and_leaves_nothing(tiny, tmp_path, signum,
                                                                    code, trial):
    """SIGINT/SIGTERM of ``orchestrate sweep`` while runs are in progress: exit 130/143, the
    run processes stop (SIGTERM, a clean stop between steps), no temporary folder is left."""
    camp = write(tmp_path, CAMPAIGN.replace("base: base.yaml", f"base: {tiny / 'base.yaml'}")
                 .replace("overrides: {run: {stop_time: 1.0}}",
                          "overrides: {run: {stop_time: 1000.0}, system: {instances: {plant: "
                          "{parameters: {busy_s: 0.002}}}}}"))
    out, temp = tmp_path / "out", tmp_path / "tmp"
    temp.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "SCV_FMU_DIR"}
    env["TMPDIR"] = str(temp)
    proc = subprocess.Popen([sys.executable, str(REPO / "orchestrate.py"), "sweep", str(camp),
                             "--out", str(out), "--workers", "2", "--quiet"], cwd=tiny, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    pattern = f"orchestrator.campaign.child {proc.pid} "
    deadline = time.monotonic() + 60
    while not any(temp.glob("scv-tmp-*/orchestrator-*")):
        assert time.monotonic() < deadline and proc.poll() is None, "no run started"
        time.sleep(0.05)                      # a run has unpacked its FMUs
    time.sleep(0.5)
    os.kill(proc.pid, signum)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    assert subprocess.run(["pgrep", "-f", pattern], capture_output=True).returncode != 0
    assert list(temp.iterdir()) == []
