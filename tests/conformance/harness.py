"""Raw FMI 2.0 Co-Simulation calls for the conformance probes; works on any CS FMU.

Runs only inside a fresh interpreter started by a test (pythonfmu FMUs live in the host
interpreter): never import it in pytest's own process together with an FMU. Every call returns
its FMI status (0 ok, 1 warning, 2 discard, 3 error, 4 fatal) instead of raising, and every
logger message is recorded, so a probe can check both what the FMU answers and what it says.
"""
from __future__ import annotations

import json
import math
import sys
from ctypes import byref

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
from fmpy.logging import addLoggerProxy
from model import FmuFile, experiment

# Outputs that measure wall-clock time and may differ between two identical runs.
NONDETERMINISTIC = ("solve_time",)

MESSAGES: list = []
"""Every logger message of the process: [status, category, message, instance name]."""
_CALLBACKS: list = []


def _log(env, name, status, category, message) -> None:
    MESSAGES.append([int(status), (category or b"").decode(), (message or b"").decode(),
                     (name or b"").decode()])


def _callbacks() -> fmi2CallbackFunctions:
    """One callbacks struct for the process: fmpy's native logger proxy (which formats the
    printf-style message) keeps a single Python target, so every instance shares it."""
    if not _CALLBACKS:
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(_log)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(callbacks))
        _CALLBACKS.append(callbacks)
    return _CALLBACKS[0]


class Probe:
    """One instance of an FMU, with its variables classified and all messages recorded."""

    def __init__(self, fmu: str, name: str = "probe", logging: bool = False, unzip: str | None = None):
        self.md = read_model_description(fmu)
        self.unzip = unzip or extract(fmu)
        self.name = name
        self.callbacks = _callbacks()
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip,
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=name)
        self.slave.instantiate(loggingOn=logging, callbacks=self.callbacks)
        chosen = experiment(FmuFile(fmu))  # absent startTime / stepSize: the standard's reading
        self.t0, self.h = chosen["start"], chosen["step"]
        self.t = self.t0
        self.vars = list(self.md.modelVariables)

    @property
    def messages(self) -> list:
        """[status, category, message] logged by this instance (by instance name)."""
        return [m[:3] for m in MESSAGES if m[3] == self.name]

    # ---------------------------------------------------------------- variables
    def of(self, causality: str, types=("Real",), variability=None) -> list:
        return [v for v in self.vars if v.causality == causality and v.type in types
                and (variability is None or v.variability == variability)]

    def outputs(self) -> list:
        return [v for v in self.of("output", ("Real", "Integer", "Boolean"))
                if v.name not in NONDETERMINISTIC]

    # ---------------------------------------------------------------- calls
    def call(self, function, *args) -> int:
        """Call an fmpy FMU2Slave method; return the FMI status instead of raising."""
        try:
            result = function(*args)
        except FMICallException as exc:
            return int(exc.status)
        return int(result) if isinstance(result, int) else 0

    def set(self, var, value) -> int:
        setter = {"Real": self.slave.setReal, "Integer": self.slave.setInteger,
                  "Boolean": self.slave.setBoolean, "String": self.slave.setString}[var.type]
        return self.call(setter, [var.valueReference], [value])

    def get(self, variables) -> list:
        out = []
        for var in variables:
            getter = {"Real": self.slave.getReal, "Integer": self.slave.getInteger,
                      "Boolean": self.slave.getBoolean}[var.type]
            out.append(getter([var.valueReference])[0])
        return out

    def init(self) -> list:
        s = self.slave
        self.t = self.t0
        return [self.call(s.setupExperiment, None, self.t0), self.call(s.enterInitializationMode),
                self.call(s.exitInitializationMode)]

    def get_status(self, variables) -> tuple:
        """(status, values) of one fmi2Get* per variable; values None where refused."""
        worst, out = 0, []
        for var in variables:
            getter = {"Real": self.slave.getReal, "Integer": self.slave.getInteger,
                      "Boolean": self.slave.getBoolean}[var.type]
            try:
                out.append(getter([var.valueReference])[0])
            except FMICallException as exc:
                worst, out = max(worst, int(exc.status)), out + [None]
        return worst, out

    def excite(self, k: int) -> list:
        """Set every Real input to start + 0.01 sin(0.7 k + i), kept within min/max."""
        statuses = []
        for i, var in enumerate(self.of("input")):
            value = float(var.start or 0.0) + 0.01 * math.sin(0.7 * k + i)
            if var.min is not None:
                value = max(value, float(var.min))
            if var.max is not None:
                value = min(value, float(var.max))
            statuses.append(self.set(var, value))
        return statuses

    def step(self, h: float | None = None, t: float | None = None) -> int:
        """doStep(t, h), by default from the current point with the default step.

        The next point is kept on the grid t0 + k h (never a running sum of steps)."""
        h = self.h if h is None else h
        t = self.t if t is None else t
        status = self.call(self.slave.doStep, t, h)
        if status <= 1:
            k = round((t + h - self.t0) / self.h)
            on_grid = math.isclose(self.t0 + k * self.h, t + h, rel_tol=1e-12, abs_tol=1e-15)
            self.t = self.t0 + k * self.h if on_grid else t + h
        return status

    def run(self, k0: int, n: int) -> list:
        """Excite, step and record the outputs for steps k0 .. k0 + n - 1."""
        rows = []
        for k in range(k0, k0 + n):
            self.excite(k)
            assert self.step() <= 1, f"doStep at step {k} failed: {self.messages[-3:]}"
            rows.append(self.get(self.outputs()))
        return rows

    def errors(self) -> list:
        return [m for m in self.messages if m[0] >= 2]

    def close(self) -> None:
        self.call(self.slave.terminate)
        self.slave.freeInstance()


