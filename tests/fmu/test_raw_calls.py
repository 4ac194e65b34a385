"""The master's raw get/set calls (``FmpySlave.reader``/``writer``) on a built FMU.

They call the FMU's fmi2Get/Set<type> through ctypes handles without ``argtypes`` (cheaper per
call than fmpy's, see ``FmpySlave._bare``): they must move the same values as fmpy's own
``getReal``/``setReal``/``getInteger``, and refuse a buffer of the wrong type, which they would
otherwise read or write as raw memory.
"""
from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description

from orchestrator.fmu import open_slaves
from orchestrator.plan import FmuInfo

pytestmark = pytest.mark.fmu


@pytest.fixture()
def plant(fmu_dir):
    path = fmu_dir / "SupercavPlant.fmu"
    md = read_model_description(str(path))
    info = FmuInfo("plant", str(path), md.modelName, md.guid,
                   md.coSimulation.modelIdentifier, logging=False)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with open_slaves([info]) as slaves:
        s = slaves["plant"]
        s.setup_experiment(0.0, 1.0)
        s.enter_initialization_mode()
        s.exit_initialization_mode()
        yield s, vr


def test_raw_set_and_get_move_the_same_values_as_fmpy(plant):
    s, vr = plant
    inputs = [vr["delta_f"], vr["delta_c"]]
    values = np.array([0.0123, -0.0456])
    s.writer("Real", inputs, values)()
    assert s.get("Real", inputs) == [0.0123, -0.0456]
    s.set("Real", inputs, [0.021, -0.011])          # fmpy's setReal, read back raw
    got = np.zeros(2)
    s.reader("Real", inputs, got)()
    assert got.tolist() == [0.021, -0.011]
    assert s.do_step(0.0, 0.008).name == "OK"
    outs = [vr[n] for n in ("z", "w", "theta", "q")]
    raw = np.zeros(4)
    s.reader("Real", outs, raw)()
    assert raw.tolist() == s.get("Real", outs) and raw.any()   # the step moved the state
    contact = np.zeros(1, dtype=np.intc)
    contact[0] = 7                                  # not a contact code: must be overwritten
    s.reader("Integer", [vr["contact"]], contact)()
    assert contact.tolist() == s.get("Integer", [vr["contact"]])


@pytest.mark.parametrize("kind, dtype", [("Real", np.float32), ("Real", np.int64),
                                         ("Integer", np.float64), ("Integer", np.int64)])
def test_raw_calls_refuse_a_buffer_of_another_c_type(plant, kind, dtype):
    s, vr = plant
    with pytest.raises(ValueError, match="dtype"):
        s.reader(kind, [vr["contact" if kind == "Integer" else "z"]], np.zeros(1, dtype=dtype))
    with pytest.raises(ValueError, match="contiguous"):
        s.writer("Real", [vr["delta_f"], vr["delta_c"]], np.zeros(4)[::2])
