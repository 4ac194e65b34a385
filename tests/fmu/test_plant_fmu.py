"""The built SupercavPlant FMU through fmpy, each scenario in a fresh interpreter."""
from __future__ import annotations

import json

import pytest
from support import run_json, run_python

pytestmark = pytest.mark.fmu

TRIM = (0.09933, 0.03214)


def test_validates_with_no_problem(fmu_dir):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu_dir / "SupercavPlant.fmu")) == []


def test_model_description_is_complete(fmu_dir):
    from fmpy import read_model_description

    md = read_model_description(str(fmu_dir / "SupercavPlant.fmu"))
    names = {v.name: v for v in md.modelVariables}
    for n in ("delta_f", "delta_c"):
        assert names[n].causality == "input"
    for n in ("z", "w", "theta", "q", "F_p", "contact", "pi1", "pi3", "h_imm", "alpha", "Rc"):
        assert names[n].causality == "output"
    assert names["contact"].type == "Integer"
    assert names["z"].unit == "m" and names["q"].unit == "rad/s"
    assert names["k_Rc"].causality == "parameter" and names["k_Rc"].variability == "fixed"
    assert md.defaultExperiment.stepSize == "0.008" or float(md.defaultExperiment.stepSize) == 0.008
    assert len(md.initialUnknowns) == len(md.outputs) > 0
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate


RUN = """
import sys, numpy as np
from fmu_tools import Driver, emit
fmu = sys.argv[1]
def run(k_Rc, n=50, kick=np.deg2rad(1.0), name="p"):
    d = Driver(fmu, name)
    d.init(k_Rc=k_Rc)
    rows = []
    for k in range(n):
        d.set(delta_f=%r, delta_c=%r + (kick if k < 12 else 0.0))
        assert d.step(k * 0.008, 0.008) == 0
        rows.append(d.get("z", "w", "theta", "q", "F_p", "contact"))
    d.close()
    return rows
""" % TRIM


def test_full_run_stays_finite_and_reaches_planing(fmu_dir):
    out = run_json(RUN + "emit(run(1.0))", str(fmu_dir / "SupercavPlant.fmu"))
    assert len(out) == 50
    assert all(all(v == v for v in row) for row in out)  # no NaN
    assert any(row[5] != 0 for row in out), "the 1 deg cavitator kick should cause planing contact"


def test_two_instances_with_different_cavities_side_by_side(fmu_dir):
    code = RUN + """
a = Driver(fmu, "nominal"); b = Driver(fmu, "small")
a.init(k_Rc=1.0); b.init(k_Rc=0.8)
out = []
for k in range(40):
    for d in (a, b):
        d.set(delta_f=%r, delta_c=%r + (np.deg2rad(1.0) if k < 12 else 0.0))
        assert d.step(k * 0.008, 0.008) == 0
    out.append([a.get("z", "Rc"), b.get("z", "Rc")])
a.close(); b.close()
emit({"pair": out, "alone_nominal": run(1.0, 40), "alone_small": run(0.8, 40)})
""" % TRIM
    out = run_json(code, str(fmu_dir / "SupercavPlant.fmu"))
    pair = out["pair"]
    assert pair[0][0][1] == pytest.approx(0.090175, rel=1e-4)
    assert pair[0][1][1] == pytest.approx(0.8 * 0.090175, rel=1e-4)
    # interleaved instances do not disturb each other: identical to each one run alone
    assert [p[0][0] for p in pair] == [r[0] for r in out["alone_nominal"]]
    assert [p[1][0] for p in pair] == [r[0] for r in out["alone_small"]]
    assert pair[-1][0][0] != pair[-1][1][0]


