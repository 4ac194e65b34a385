"""The built QMMController FMU through fmpy: modes and their messages, in fresh interpreters."""
from __future__ import annotations

import pytest
from support import run_json, run_python

pytestmark = pytest.mark.fmu

RUN = """
import sys
from fmu_tools import Driver, emit
d = Driver(sys.argv[1], logging=True)
params = eval(sys.argv[2])
d.init(**params)
out = []
for k in range(3):
    d.set(z=0.0, w=0.0, theta=0.0, q=0.0, z_ref=1.0)
    st = d.step(k * 0.008, 0.008)
    out.append([st] + d.get("status", "aug_level", "delta_f", "gamma"))
d.close()
emit(out)
"""


@pytest.mark.parametrize("mode", ["realtime", "exact", "augmented", "realtime_augmented",
                                  "exact_augmented"])
def test_every_mode_runs_a_certified_sample(fmu_dir, mode):
    rows = run_json(RUN, str(fmu_dir / "QMMController.fmu"), repr({"mode": mode}))
    assert [r[0] for r in rows] == [0, 0, 0]                   # fmi2OK
    assert all(r[1] == 0 for r in rows), rows                  # status: certified
    assert all(abs(r[3]) <= 0.349066 for r in rows)            # |delta_f| <= 20 deg
    if "augmented" in mode:
        assert all(r[2] >= 0 for r in rows), rows              # a set certified it
    else:
        assert all(r[2] == -1.0 for r in rows), rows
    if mode != "augmented":       # k = 0 starts on the plan; k >= 1 solve for a real gamma
        assert all(r[4] > 0 for r in rows[1:]), rows


def test_a_table_for_other_weights_is_reported_through_the_fmu_logger(fmu_dir):
    proc = run_python(RUN, str(fmu_dir / "QMMController.fmu"), repr({"q1_z": 2.0}))
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout + proc.stderr
    assert "realtime_box.json was built for other settings" in text
    assert "--set NAME=VALUE" in text
