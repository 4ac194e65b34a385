"""Values outside what the FMUs can compute: refused with fmi2Error and a message, never NaN/inf
outputs with fmi2OK (issue 16). Each case in a fresh interpreter with its own instance."""
from __future__ import annotations

import pytest
from support import run_json

pytestmark = pytest.mark.fmu

CASES = """
import math, sys
from fmu_tools import Driver, emit
folder = sys.argv[1]
out = {}

def attempt(key, fmu, init=None, **values):
    d = Driver(f"{folder}/{fmu}.fmu", name=key, logging=True)
    try:
        d.init(**(init or {}))
        d.set(**values)
        out[key] = "accepted"
    except Exception as exc:  # fmpy raises on an error status
        out[key] = type(exc).__name__ + ": " + str(exc)

attempt("plant_input_10rad", "SupercavPlant", delta_f=10.0)
attempt("plant_input_1rad", "SupercavPlant", delta_f=1.0)
attempt("plant_k_Rc_huge", "SupercavPlant", init={"k_Rc": 1e308})
attempt("ctl_z_ref_huge", "QMMController", z_ref=1e308)
attempt("ctl_z_ref_ok", "QMMController", z_ref=-50.0)
d = Driver(f"{folder}/QMMController.fmu", name="far", logging=True)
d.init()
d.set(z=1e300, w=0.0, theta=0.0, q=0.0, z_ref=1.0)
steps = []
for k in range(3):
    st = d.step(k * 0.008, 0.008)
    vals = d.get("delta_f", "delta_c", "z_ref_applied", "pi1", "pi3", "gamma", "status")
    steps.append([st, all(math.isfinite(v) for v in vals[:-1]), vals[-1]])
out["far_measurement"] = steps
emit(out)
"""


@pytest.fixture(scope="module")
def cases(fmu_dir):
    return run_json(CASES, str(fmu_dir), timeout=600)


def test_a_plant_input_outside_its_declared_range_is_refused(cases):
    assert cases["plant_input_10rad"].startswith("FMICallException")
    assert "status 3" in cases["plant_input_10rad"]              # fmi2Error
    assert cases["plant_input_1rad"] == "accepted"


def test_a_cavity_scale_that_overflows_is_refused_at_initialisation(cases):
    assert "fmi2ExitInitializationMode" in cases["plant_k_Rc_huge"]


def test_a_reference_beyond_the_declared_range_is_refused(cases):
    assert "fmi2SetReal" in cases["ctl_z_ref_huge"] and "status 3" in cases["ctl_z_ref_huge"]
    assert cases["ctl_z_ref_ok"] == "accepted"


def test_a_measurement_beyond_the_model_gives_bad_input_and_finite_outputs(cases):
    for status, finite, ctl_status in cases["far_measurement"]:
        assert status == 0 and finite and ctl_status == 3      # fmi2OK, finite, BAD_INPUT
