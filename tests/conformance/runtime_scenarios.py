"""The runtime scenarios of the conformance checks: each runs in a fresh interpreter.

Each function takes the FMU path (and string arguments) and returns plain data (JSON) about what
the FMU answered; ``runtime_checks.py`` decides what passes. Like ``harness.py``, never import
this module into a process that should not load FMUs.
"""
from __future__ import annotations

from ctypes import byref

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from harness import MESSAGES, Probe, _callbacks, illegal_call

STEPS = 5  # the controller needs ~1 s to instantiate; a few steps show what the suite needs


def sc_instantiate(fmu: str) -> dict:
    """fmi2Instantiate with the modelDescription's guid, then with a wrong one."""
    out = {}
    for key, guid in (("own", None), ("wrong", "{00000000-0000-0000-0000-000000000000}")):
        md = read_model_description(fmu)
        slave = FMU2Slave(guid=guid or md.guid, unzipDirectory=extract(fmu),
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=key)
        try:
            slave.instantiate(loggingOn=False, callbacks=_callbacks())
            out[key] = True
            slave.freeInstance()
        except Exception as exc:  # fmpy raises when fmi2Instantiate returns NULL
            out[key] = False
            out[key + "_error"] = str(exc)
        out[key + "_messages"] = [m[:3] for m in MESSAGES if m[3] == key]
    return out


def sc_legal(fmu: str) -> dict:
    """The legal CS path (4.2.4) with a status for every call: getters in Initialization Mode,
    steps with inputs set, getters after fmi2Terminate. Stops at the first fmi2Error/fmi2Fatal
    (after which the standard allows only fmi2Reset/fmi2FreeInstance, or nothing)."""
    p = Probe(fmu, "legal", logging=True)
    s, calls, rows = p.slave, [], []
    every = [v for v in p.vars if v.type in ("Real", "Integer", "Boolean")]
    listed = {u.variable.name for u in p.md.initialUnknowns}  # 4.2.4 condition 2
    exposed = [v for v in every if v.causality == "output" or v.name in listed]

    def record(label, status):
        calls.append([label, status])
        if status >= 3:
            raise StopIteration(status)

    try:
        record("fmi2SetupExperiment", p.call(s.setupExperiment, None, p.t0))
        record("fmi2EnterInitializationMode", p.call(s.enterInitializationMode))
        record("fmi2Get* of outputs and InitialUnknowns in Initialization Mode", p.get_status(exposed)[0])
        record("fmi2ExitInitializationMode", p.call(s.exitInitializationMode))
        for k in range(STEPS):
            record(f"fmi2Set* inputs before step {k}", max(p.excite(k), default=0))
            status = p.step()
            record(f"fmi2DoStep {k} (t={p.t:.6g}, h={p.h:.6g})", status)
            got, values = p.get_status(p.of("output"))
            rows.append({"step": k, "status": status,
                         "outputs": dict(zip([v.name for v in p.of("output")], values))})
            record(f"fmi2GetReal outputs after step {k}", got)
        record("fmi2Terminate", p.call(s.terminate))
        record("fmi2Get* after fmi2Terminate", p.get_status(every)[0])
        s.freeInstance()
    except StopIteration as stop:
        if stop.value == 3:
            s.freeInstance()
    return {"calls": calls, "rows": rows, "errors": p.errors(), "h": p.h}


def sc_reset(fmu: str) -> dict:
    p = Probe(fmu, "reset")
    first_init = p.init()
    first = p.run(0, STEPS)
    reset = p.call(p.slave.reset)
    again_init = p.init()
    again = p.run(0, STEPS)
    p.close()
    return {"init": first_init + again_init, "reset": reset, "first": first, "again": again}