def emit(obj) -> None:
    """Print ``obj`` as the last line of JSON (read by support.run_json)."""
    sys.stdout.flush()
    print(json.dumps(obj))


# ------------------------------------------------------------------ illegal-call probes

def _gap(p: Probe) -> int:
    p.step()
    return p.step(t=p.t + 3 * p.h)


def _set_output(p: Probe) -> int:
    var = (p.of("output") or p.of("output", ("Integer", "Boolean")))[0]
    return p.set(var, 1.0 if var.type == "Real" else 1)


def _set_fixed(p: Probe) -> int:
    var = p.of("parameter", ("Real", "Integer", "Boolean", "String"), "fixed")[0]
    default = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}[var.type]
    start = var.start if var.start is not None else default
    value = {"Real": float, "Integer": int, "Boolean": lambda v: str(v).lower() == "true",
             "String": str}[var.type](start)
    return p.set(var, value)


def _bad_vr(p: Probe) -> int:
    unused = max(v.valueReference for v in p.vars) + 1000
    return p.call(p.slave.setReal, [unused], [0.0])


ILLEGAL = {
    "doStep before initialisation": (False, lambda p: p.step()),
    "h = 0": (True, lambda p: p.step(h=0.0)),
    "h < 0": (True, lambda p: p.step(h=-p.h)),
    "time gap": (True, _gap),
    "set output": (True, _set_output),
    "set fixed parameter after init": (True, _set_fixed),
    "bad value reference": (True, _bad_vr),
    "NaN input": (True, lambda p: p.set(p.of("input")[0], float("nan"))),
}
"""name -> (initialise first, call): each call is illegal and must be refused."""

NEEDS = {"set output": lambda p: bool(p.of("output", ("Real", "Integer", "Boolean"))),  # and what is missing:
         "set fixed parameter after init": lambda p: bool(p.of("parameter", ("Real", "Integer", "Boolean", "String"), "fixed")),
         "NaN input": lambda p: bool(p.of("input"))}


NEEDED = {"set output": "Real/Integer/Boolean output",
          "set fixed parameter after init": "fixed parameter", "NaN input": "Real input"}


def illegal_call(fmu: str, name: str) -> dict:
    """Run one probe: the refused call's status, the messages, then reset and recover."""
    p = Probe(fmu, "probe", logging=False)
    if name in NEEDS and not NEEDS[name](p):
        return {"skip": f"the FMU has no {NEEDED[name]} for '{name}'"}
    initialise, probe = ILLEGAL[name]
    if initialise:
        assert p.init() == [0, 0, 0], p.messages
    status = probe(p)
    logged = p.errors()
    if status >= 4:  # after fmi2Fatal no call is allowed (2.1.3): no recovery, no free
        return {"status": status, "logged": logged, "recovery": []}
    recovery = [p.call(p.slave.reset)] + p.init() + [p.step()]
    p.close()
    return {"status": status, "logged": logged, "recovery": recovery}
