"""FMU state: get/set round trip, serialisation, and restore into a new instance in another process."""
from __future__ import annotations

import pytest
from conformance_support import run_harness

pytestmark = pytest.mark.fmu

BEFORE, AFTER = 3, 3  # steps before the snapshot and replayed after it


def _capabilities(fmu_path) -> tuple:
    from fmpy import read_model_description

    cs = read_model_description(str(fmu_path)).coSimulation
    return bool(cs.canGetAndSetFMUstate), bool(cs.canSerializeFMUstate)


def test_get_set_state_replays_bit_exactly(fmu_path):
    if not _capabilities(fmu_path)[0]:
        pytest.skip("canGetAndSetFMUstate is false")
    out = run_harness(f"""
p = Probe(sys.argv[1], "state")
assert p.init() == [0, 0, 0]
p.run(0, {BEFORE})
t = p.t
state = p.slave.getFMUstate()
first = p.run({BEFORE}, {AFTER})
p.slave.setFMUstate(state)
p.t = t
again = p.run({BEFORE}, {AFTER})
p.slave.freeFMUstate(state)
p.close()
emit({{"first": first, "again": again}})
""", str(fmu_path))
    assert out["again"] == out["first"]


def test_serialized_state_restored_in_another_process_replays_bit_exactly(fmu_path, tmp_path):
    if not all(_capabilities(fmu_path)):
        pytest.skip("canGetAndSetFMUstate or canSerializeFMUstate is false")
    blob = tmp_path / "state.bin"
    first = run_harness(f"""
p = Probe(sys.argv[1], "writer")
assert p.init() == [0, 0, 0]
p.run(0, {BEFORE})
state = p.slave.getFMUstate()
open(sys.argv[2], "wb").write(bytes(p.slave.serializeFMUstate(state)))
p.slave.freeFMUstate(state)
rows = p.run({BEFORE}, {AFTER})
p.close()
emit({{"t": p.t - {AFTER} * p.h, "rows": rows}})
""", str(fmu_path), str(blob))
    again = run_harness(f"""
p = Probe(sys.argv[1], "reader")
state = p.slave.deSerializeFMUstate(open(sys.argv[2], "rb").read())
p.slave.setFMUstate(state)
p.slave.freeFMUstate(state)
p.t = float(sys.argv[3])
rows = p.run({BEFORE}, {AFTER})
p.close()
emit(rows)
""", str(fmu_path), str(blob), repr(first["t"]))
    assert again == first["rows"]


def test_garbage_state_bytes_are_refused_without_crash(fmu_path):
    if not all(_capabilities(fmu_path)):
        pytest.skip("canGetAndSetFMUstate or canSerializeFMUstate is false")
    out = run_harness("""
from ctypes import byref, c_void_p
from fmpy.fmi2 import fmi2Byte
p = Probe(sys.argv[1], "garbage")
garbage = b"this is not an FMU state" * 4
state = c_void_p()
status = p.call(p.slave.fmi2DeSerializeFMUstate, p.slave.component,
                (fmi2Byte * len(garbage)).from_buffer_copy(garbage), len(garbage), byref(state))
if status <= 1:  # accepted as bytes: then setting it must be refused
    status = p.call(p.slave.fmi2SetFMUstate, p.slave.component, state)
recovery = [p.call(p.slave.reset)] + p.init() + [p.step()]
p.slave.freeInstance()
emit({"status": status, "recovery": recovery, "errors": p.errors()})
""", str(fmu_path))
    assert out["status"] in (2, 3)
    assert out["errors"]
    assert out["recovery"] == [0, 0, 0, 0, 0]
