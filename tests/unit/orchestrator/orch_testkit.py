"""Test helpers for the orchestrator unit tests: a mock slave and handmade modelDescriptions.

Imported by the test modules of this folder (pytest's rootdir-relative ``prepend`` import
puts this folder on sys.path); it is not a test module itself.
"""

from __future__ import annotations

import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from fmpy.model_description import (CoSimulation, DefaultExperiment, ModelDescription,
                                    ModelVariable)

from orchestrator.errors import FmuCallError
from orchestrator.plan import VarRef
from orchestrator.slave import Slave, StepStatus

StepFn = Callable[["MockSlave", float, float], StepStatus | None]


class MockSlave(Slave):
    """Plain-Python slave: values by value reference, a step function, a shared call log.

    Parameters
    ----------
    name : str
    values : dict of int to value
        Initial values by value reference (types are not enforced).
    step : callable(slave, t, h) -> StepStatus or None
        The model; returning None means OK.
    log : list
        Shared call log: tuples ``(name, call, *args)``.
    fail : dict of str to int, optional
        FMI function -> status to raise as FmuCallError (e.g. ``{"fmi2DoStep": 3}``),
        together with ``fail_at`` (time from which doStep fails).
    """

    def __init__(self, name: str, values: dict[int, Any], step: StepFn | None = None,
                 log: list[tuple[Any, ...]] | None = None, fail: dict[str, int] | None = None,
                 fail_at: float = 0.0) -> None:
        self.name = name
        self.values = dict(values)
        self._step = step
        self.log = log if log is not None else []
        self.fail = fail or {}
        self.fail_at = fail_at

    def _maybe_fail(self, function: str, time: float | None = None) -> None:
        if function in self.fail and (time is None or time >= self.fail_at - 1e-12):
            raise FmuCallError(self.name, function, self.fail[function], time)

    def setup_experiment(self, start_time: float, stop_time: float | None) -> None:
        self.log.append((self.name, "setup", start_time, stop_time))

    def enter_initialization_mode(self) -> None:
        self.log.append((self.name, "enter"))
        self._maybe_fail("fmi2EnterInitializationMode")

    def exit_initialization_mode(self) -> None:
        self.log.append((self.name, "exit"))
        self._maybe_fail("fmi2ExitInitializationMode")

    def get(self, var_type: str, vrs: Sequence[int]) -> list[Any]:
        return [self.values[v] for v in vrs]

    def set(self, var_type: str, vrs: Sequence[int], values: Sequence[Any]) -> None:
        self.log.append((self.name, "set", tuple(vrs), tuple(values)))
        self.values.update(zip(vrs, values))

    def do_step(self, time: float, step: float) -> StepStatus:
        self.log.append((self.name, "step", time, step))
        self._maybe_fail("fmi2DoStep", time)
        if self._step is None:
            return StepStatus.OK
        return self._step(self, time, step) or StepStatus.OK

    def terminate(self) -> None:
        self.log.append((self.name, "terminate"))

    def free(self) -> None:
        self.log.append((self.name, "free"))


# ---- a controller/plant pair with known discrete dynamics --------------------------------
# plant:      vr 0 = u (input), vr 1 = y (output);   y <- y + h * u          (Euler integrator)
# controller: vr 0 = y (input), vr 1 = r (input), vr 2 = u (output);  u <- r - y  (at its step)
PLANT_U, PLANT_Y = VarRef("plant", "u", 0, "Real"), VarRef("plant", "y", 1, "Real")
CTRL_Y, CTRL_R = VarRef("controller", "y", 0, "Real"), VarRef("controller", "r", 1, "Real")
CTRL_U = VarRef("controller", "u", 2, "Real")


def integrator(slave: MockSlave, t: float, h: float) -> None:
    slave.values[1] += h * slave.values[0]


def p_control(slave: MockSlave, t: float, h: float) -> None:
    slave.values[2] = slave.values[1] - slave.values[0]