def test_state_save_restore_and_serialize_replay_bit_exactly(fmu_dir, tmp_path):
    code = RUN + """
d = Driver(fmu, "p"); d.init(k_Rc=0.8)
u = lambda k: dict(delta_f=%r, delta_c=%r + (np.deg2rad(1.0) if k < 12 else 0.0))
for k in range(10):
    d.set(**u(k)); d.step(k * 0.008, 0.008)
state = d.slave.getFMUstate()
blob = d.slave.serializeFMUstate(state)
open(sys.argv[2], "wb").write(bytes(blob))
first = []
for k in range(10, 40):
    d.set(**u(k)); d.step(k * 0.008, 0.008); first.append(d.get("z", "w", "theta", "q", "F_p"))
d.slave.setFMUstate(state)
again = []
for k in range(10, 40):
    d.set(**u(k)); d.step(k * 0.008, 0.008); again.append(d.get("z", "w", "theta", "q", "F_p"))
d.slave.freeFMUstate(state)
d.close()
emit({"first": first, "again": again})
""" % TRIM
    blob = tmp_path / "state.bin"
    out = run_json(code, str(fmu_dir / "SupercavPlant.fmu"), str(blob))
    assert out["first"] == out["again"]
    assert any(r[4] != 0.0 for r in out["first"]), "replayed window must include planing (delay buffer matters)"
    # restore the serialized state into a new instance in another process
    code2 = RUN + """
d = Driver(fmu, "other")
d.init(k_Rc=0.8)
state = d.slave.deSerializeFMUstate(open(sys.argv[2], "rb").read())
d.slave.setFMUstate(state)
u = lambda k: dict(delta_f=%r, delta_c=%r + (np.deg2rad(1.0) if k < 12 else 0.0))
rows = []
for k in range(10, 40):
    d.set(**u(k)); d.step(k * 0.008, 0.008); rows.append(d.get("z", "w", "theta", "q", "F_p"))
d.close()
emit(rows)
""" % TRIM
    assert run_json(code2, str(fmu_dir / "SupercavPlant.fmu"), str(blob)) == out["first"]


def test_reset_returns_to_the_initial_state(fmu_dir):
    code = RUN + """
d = Driver(fmu, "p"); d.init(k_Rc=1.0, z0=0.5)
d.set(delta_f=0.3); d.step(0.0, 0.008)
moved = d.get("z", "w")
d.slave.reset()
d.init(k_Rc=1.0, z0=0.5)
emit({"moved": moved, "after": d.get("z", "w", "theta", "q")})
"""
    out = run_json(code, str(fmu_dir / "SupercavPlant.fmu"))
    assert out["after"] == [0.5, 0.0, 0.0, 0.0]
    assert out["moved"][1] != 0.0


BAD = """
import sys, math
from fmu_tools import Driver, emit
d = Driver(sys.argv[1], "bad")
"""


@pytest.mark.parametrize("setup, expect", [
    ("d.init(); d.set(delta_f=float('nan'))", "'delta_f' = nan is not finite"),
    ("d.init(); d.set(delta_c=float('inf'))", "'delta_c' = inf is not finite"),
    ("d.init(k_Rc=-1.0)", "k_Rc"),
    ("d.init(V=0.0)", "V"),
    ("d.init(R=0.2)", "R"),
])
def test_bad_input_is_discarded_with_a_named_reason(fmu_dir, setup, expect):
    code = BAD + """
from fmpy.fmi1 import FMICallException
try:
    """ + setup + """
    status = d.step(0.0, 0.008)
except FMICallException as exc:   # the shim refuses the offending call itself
    status = exc.status
z = d.get("z", "w", "theta", "q")
emit({"status": status, "finite": all(math.isfinite(v) for v in z)})
"""
    proc = run_python(code, str(fmu_dir / "SupercavPlant.fmu"))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["status"] in (2, 3)  # fmi2Discard or fmi2Error, never fatal
    assert out["finite"]
    assert expect in proc.stdout + proc.stderr


def test_step_not_a_multiple_of_the_internal_step_is_handled(fmu_dir):
    # 0.0075 s is not a multiple of the 0.5 ms internal step: the plant adapts its substep
    code = BAD + """
d.init()
ok = [d.step(k * 0.0075, 0.0075) for k in range(4)]
emit({"status": ok, "z": d.get("z")[0]})
"""
    out = run_json(code, str(fmu_dir / "SupercavPlant.fmu"))
    assert out["status"] == [0, 0, 0, 0]
    assert out["z"] == out["z"]


def test_the_fmu_runs_and_logs_its_compiled_chunk(fmu_dir):
    # build_fmus.py compiles scv_plant/_kernels.c into the FMU (it needs gcc for the shim anyway)
    code = BAD + """
d.init()
emit({"status": [d.step(k * 0.008, 0.008) for k in range(3)]})
"""
    proc = run_python(code, str(fmu_dir / "SupercavPlant.fmu"))
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1])["status"] == [0, 0, 0]
    assert "contact-free chunks: compiled kernel (_kernels.so, source " in proc.stdout
