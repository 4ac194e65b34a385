"""The project's FMUs against values that would size memory without bound (issue 16)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_check_refuses_a_controller_ts_whose_delay_would_explode(fmu_dir, tmp_path):
    """Ts = 1e-300 s made round(L/V/Ts) astronomic: the history grew to 9.9 GB in 5 min. Now
    the controller refuses it at initialisation, so --check's probe does, in seconds."""
    text = (REPO / "scenarios" / "paper_nominal.yaml").read_text()
    text = text.replace("parameters: {}                 # default configuration",
                        "parameters: {Ts: 1.0e-300}")
    assert "Ts: 1.0e-300" in text
    scen = tmp_path / "ts.yaml"
    scen.write_text(text)
    proc = subprocess.run([sys.executable, str(REPO / "orchestrate.py"), str(scen), "--check",
                           "--fmu-dir", str(fmu_dir)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "controller refuses it at t = 0 s (in initialisation, " \
           "fmi2ExitInitializationMode)" in proc.stderr
    assert "more than 64 samples (d = round(L/V/Ts)); use Ts >= 0.0003721 s" in proc.stderr