def sc_two_instances(fmu: str) -> dict:
    a = Probe(fmu, "a"); b = Probe(fmu, "b", unzip=a.unzip)
    assert a.init() == [0, 0, 0] and b.init() == [0, 0, 0], MESSAGES[-4:]
    pair = []
    for k in range(STEPS):
        a.excite(k); b.excite(k + 5)
        assert a.step() <= 1 and b.step() <= 1, MESSAGES[-4:]
        pair.append([a.get(a.outputs()), b.get(b.outputs())])
    a.close(); b.close()
    alone = []
    for shift in (0, 5):
        c = Probe(fmu, "alone")
        assert c.init() == [0, 0, 0], MESSAGES[-4:]
        rows = []
        for k in range(STEPS):
            c.excite(k + shift); assert c.step() <= 1; rows.append(c.get(c.outputs()))
        c.close()
        alone.append(rows)
    return {"a": [r[0] for r in pair], "b": [r[1] for r in pair], "alone": alone}


def sc_reinstantiate(fmu: str) -> list:
    runs = []
    for i in range(3):
        p = Probe(fmu, f"again{i}")
        assert p.init() == [0, 0, 0], p.messages
        runs.append(p.run(0, STEPS))
        p.close()
    return runs


def sc_get_set_state(fmu: str) -> dict:
    p = Probe(fmu, "state")
    assert p.init() == [0, 0, 0], p.messages
    p.run(0, STEPS)
    t = p.t
    state = p.slave.getFMUstate()
    first = p.run(STEPS, STEPS)
    status = p.call(p.slave.setFMUstate, state)
    p.t = t
    again = p.run(STEPS, STEPS) if status <= 1 else []
    p.slave.freeFMUstate(state)
    p.close()
    return {"set_status": status, "first": first, "again": again}


def sc_serialize_write(fmu: str, blob: str) -> dict:
    p = Probe(fmu, "writer")
    assert p.init() == [0, 0, 0], p.messages
    p.run(0, STEPS)
    t = p.t
    state = p.slave.getFMUstate()
    open(blob, "wb").write(bytes(p.slave.serializeFMUstate(state)))
    p.slave.freeFMUstate(state)
    rows = p.run(STEPS, STEPS)
    p.close()
    return {"t": t, "rows": rows}


def sc_serialize_read(fmu: str, blob: str, t: str) -> dict:
    p = Probe(fmu, "reader")
    data = open(blob, "rb").read()
    try:
        state = p.slave.deSerializeFMUstate(data)
        status = p.call(p.slave.setFMUstate, state)
    except FMICallException as exc:
        return {"status": int(exc.status), "rows": [], "errors": p.errors()}
    p.slave.freeFMUstate(state)
    p.t = float(t)
    rows = p.run(STEPS, STEPS) if status <= 1 else []
    p.close()
    return {"status": status, "rows": rows, "errors": p.errors()}


def sc_garbage_state(fmu: str) -> dict:
    from ctypes import c_void_p
    from fmpy.fmi2 import fmi2Byte
    p = Probe(fmu, "garbage")
    garbage = b"this is not an FMU state" * 4
    state = c_void_p()
    status = p.call(p.slave.fmi2DeSerializeFMUstate, p.slave.component,
                    (fmi2Byte * len(garbage)).from_buffer_copy(garbage), len(garbage), byref(state))
    if status <= 1:  # accepted as bytes: then setting it must be refused
        status = p.call(p.slave.fmi2SetFMUstate, p.slave.component, state)
    recovery = [p.call(p.slave.reset)] + p.init() + [p.step()]
    p.slave.freeInstance()
    return {"status": status, "recovery": recovery, "errors": p.errors()}


SCENARIOS = {"instantiate": sc_instantiate, "legal": sc_legal, "reset": sc_reset,
             "two_instances": sc_two_instances, "reinstantiate": sc_reinstantiate,
             "get_set_state": sc_get_set_state, "serialize_write": sc_serialize_write,
             "serialize_read": sc_serialize_read, "garbage_state": sc_garbage_state,
             "illegal": illegal_call}