def loop_pair(log: list[tuple[Any, ...]] | None = None, y0: float = 0.0,
              r0: float = 1.0) -> dict[str, MockSlave]:
    """A controller and a plant mock sharing one call log."""
    log = [] if log is None else log
    return {"controller": MockSlave("controller", {0: 0.0, 1: r0, 2: 0.0}, p_control, log),
            "plant": MockSlave("plant", {0: 0.0, 1: y0}, integrator, log)}


# ---- handmade modelDescriptions -------------------------------------------------------------
def var(name: str, vr: int, causality: str, type_: str = "Real", variability: str | None = None,
        start: str | None = None, initial: str | None = None) -> ModelVariable:
    """A ModelVariable with FMI 2.0 defaults filled in (variability, initial)."""
    if variability is None:
        variability = {"parameter": "fixed"}.get(causality, "continuous" if type_ == "Real"
                                                 else "discrete")
    if initial is None and causality in ("parameter", "input"):
        initial = "exact" if causality == "parameter" else None
    if start is None and causality in ("parameter", "input"):
        start = {"Real": "0", "Integer": "0", "Boolean": "false", "String": ""}[type_]
    return ModelVariable(name=name, valueReference=vr, type=type_, causality=causality,
                         variability=variability, initial=initial, start=start)


def model(name: str, variables: list[ModelVariable], step: str | None = None) -> ModelDescription:
    """A Co-Simulation ModelDescription."""
    md = ModelDescription(fmiVersion="2.0", modelName=name)
    md.guid = "{guid-" + name + "}"
    md.coSimulation = CoSimulation(modelIdentifier=name)
    md.modelVariables = variables
    if step is not None:
        md.defaultExperiment = DefaultExperiment(stepSize=step)
    return md


def plant_md(step: str | None = "0.008") -> ModelDescription:
    """The SupercavPlant interface of interfaces.md."""
    names = ["z", "w", "theta", "q", "F_p", "pi1", "pi3", "h_imm", "alpha", "Rc"]
    v = [var("delta_f", 0, "input"), var("delta_c", 1, "input")]
    v += [var(n, 2 + i, "output") for i, n in enumerate(names)]
    v.append(var("contact", 20, "output", "Integer"))
    pars = ["k_Rc", "V", "L", "R", "Rn", "m", "n", "sigma", "Cx0", "g", "z0", "w0", "theta0", "q0"]
    v += [var(n, 30 + i, "parameter", start="1") for i, n in enumerate(pars)]
    return model("SupercavPlant", v, step)


def controller_md(step: str | None = "0.008") -> ModelDescription:
    """The QMMController interface of interfaces.md."""
    v = [var(n, i, "input") for i, n in enumerate(["z", "w", "theta", "q", "z_ref"])]
    v += [var(n, 10 + i, "output") for i, n in enumerate(["delta_f", "delta_c", "gamma",
                                                           "solve_time", "z_ref_applied"])]
    v.append(var("status", 20, "output", "Integer"))
    v += [var(n, 30 + i, "parameter", start="1") for i, n in enumerate(["Ts", "u_max", "q1_z"])]
    v += [var("polytope", 40, "parameter", "String", start="hull"),
          var("reference", 41, "parameter", "String", start="quintic"),
          var("mode", 42, "parameter", "String", start="realtime_augmented"),
          var("command_latency", 43, "parameter", "String", start="auto")]
    return model("QMMController", v, step)


def fake_fmu(path: Path, md_xml: str) -> Path:
    """A zip holding only a modelDescription.xml: enough for read_model_description."""
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", md_xml)
    return path


TINY_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Tiny" guid="{abc}">
  <CoSimulation modelIdentifier="Tiny"/>
  <DefaultExperiment stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="tunable">
      <Real start="1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="2"/></Outputs></ModelStructure>
</fmiModelDescription>
"""
