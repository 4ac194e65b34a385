"""Capability flags that tell the truth (issue 13): what each FMU declares is what it does.

- QMMController computes exactly one sample per doStep: it declares
  canHandleVariableCommunicationStepSize="false" and refuses another step with a reason.
- SupercavPlant accepts any h > 0 (flag "true"): ``dt`` is the maximum internal step, a step
  that ``dt`` does not divide is integrated in equal substeps h / ceil(h / dt), reported once.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from support import run_json

import scv_plant

pytestmark = pytest.mark.fmu

HARNESS = Path(__file__).resolve().parents[1] / "conformance"


def run_harness(body: str, *args: str) -> dict:
    """``body`` in a fresh interpreter with the conformance harness (Probe, emit) imported."""
    head = f"import sys\nsys.path.insert(0, {str(HARNESS)!r})\nfrom harness import Probe, emit\n"
    return run_json(head + body, *args)


@pytest.mark.parametrize("model,variable", [("QMMController", False), ("SupercavPlant", True)])
def test_variable_step_flag_matches_what_the_fmu_accepts(fmu_dir, model, variable):
    cs = read_model_description(str(fmu_dir / f"{model}.fmu")).coSimulation
    assert cs.canHandleVariableCommunicationStepSize is variable


def test_controller_refuses_a_step_other_than_ts_with_the_reason(fmu_dir):
    out = run_harness("""
p = Probe(sys.argv[1], "ctl")
init = p.init()
status = p.step(h=0.004)
emit({"init": init, "status": status, "errors": p.errors()})
""", str(fmu_dir / "QMMController.fmu"))
    assert out["init"] == [0, 0, 0]
    assert out["status"] == 3                                   # fmi2Error
    assert any("differs from the sample time Ts" in m[2] for m in out["errors"]), out["errors"]


PLANT = """
p = Probe(sys.argv[1], "plant")
dt, h = float(sys.argv[2]), float(sys.argv[3])
s = p.slave
vr = {v.name: v.valueReference for v in p.vars}
init = [p.call(s.setupExperiment, None, 0.0), p.call(s.enterInitializationMode),
        p.call(s.setReal, [vr["dt"]], [dt]), p.call(s.exitInitializationMode)]
p.call(s.setReal, [vr["delta_f"]], [0.05])
rows, statuses = [], []
for k in range(4):
    statuses.append(p.call(s.fmi2DoStep, s.component, k * h, h, 1))
    rows.append(s.getReal([vr["z"], vr["w"], vr["theta"], vr["q"]]))
emit({"init": init, "statuses": statuses, "rows": rows, "messages": p.messages})
"""


def _core(dt: float, h: float) -> list:
    sim = scv_plant.PlantSimulator(scv_plant.VehicleParams(k_Rc=1.0), x0=(0.0, 0.0, 0.0, 0.0), dt=dt)
    rows = []
    for _ in range(4):
        sim.step(u=(0.05, 0.0), h=h)
        o = sim.outputs()
        rows.append([o.z, o.w, o.theta, o.q])
    return rows


def test_plant_dt_that_does_not_divide_the_step_is_integrated_as_documented_and_reported(fmu_dir):
    out = run_harness(PLANT, str(fmu_dir / "SupercavPlant.fmu"), "0.0013", "0.008")
    assert out["init"] == [0, 0, 0, 0]
    assert out["statuses"] == [1, 0, 0, 0]          # fmi2Warning once, then fmi2OK
    warnings = [m[2] for m in out["messages"] if m[0] == 1]
    assert len(warnings) == 1 and "does not divide" in warnings[0], out["messages"]
    assert "7 RK4 substeps" in warnings[0]          # ceil(0.008 / 0.0013) = 7
    np.testing.assert_allclose(out["rows"], _core(0.0013, 0.008), rtol=1e-12, atol=1e-15)


def test_plant_dt_that_divides_the_step_runs_without_warning(fmu_dir):
    out = run_harness(PLANT, str(fmu_dir / "SupercavPlant.fmu"), "0.001", "0.008")
    assert out["statuses"] == [0, 0, 0, 0]
    assert not [m for m in out["messages"] if m[0] >= 1], out["messages"]
    np.testing.assert_allclose(out["rows"], _core(0.001, 0.008), rtol=1e-12, atol=1e-15)
