"""SIGINT and SIGTERM during a run (issue 16): a clean stop between two steps, never an FMU
error; the FMUs freed, partial results and summary.json written, no temporary folder left,
exit 130 / 143. Each signal is tried three times, each time in a fresh ``orchestrate.py``.

The tiny plant spins in Python code inside every doStep (``busy_s``), so the signal lands
inside an FMI call almost every time: there a raising handler would turn into fmi2Fatal.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orchestrator.recorder import read_csv

REPO = Path(__file__).resolve().parents[2]
TINY = Path(__file__).resolve().parent / "tiny_fmus"

SCENARIO = """
name: sig
system:
  instances:
    controller:
      fmu: {fmu_dir}/OrchTinyController.fmu
      parameters: {{kp: 10.0, mode: p}}
    plant:
      fmu: {fmu_dir}/OrchTinyPlant.fmu
      parameters: {{k: 1.0, busy_s: 0.002}}
  connections:
    - {{from: plant.z, to: controller.z}}
    - {{from: controller.delta_f, to: plant.delta_f}}
run:
  stop_time: 1000.0
  step_size: 0.01
  events:
    - {{time: 0.0, set: {{controller.z_ref: 1.0}}}}
"""


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny_fmus")
    for script in ("OrchTinyPlant.py", "OrchTinyController.py"):
        subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(TINY / script),
                        "-d", str(out)], check=True, capture_output=True, cwd=out)
    return out


def start(tmp_path: Path, fmu_dir: Path, out: Path, *extra: str) -> tuple[subprocess.Popen,
                                                                           Path]:
    scen = tmp_path / "sig.yaml"
    scen.write_text(SCENARIO.format(fmu_dir=fmu_dir))
    tmp = tmp_path / "tmp"
    tmp.mkdir(exist_ok=True)
    env = {**os.environ, "TMPDIR": str(tmp)}
    env.pop("SCV_FMU_DIR", None)
    proc = subprocess.Popen([sys.executable, str(REPO / "orchestrate.py"), str(scen), "--out",
                             str(out), "--no-plots", "--quiet", *extra], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, tmp


def wait_for_steps(out: Path, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    """Until the loop runs: the orchestrator's log says the FMUs were initialised."""
    deadline = time.monotonic() + timeout
    log = out / "orchestrator.log"
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"orchestrate.py ended early: {proc.communicate()}")
        if log.exists() and "initialised" in log.read_text():
            time.sleep(0.5)                      # well into the loop (about 250 steps)
            return
        time.sleep(0.05)
    raise AssertionError("the run did not start")


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("trial", [1, 2, 3])
def test_a_signal_mid_run_stops_cleanly_with_results(fmu_dir, tmp_path, signum, code, trial):
    out = tmp_path / "out"
    proc, tmp = start(tmp_path, fmu_dir, out)
    wait_for_steps(out, proc)
    os.kill(proc.pid, signum)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stderr
    name = signal.Signals(signum).name
    assert "(step): interrupted by " in stderr and name in stderr
    summary = json.loads((out / "summary.json").read_text())
    stopped = summary["stopped"]
    assert summary["completed"] is False
    assert stopped["status"] == "interrupted" and stopped["signal"] == name
    assert stopped["instance"] is None and stopped["phase"] == "step"
    assert 0.0 < stopped["time_s"] < 1000.0
    table = read_csv(out / "result.csv")
    assert len(table.time) == summary["run"]["rows_written"] >= 2
    assert table.time[-1] == pytest.approx(summary["final_time_s"])
    plant_log = (out / "plant.log").read_text() + (out / "orchestrator.log").read_text()
    assert "fatal" not in plant_log.lower() and "KeyboardInterrupt" not in plant_log
    assert list(tmp.iterdir()) == []             # the unpacked FMUs were removed


def test_a_signal_before_the_run_exits_143_and_leaves_nothing(fmu_dir, tmp_path):
    """SIGTERM while the scenario is checked: no FMU loaded yet, exit 143 at once."""
    out = tmp_path / "out"
    scen = tmp_path / "sig.yaml"
    scen.write_text(SCENARIO.format(fmu_dir=fmu_dir))
    code = ("import os, signal, sys; from orchestrator import checks, cli\n"
            "real = checks.build_plan\n"
            "def slow(*a, **k):\n"
            "    os.kill(os.getpid(), signal.SIGTERM)\n"
            "    return real(*a, **k)\n"
            "checks.build_plan = slow\n"
            "import orchestrator.runner as r; r.build_plan = slow\n"
            f"sys.exit(cli.main([{str(scen)!r}, '--out', {str(out)!r}, '--quiet']))\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 143, proc.stderr
    assert "error: interrupted by SIGTERM" in proc.stderr
    assert not out.exists()
