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

LOOP = """
import sys
from pathlib import Path
from fmu_tools import Driver, emit
folder, params, jacobi = Path(sys.argv[1]), eval(sys.argv[2]), sys.argv[3] == "1"
c = Driver(str(folder / "QMMController.fmu"), name="controller", logging=True)
p = Driver(str(folder / "SupercavPlant.fmu"), name="plant", logging=True)
c.init(**params)
p.init()
out, u = [], c.get("delta_f", "delta_c")
for k in range(4):
    z, w, th, q = p.get("z", "w", "theta", "q")
    c.set(z=z, w=w, theta=th, q=q, z_ref=1.0)
    st = c.step(k * 0.008, 0.008)
    out.append([st] + c.get("status", "aug_level", "delta_f", "gamma"))
    if not jacobi:
        u = c.get("delta_f", "delta_c")
    p.set(delta_f=u[0], delta_c=u[1])
    assert p.step(k * 0.008, 0.008) == 0
    u = c.get("delta_f", "delta_c")
c.close(); p.close()
emit(out)
"""


@pytest.mark.parametrize("mode", ["realtime", "exact", "augmented", "realtime_augmented",
                                  "exact_augmented"])
def test_every_mode_runs_a_certified_sample(fmu_dir, mode):
    """Closed loop with the plant FMU (Gauss-Seidel), command_latency 0: every sample certified."""
    rows = run_json(LOOP, str(fmu_dir), repr({"mode": mode, "command_latency": "0"}), "0")
    assert [r[0] for r in rows] == [0, 0, 0, 0]                # fmi2OK
    assert all(r[1] == 0 for r in rows), rows                  # status: certified
    assert all(abs(r[3]) <= 0.349066 for r in rows)            # |delta_f| <= 20 deg
    if "augmented" in mode:
        assert all(r[2] >= 0 for r in rows), rows              # a set certified it
    else:
        assert all(r[2] == -1.0 for r in rows), rows
    if mode != "augmented":       # k = 0 starts on the plan; k >= 1 solve for a real gamma
        assert all(r[4] > 0 for r in rows[1:]), rows


@pytest.mark.parametrize("jacobi", [False, True])
def test_the_default_detects_the_latency_of_the_loop(fmu_dir, jacobi):
    """command_latency auto: status 7 at the first sample, then certified in either loop; under
    Jacobi the latency-1 sets certify (aug_level >= 0, gamma 0: no LK step is certified there)."""
    rows = run_json(LOOP, str(fmu_dir), repr({}), "1" if jacobi else "0")
    assert [r[0] for r in rows] == [0, 0, 0, 0]
    assert [r[1] for r in rows] == [7, 0, 0, 0], rows
    assert all(r[2] >= 0 for r in rows[1:])
    if jacobi:
        assert all(r[4] == 0.0 for r in rows[1:])


def test_a_fixed_latency_is_refused_by_a_mode_that_cannot_certify_it(fmu_dir):
    proc = run_python(RUN, str(fmu_dir / "QMMController.fmu"),
                      repr({"mode": "exact", "command_latency": "1"}))
    assert proc.returncode != 0
    assert "certifies command latency 0 only" in proc.stdout + proc.stderr


def test_a_table_for_other_weights_is_reported_through_the_fmu_logger(fmu_dir):
    proc = run_python(RUN, str(fmu_dir / "QMMController.fmu"), repr({"q1_z": 2.0}))
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout + proc.stderr
    assert "realtime_box.json was built for other settings" in text
    assert "--set NAME=VALUE" in text
