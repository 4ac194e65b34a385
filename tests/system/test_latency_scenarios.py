"""The command-latency scenarios through ``orchestrate.py`` and the built FMUs (docs/latency.md).

Gauss-Seidel coupling gives latency 0, Jacobi coupling one sample; the default controller
(``command_latency: auto``) must detect it at the second sample and stay certified. Numbers
checked: those promised by docs/latency.md and the README (settling, share of certified
samples, no planing contact, recovery from tail slaps); the mismatch scenario must be flagged
in the summary (status 6) and in controller.log.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orchestrator.recorder import read_csv

REPO = Path(__file__).resolve().parents[2]

pytestmark = [pytest.mark.fmu, pytest.mark.slow]


def _orchestrate(name: str, out: Path, fmu_dir: Path) -> tuple[dict, object]:
    proc = subprocess.run(
        [sys.executable, str(REPO / "orchestrate.py"), str(REPO / "scenarios" / f"{name}.yaml"),
         "--out", str(out), "--quiet", "--no-plots", "--fmu-dir", str(fmu_dir)],
        capture_output=True, text=True, timeout=600, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    return json.loads((out / "summary.json").read_text()), read_csv(out / "result.csv")


def _recovery(c, z_ref: float) -> float:
    """Last time [s] with |z - z_ref| above 2 % of the step (2 cm at rest) or |w| > 5 cm/s."""
    t, z, w = c.column("time"), c.column("plant.z"), c.column("plant.w")
    out = np.nonzero((np.abs(z - z_ref) > max(0.02, 0.02 * abs(z_ref))) | (np.abs(w) > 0.05))[0]
    return float(t[out[-1] + 1]) if out.size else 0.0


STEPS = [("paper_nominal_jacobi", 1.0, 2.5), ("paper_krc08_jacobi", 1.0, 2.5),
         ("paper_krc12_jacobi", 1.0, 2.5), ("paper_nominal", 1.0, 1.5),
         ("step_5m", 5.0, 7.0), ("step_5m_jacobi", 5.0, 7.0)]


@pytest.mark.parametrize("name, z_ref, by", STEPS, ids=[s[0] for s in STEPS])
def test_steps_are_certified_at_either_latency(name, z_ref, by, tmp_path, fmu_dir):
    summary, c = _orchestrate(name, tmp_path / "out", fmu_dir)
    assert summary["completed"]
    status = c.column("controller.status")[1:]                 # row 0: before the first sample
    assert status[0] == 7 and np.mean(status == 0) >= 0.99
    assert summary["metrics"]["last_contact_time_s"] is None
    if z_ref == 1.0:
        assert summary["metrics"]["settling_time_s"] <= by
    else:                                                      # 5 m: within 0.1 m by 7 s
        t, z = c.column("time"), c.column("plant.z")
        assert np.all(np.abs(z[t >= by] - z_ref) <= 0.1)
    log = (tmp_path / "out" / "controller.log").read_text()
    want = "1 sample(s)" if "jacobi" in name else "0 sample(s)"
    assert f"measured command latency: {want}" in log


@pytest.mark.parametrize("name, by", [("tailslap_w1p0_jacobi", 2.5), ("tailslap_w1p5_jacobi", 2.5),
                                      ("tailslap_w1p5", 3.0)])
def test_tail_slaps_recover_without_contact(name, by, tmp_path, fmu_dir):
    summary, c = _orchestrate(name, tmp_path / "out", fmu_dir)
    assert summary["completed"] and summary["metrics"]["last_contact_time_s"] is None
    assert _recovery(c, 0.0) <= by
    assert summary["metrics"]["peak_abs_delta_f_deg"] <= 20.0


def test_a_wrong_fixed_latency_is_flagged(tmp_path, fmu_dir):
    summary, c = _orchestrate("latency_mismatch", tmp_path / "out", fmu_dir)
    assert summary["metrics"]["fallbacks_by_status"].get("6", 0) >= 100
    log = (tmp_path / "out" / "controller.log").read_text()
    assert "WARNING" in log and "LATENCY_MISMATCH" in log and "certified for latency 1" in log
