"""FMU state integrity (issue 13): serialised bytes are checked, state pointers are checked.

- The serialised state carries a format version, the FMU's GUID and a CRC-32 of everything
  before it: corrupted, truncated, empty, foreign (the other FMU) and other-version bytes answer
  fmi2Error with a reason at fmi2DeSerializeFMUstate, and change nothing: the instance goes on
  exactly as an untouched one, a live state passed for reuse still restores what it held.
- Every fmi2FMUstate is looked up among the live states of that instance before use: a freed
  pointer, another instance's state, a pointer that is no state, and fmusim v0.0.39's
  fmi2FreeFMUstate(c, FMUstate) instead of (c, &FMUstate) answer fmi2Error, never a crash.
"""
from __future__ import annotations

from pathlib import Path

import pytest
from support import run_json

pytestmark = pytest.mark.fmu

HARNESS = Path(__file__).resolve().parents[1] / "conformance"
HEAD = f"import sys\nsys.path.insert(0, {str(HARNESS)!r})\nfrom harness import Probe, emit\n"

MODELS = ("SupercavPlant", "QMMController")

COMMON = """
import zlib
from ctypes import POINTER, byref, c_size_t, c_void_p, cast, create_string_buffer
from fmpy.fmi2 import fmi2Byte

p = Probe(sys.argv[1], "a")
s, c = p.slave, p.slave.component
assert p.init() == [0, 0, 0]
p.run(0, 5)

def deserialize(data, into=None):
    state = c_void_p() if into is None else into
    before = state.value
    status = p.call(s.fmi2DeSerializeFMUstate, c, (fmi2Byte * len(data)).from_buffer_copy(data),
                    len(data), byref(state))
    return status, state.value == before

def errors_since(n):
    return [m[2] for m in p.messages[n:] if m[0] >= 3]
"""

CORRUPTIONS = """
snapshot = s.getFMUstate()
blob = bytes(s.serializeFMUstate(snapshot))
reference = p.run(5, 5)                       # what the untouched instance does from here
assert p.call(s.fmi2SetFMUstate, c, snapshot) == 0
p.t = p.t0 + 5 * p.h

other = Probe(sys.argv[2], "other")           # the other FMU, for foreign bytes
assert other.init() == [0, 0, 0]
foreign = bytes(other.slave.serializeFMUstate(other.slave.getFMUstate()))

def with_crc(b):
    return b[:-4] + zlib.crc32(b[:-4]).to_bytes(4, "little")

bad = {
    "last 8 bytes zeroed": blob[:-8] + bytes(8),
    "one payload byte flipped": blob[:len(blob) // 2] + bytes([blob[len(blob) // 2] ^ 1])
                                + blob[len(blob) // 2 + 1:],
    "truncated by one byte": blob[:-1],
    "truncated to 20 bytes": blob[:20],
    "empty": b"",
    "random": bytes((37 * i + 11) % 256 for i in range(len(blob))),
    "other FMU": foreign,
    "other version": with_crc(blob[:8] + (3).to_bytes(4, "little") + blob[12:]),
    "older format": b"SCVSHIM1" + blob[8:],
}
result = {}
for name, data in bad.items():
    n = len(p.messages)
    fresh = deserialize(data)
    n2 = len(p.messages)
    reuse = deserialize(data, into=c_void_p(snapshot.value))
    result[name] = {"fresh": fresh, "reuse": reuse, "errors": errors_since(n),
                    "errors_reuse": errors_since(n2)}
good = deserialize(blob)
after = p.run(5, 5)                           # the instance went on as if nothing happened
assert p.call(s.fmi2SetFMUstate, c, snapshot) == 0   # the reused state still holds the snapshot
p.t = p.t0 + 5 * p.h
again = p.run(5, 5)
emit({"crc_ok": zlib.crc32(blob[:-4]) == int.from_bytes(blob[-4:], "little"),
      "bad": result, "good": good[0], "reference": reference, "after": after, "again": again})
"""


