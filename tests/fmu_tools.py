"""A thin driver over fmpy's FMU2Slave for tests that run in a fresh subprocess.

Never import this in pytest's own process together with an FMU: pythonfmu FMUs live in the host
interpreter. Test code passes a script to :func:`support.run_json`, which imports this module.
"""
from __future__ import annotations

import json
import sys

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave


class Driver:
    """One FMU instance with names instead of value references."""

    def __init__(self, fmu: str, name: str = "inst", logging: bool = True, unzip: str | None = None):
        self.md = read_model_description(fmu)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.unzip = unzip or extract(fmu)
        self.messages: list = []
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip,
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=name)
        self.slave.instantiate(loggingOn=logging, callbacks=None)

    def _vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def set(self, **values) -> None:
        for name, value in values.items():
            kind = self.vars[name].type
            vr = [self._vr(name)]
            if kind == "Real":
                self.slave.setReal(vr, [float(value)])
            elif kind == "Integer":
                self.slave.setInteger(vr, [int(value)])
            elif kind == "Boolean":
                self.slave.setBoolean(vr, [bool(value)])
            else:
                self.slave.setString(vr, [str(value)])

    def get(self, *names: str) -> list:
        out = []
        for name in names:
            kind = self.vars[name].type
            vr = [self._vr(name)]
            getter = {"Real": self.slave.getReal, "Integer": self.slave.getInteger,
                      "Boolean": self.slave.getBoolean, "String": self.slave.getString}[kind]
            out.append(getter(vr)[0])
        return out

    def init(self, t0: float = 0.0, **params) -> None:
        self.slave.setupExperiment(startTime=t0)
        self.slave.enterInitializationMode()
        self.set(**params)
        self.slave.exitInitializationMode()

    def step(self, t: float, h: float) -> int:
        """doStep; return the FMI status (0 ok, 2 discard, ...)."""
        return self.call("fmi2DoStep", self.slave.component, t, h, 1)

    def call(self, fname: str, *args) -> int:
        """Call a low-level FMI function; return its status instead of raising."""
        try:
            return getattr(self.slave, fname)(*args)
        except FMICallException as exc:
            return exc.status

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


def emit(obj) -> None:
    """Print ``obj`` as the last line of JSON for :func:`support.run_json`."""
    sys.stdout.flush()
    print(json.dumps(obj))
