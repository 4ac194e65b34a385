"""FMI 2.0 CS call sequences: the legal path, illegal calls refused, reset, several instances.

Each scenario runs in a fresh interpreter; a crash (segfault, abort) fails the test through the
subprocess' exit status.
"""
from __future__ import annotations

import pytest
from conformance_support import run_harness

pytestmark = pytest.mark.fmu

STEPS = 3  # the controller takes ~60 ms a step and seconds to initialise: keep runs short


def test_legal_sequence_answers_ok_throughout(fmu_path):
    out = run_harness(f"""
p = Probe(sys.argv[1], "legal", logging=True)
statuses = p.init()
for k in range({STEPS}):
    statuses += p.excite(k) + [p.step()]
statuses += [p.call(p.slave.terminate)]
p.slave.freeInstance()
emit({{"statuses": statuses, "errors": p.errors()}})
""", str(fmu_path))
    assert set(out["statuses"]) <= {0, 1}, out
    assert out["errors"] == []


@pytest.mark.parametrize("probe", [
    "doStep before initialisation", "h = 0", "h < 0", "time gap", "set output",
    "set fixed parameter after init", "bad value reference", "NaN input",
])
def test_illegal_call_is_refused_logged_and_recoverable(fmu_path, probe):
    out = run_harness("emit(illegal_call(sys.argv[1], sys.argv[2]))", str(fmu_path), probe)
    if "skip" in out:
        pytest.skip(out["skip"])
    assert out["status"] in (2, 3), f"{probe}: answered {out['status']} (want fmi2Discard or fmi2Error)"
    assert out["logged"], f"{probe}: refused without a logged reason (logging was off)"
    assert all(m[0] < 4 for m in out["logged"]), f"{probe}: a message of status fatal: {out['logged']}"
    assert out["recovery"] == [0, 0, 0, 0, 0], f"fmi2Reset did not make the instance usable: {out}"


def test_reset_reproduces_the_first_run(fmu_path):
    out = run_harness(f"""
p = Probe(sys.argv[1], "reset")
assert p.init() == [0, 0, 0]
first = p.run(0, {STEPS})
assert p.call(p.slave.reset) == 0
assert p.init() == [0, 0, 0]
again = p.run(0, {STEPS})
p.close()
emit({{"first": first, "again": again}})
""", str(fmu_path))
    assert out["again"] == out["first"]


def test_two_instances_interleaved_match_each_alone(fmu_path):
    out = run_harness(f"""
a = Probe(sys.argv[1], "a"); b = Probe(sys.argv[1], "b", unzip=a.unzip)
assert a.init() == [0, 0, 0] and b.init() == [0, 0, 0]
pair = []
for k in range({STEPS}):
    a.excite(k); b.excite(k + 5)
    assert a.step() <= 1 and b.step() <= 1
    pair.append([a.get(a.outputs()), b.get(b.outputs())])
a.close(); b.close()
alone = []
for shift in (0, 5):
    c = Probe(sys.argv[1], "alone")
    assert c.init() == [0, 0, 0]
    rows = []
    for k in range({STEPS}):
        c.excite(k + shift); assert c.step() <= 1; rows.append(c.get(c.outputs()))
    c.close()
    alone.append(rows)
emit({{"pair": pair, "alone": alone}})
""", str(fmu_path))
    assert [p[0] for p in out["pair"]] == out["alone"][0]
    assert [p[1] for p in out["pair"]] == out["alone"][1]


def test_free_and_reinstantiate_gives_the_same_run(fmu_path):
    out = run_harness(f"""
runs = []
for i in range(3):
    p = Probe(sys.argv[1], f"again{{i}}")
    assert p.init() == [0, 0, 0]
    runs.append(p.run(0, {STEPS}))
    p.close()
emit(runs)
""", str(fmu_path))
    assert out[1] == out[0] and out[2] == out[0]
