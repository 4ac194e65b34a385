"""The shipped augmented-mode scenarios through the orchestrator and the built FMUs.

Each of ``scenarios/augmented_*.yaml`` runs with ``orchestrate.py`` against the FMUs of the
``fmu_dir`` fixture (``$SCV_FMU_DIR`` or a fresh build); from its ``result.csv`` the test checks
that every sample is certified by an augmented set (status 0, ``aug_level >= 0``), that the set
level only moves inward, and that the vehicle recovers (reference reached, no planing contact,
deflections within 20 deg). The sample-by-sample containment of the state in the selected set
is checked on the plant core in ``tests/unit/controller/test_qmm_augmented.py``.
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
SCENARIOS = ("augmented_raw_nominal", "augmented_raw_krc08", "augmented_raw_krc12",
             "augmented_tailslap", "augmented_tailslap_krc08", "augmented_tailslap_krc12")

pytestmark = [pytest.mark.fmu, pytest.mark.slow]


def _orchestrate(scenario: Path, out: Path, fmu_dir: Path) -> dict:
    proc = subprocess.run(
        [sys.executable, str(REPO / "orchestrate.py"), str(scenario), "--out", str(out),
         "--quiet", "--fmu-dir", str(fmu_dir)],
        capture_output=True, text=True, timeout=600, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    return json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("name", SCENARIOS)
def test_augmented_scenario_is_certified_end_to_end(name, tmp_path, fmu_dir):
    out = tmp_path / "out"
    summary = _orchestrate(REPO / "scenarios" / f"{name}.yaml", out, fmu_dir)
    assert summary["completed"] and summary["stopped"] is None
    m = summary["metrics"]
    # the first sample: command latency not known yet (status 7, docs/latency.md)
    assert m["fallbacks_by_status"] == {"7": 1} and m["last_contact_time_s"] is None
    assert m["peak_abs_delta_f_deg"] < 20.0 and m["peak_abs_delta_c_deg"] < 20.0
    c = read_csv(out / "result.csv")
    status = c.column("controller.status")[1:]                 # row 0: t0, before a sample
    level = c.column("controller.aug_level")[2:]               # from the second sample
    assert status[0] == 7 and np.all(status[1:] == 0)
    assert np.all(level >= 0) and np.all(np.diff(level) >= -1e-9)
    z_ref = 1.0 if "raw" in name else 0.0
    assert abs(c.column("plant.z")[-1] - z_ref) < 2e-3 and abs(c.column("plant.w")[-1]) < 0.01
    if z_ref:
        assert m["settling_time_s"] is not None and m["settling_time_s"] < 1.5
        assert m["overshoot_percent"] < 1.0


def test_step_from_a_tail_slap_needs_the_augmented_sets(tmp_path, fmu_dir):
    """1 m step from w0 = 1 m/s: realtime_augmented settles; plain realtime diverges."""
    shipped = REPO / "scenarios" / "step_from_tailslap.yaml"
    summary = _orchestrate(shipped, tmp_path / "aug", fmu_dir)
    m = summary["metrics"]
    assert summary["completed"] and m["last_contact_time_s"] is None
    assert m["settling_time_s"] is not None and m["settling_time_s"] < 1.5
    assert m["peak_abs_delta_f_deg"] < 20.0 and m["peak_abs_delta_c_deg"] < 20.0
    c = read_csv(tmp_path / "aug" / "result.csv")
    status = c.column("controller.status")[1:]
    level = c.column("controller.aug_level")[1:]
    inside = int(np.argmax(level >= 0))
    assert level[inside] >= 0 and inside < 20           # in the sets within 0.16 s
    assert status[0] == 7                               # latency not known at the first sample
    assert np.all(status[max(inside, 1):] == 0)         # certified from then on
    plain = tmp_path / "plain.yaml"
    plain.write_text(shipped.read_text().replace("mode: realtime_augmented", "mode: realtime"))
    summary = _orchestrate(plain, tmp_path / "plain", fmu_dir)
    assert not summary["completed"] and summary["stopped"]["status"] == "condition"