@pytest.mark.parametrize("model", MODELS)
def test_corrupted_truncated_and_foreign_state_bytes_are_refused_and_change_nothing(fmu_dir, model):
    other = MODELS[1 - MODELS.index(model)]
    out = run_json(HEAD + COMMON + CORRUPTIONS, str(fmu_dir / f"{model}.fmu"),
                   str(fmu_dir / f"{other}.fmu"))
    assert out["crc_ok"], "the last 4 bytes are the CRC-32 of the rest (zlib.crc32)"
    assert out["good"] == 0
    expect = {"last 8 bytes zeroed": "CRC-32", "one payload byte flipped": "CRC-32",
              "truncated by one byte": "truncated", "truncated to 20 bytes": "truncated",
              "empty": "format", "random": "format", "other FMU": "another FMU",
              "other version": "version 3", "older format": "older format"}
    for name, word in expect.items():
        r = out["bad"][name]
        assert r["fresh"] == [3, True], f"{name}: {r}"   # fmi2Error, no state handed out
        assert r["reuse"] == [3, True], f"{name}: {r}"   # fmi2Error, the live state untouched
        assert len(r["errors"]) >= 1 and len(r["errors_reuse"]) >= 1, name
        assert word in r["errors"][0], f"{name}: {r['errors']}"
    assert out["after"] == out["reference"]
    assert out["again"] == out["reference"]


POINTERS = """
state = s.getFMUstate()
result = {}
n = len(p.messages)
# fmusim v0.0.39: fmi2FreeFMUstate(c, FMUstate) instead of fmi2FreeFMUstate(c, &FMUstate)
result["free(state) instead of free(&state)"] = p.call(s.fmi2FreeFMUstate, c,
                                                        cast(state, POINTER(c_void_p)))
result["still usable after that"] = p.call(s.fmi2SetFMUstate, c, state)
gone = s.getFMUstate()
dangling = c_void_p(gone.value)
s.freeFMUstate(gone)
result["set a freed state"] = p.call(s.fmi2SetFMUstate, c, dangling)
result["free a freed state"] = p.call(s.fmi2FreeFMUstate, c, byref(c_void_p(dangling.value)))
buf = create_string_buffer(b"not a state, not even close", 64)
junk = c_void_p(cast(buf, c_void_p).value)
result["set a pointer that is no state"] = p.call(s.fmi2SetFMUstate, c, junk)
result["get into a pointer that is no state"] = p.call(s.fmi2GetFMUstate, c, byref(junk))
size = c_size_t()
result["size of a pointer that is no state"] = p.call(s.fmi2SerializedFMUstateSize, c, junk,
                                                      byref(size))
twin = Probe(sys.argv[1], "twin")
assert twin.init() == [0, 0, 0]
foreign = twin.slave.getFMUstate()
result["set another instance's state"] = p.call(s.fmi2SetFMUstate, c, foreign)
result["free another instance's state"] = p.call(s.fmi2FreeFMUstate, c, byref(c_void_p(foreign.value)))
result["twin still frees its own"] = p.call(twin.slave.fmi2FreeFMUstate, twin.slave.component,
                                            byref(foreign))
errors = errors_since(n)
result["step after all that"] = p.step()
result["free properly"] = p.call(s.fmi2FreeFMUstate, c, byref(state))
result["state pointer cleared"] = state.value is None
kept = s.getFMUstate()                          # left to fmi2FreeInstance
twin.close()
p.close()
emit({"result": result, "errors": errors})
"""


@pytest.mark.parametrize("model", MODELS)
def test_wrong_state_pointers_answer_error_instead_of_crashing(fmu_dir, model):
    out = run_json(HEAD + COMMON + POINTERS, str(fmu_dir / f"{model}.fmu"))
    r = out["result"]
    refused = ["free(state) instead of free(&state)", "set a freed state", "free a freed state",
               "set a pointer that is no state", "get into a pointer that is no state",
               "size of a pointer that is no state", "set another instance's state",
               "free another instance's state"]
    assert {k: r[k] for k in refused} == {k: 3 for k in refused}
    assert len(out["errors"]) >= len(refused)
    assert any("address (&FMUstate)" in m for m in out["errors"]), out["errors"]
    assert any("not a live FMU state of this instance" in m for m in out["errors"])
    assert r["still usable after that"] == 0 and r["twin still frees its own"] == 0
    assert r["step after all that"] == 0                   # refusals left the instance as it was
    assert r["free properly"] == 0 and r["state pointer cleared"] is True

