"""A hardened FMI 2.0 Co-Simulation slave on top of pythonfmu.

pythonfmu maps FMI calls onto a Python object but enforces no call sequence, no argument rule,
and turns every Python exception into fmi2Fatal (which, per the standard, leaves every instance
in the process unusable). :class:`HardenedSlave` closes what can be closed from Python:

* an explicit FMI 2.0 CS state machine (instantiated -> initialisation -> stepping ->
  terminated, plus an error state);
* argument checks on ``doStep`` (``h > 0``, ``currentCommunicationPoint`` equal to the expected
  next point) and on every ``set``/``get`` (value reference exists, causality and variability
  allow the call in the current state, values finite where the variable requires it);
* recoverable failures never raise: they are logged with the variable or call named, and the
  next ``doStep`` answers fmi2Discard (pythonfmu's only non-fatal failure status reachable from
  Python); every hook an adapter provides runs inside a guard that turns an exception into a
  logged error and a discarded step;
* messages of status error are also written to ``stderr``, because pythonfmu drops every log
  message while ``loggingOn`` is false;
* FMU state (get/set/serialise) that includes the core's full state, not only registered
  variables.

This module is vendored into each FMU under the FMU's own package name by ``build_fmus.py``
(``scv_plant_fmi``, ``scv_qmm_fmi``) so two FMUs in one process never share it. It imports
nothing but the standard library and pythonfmu.
"""
from __future__ import annotations

import base64
import enum
import json
import math
import os
import sys
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

STATE_FORMAT = "scv-fmu-state/1"
"""Version tag of the serialised FMU state; a state with another tag is refused."""


class Phase(enum.Enum):
    """Where an instance is in the FMI 2.0 Co-Simulation life cycle."""

    INSTANTIATED = "instantiated"
    INITIALIZATION = "initialization mode"
    STEPPING = "step complete"
    ERROR = "error"
    TERMINATED = "terminated"


@dataclass(frozen=True)
class VarSpec:
    """Declaration of one FMI variable of an adapter.

    Attributes
    ----------
    name : str
        FMI name (also the attribute of the adapter holding the value).
    kind : str
        "Real", "Integer", "Boolean" or "String".
    causality : str
        "parameter", "input", "output" or "local".
    variability : str
        "fixed", "tunable", "continuous", "discrete" (FMI 2.0 names).
    start : Any
        Start value (also the value before initialisation).
    unit : str or None
        SI unit for the modelDescription (Real only).
    description : str
        Human-readable meaning.
    min, max, nominal : float or None
        Physical range, written to the modelDescription and checked on set for parameters.
    finite : bool
        Refuse non-finite values on set (Real only).
    choices : tuple of str
        Allowed values of a String parameter (empty: any).
    """

    name: str
    kind: str
    causality: str
    variability: str
    start: Any
    unit: Optional[str] = None
    description: str = ""
    min: Optional[float] = None
    max: Optional[float] = None
    nominal: Optional[float] = None
    finite: bool = True
    choices: tuple = field(default=())


def bind_packages(resources: Optional[Path]) -> list[str]:
    """Let the packages of this FMU already in ``sys.modules`` import from ``resources`` too.

    pythonfmu FMUs share the host's module cache: a package imported by an earlier instance
    keeps the ``__path__`` of that instance's extraction folder, which the host may have
    deleted since (``fmpy.simulate_fmu`` does). A submodule imported lazily later (a mode's
    own module) would then not be found. Every package folder shipped in ``resources`` is put
    first on its package's ``__path__`` (folders that no longer exist are dropped, those of
    other live instances kept), so imports resolve in a folder that exists. Returns the names of
    the packages rebound.
    """
    if resources is None or not resources.is_dir():
        return []
    bound = []
    for entry in sorted(resources.iterdir()):
        module = sys.modules.get(entry.name)
        path = getattr(module, "__path__", None)
        if path is None or not (entry / "__init__.py").is_file():
            continue
        here = str(entry)
        kept = [p for p in list(path) if p != here and os.path.isdir(p)]
        module.__path__ = [here] + kept
        bound.append(entry.name)
    return bound


_KINDS = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_PY_TYPES = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


class HardenedSlave(Fmi2Slave):
    """Base class of the project's FMU adapters: FMI rules enforced, failures recoverable.

    Subclasses declare ``VARIABLES`` (a tuple of :class:`VarSpec`) and implement
    :meth:`on_initialize`, :meth:`on_step`, :meth:`core_state` and :meth:`restore_core_state`.
    Variable values live as attributes named after the variables.
    """

    VARIABLES: tuple = ()
    TIME_TOLERANCE = 1e-9
    """Relative tolerance when comparing ``currentCommunicationPoint`` with the expected time."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.resource_dir: Optional[Path] = Path(self.resources) if self.resources else None
        """This instance's resources folder (from its ``fmuResourceLocation``), or None."""
        bind_packages(self.resource_dir)
        self._phase = Phase.INSTANTIATED
        self._time = 0.0
        self._step_index = 0
        self._pending: list[str] = []
        self._by_vr: dict[int, VarSpec] = {}
        for spec in self.VARIABLES:
            setattr(self, spec.name, spec.start)
            var = _KINDS[spec.kind](
                spec.name,
                causality=Fmi2Causality[spec.causality],
                variability=Fmi2Variability[spec.variability],
                description=spec.description or None,
                initial=self._initial(spec),
                getter=(lambda n=spec.name: getattr(self, n)),
                setter=(lambda v, n=spec.name: setattr(self, n, v)),
            )
            if spec.causality in ("parameter", "input"):
                var.start = spec.start
            self.register_variable(var)
            self._by_vr[var.value_reference] = spec

    @staticmethod
    def _initial(spec: VarSpec) -> Optional[Fmi2Initial]:
        if spec.causality == "output":
            return Fmi2Initial.calculated
        if spec.causality == "local":
            return Fmi2Initial.calculated
        return None

    # ------------------------------------------------------------------ hooks for adapters
    def on_initialize(self) -> list[str]:
        """Build the core from the parameters; return problems (empty when all is well)."""
        return []

    def on_step(self, t: float, h: float) -> Optional[str]:
        """Advance the core over [t, t+h); return None on success or a reason to discard."""
        return None

    def core_state(self) -> bytes:
        """Opaque bytes of the core's full state (everything a replay needs)."""
        return b""

    def restore_core_state(self, data: bytes) -> None:
        """Restore :meth:`core_state` bytes; raise ValueError on garbage."""

    # ------------------------------------------------------------------ logging
    def report(self, msg: str, status: Fmi2Status = Fmi2Status.ok) -> None:
        """Log ``msg`` through the FMU logger; errors also go to stderr (logging may be off)."""
        text = f"[{self.instance_name}] {msg}"
        self.log(text, status)
        if status >= Fmi2Status.error:
            print(f"{self.modelName} {status.name}: {text}", file=sys.stderr)

    def _guard(self, what: str, fn: Callable[[], Any], default: Any = None) -> Any:
        """Run an adapter hook; an exception becomes a logged error, never fmi2Fatal."""
        try:
            return fn()
        except Exception as exc:  # noqa: BLE001 - the point is to contain anything
            tb = traceback.format_exc(limit=3)
            self._fail(f"{what} failed: {type(exc).__name__}: {exc}\n{tb}")
            return default

    def _fail(self, reason: str) -> None:
        self.report(reason, Fmi2Status.error)
        self._pending.append(reason)

    # ------------------------------------------------------------------ life cycle
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        if self._phase is not Phase.INSTANTIATED:
            self._fail(f"fmi2SetupExperiment is illegal in state '{self._phase.value}'")
            return
        if not math.isfinite(start_time):
            self._fail(f"fmi2SetupExperiment: startTime {start_time} is not finite")
            return
        self._time = float(start_time)

    def enter_initialization_mode(self) -> None:
        if self._phase is not Phase.INSTANTIATED:
            self._fail(f"fmi2EnterInitializationMode is illegal in state '{self._phase.value}'")
            return
        self._phase = Phase.INITIALIZATION

    def exit_initialization_mode(self) -> None:
        if self._phase is not Phase.INITIALIZATION:
            self._fail(f"fmi2ExitInitializationMode is illegal in state '{self._phase.value}'")
            return
        problems = self._guard("initialisation", self.on_initialize, default=None)
        if problems is None:
            self._phase = Phase.ERROR
            return
        if problems:
            for p in problems:
                self.report(p, Fmi2Status.error)
            self._pending.extend(problems)
            self._phase = Phase.ERROR
            return
        self._phase = Phase.STEPPING
        self._step_index = 0

    def terminate(self) -> None:
        self._phase = Phase.TERMINATED

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._pending:
            reasons = "; ".join(self._pending)
            self._pending.clear()
            self.report(f"fmi2DoStep discarded: earlier error(s): {reasons}", Fmi2Status.discard)
            return False
        if self._phase is not Phase.STEPPING:
            self.report(f"fmi2DoStep is illegal in state '{self._phase.value}'", Fmi2Status.error)
            return False
        if not (math.isfinite(step_size) and step_size > 0.0):
            self.report(f"fmi2DoStep: communicationStepSize must be > 0, got {step_size}",
                        Fmi2Status.error)
            return False
        tol = self.TIME_TOLERANCE * max(1.0, abs(self._time), abs(step_size) * 1e3)
        if not (math.isfinite(current_time) and abs(current_time - self._time) <= tol):
            self.report(f"fmi2DoStep: currentCommunicationPoint {current_time!r} differs from the "
                        f"expected {self._time!r} (no time gaps or rewinds without fmi2SetFMUstate)",
                        Fmi2Status.error)
            return False
        reason = self._guard("doStep", lambda: self.on_step(self._time, step_size), default="error")
        if reason is not None:
            self._pending.clear()
            if reason != "error":
                self.report(f"fmi2DoStep at t={current_time}: {reason}", Fmi2Status.error)
            return False
        self._time = current_time + step_size
        self._step_index += 1
        return True

    # ------------------------------------------------------------------ get / set
    def _spec(self, vr: int, call: str) -> Optional[VarSpec]:
        spec = self._by_vr.get(vr)
        if spec is None:
            self._fail(f"{call}: unknown value reference {vr}")
        return spec

    def _settable(self, spec: VarSpec) -> Optional[str]:
        phase = self._phase
        if spec.causality in ("output", "local") or spec.variability == "constant":
            return f"'{spec.name}' is an {spec.causality} and cannot be set"
        if phase in (Phase.TERMINATED, Phase.ERROR):
            return f"setting '{spec.name}' is illegal in state '{phase.value}'"
        if spec.causality == "parameter" and spec.variability == "fixed" and phase is Phase.STEPPING:
            return f"'{spec.name}' is a fixed parameter and cannot be set after initialisation"
        return None

    def _check_value(self, spec: VarSpec, value: Any) -> Optional[str]:
        if spec.kind == "Real":
            v = float(value)
            if spec.finite and not math.isfinite(v):
                return f"'{spec.name}' = {v} is not finite"
            if spec.causality == "parameter":
                if spec.min is not None and v < spec.min:
                    return f"'{spec.name}' = {v} is below its minimum {spec.min}"
                if spec.max is not None and v > spec.max:
                    return f"'{spec.name}' = {v} is above its maximum {spec.max}"
        elif spec.kind == "String" and spec.choices and value not in spec.choices:
            return f"'{spec.name}' = {value!r} is not one of {', '.join(spec.choices)}"
        return None

    def _set(self, kind: str, vrs: list, values: list) -> None:
        call = f"fmi2Set{kind}"
        for vr, value in zip(vrs, values):
            spec = self._spec(vr, call)
            if spec is None:
                continue
            if spec.kind != kind:
                self._fail(f"{call}: '{spec.name}' is a {spec.kind}, not a {kind}")
                continue
            problem = self._settable(spec) or self._check_value(spec, value)
            if problem:
                self._fail(f"{call}: {problem}; value refused")
                continue
            setattr(self, spec.name, _PY_TYPES[kind](value))

    def _get(self, kind: str, vrs: list) -> list:
        call = f"fmi2Get{kind}"
        out = []
        for vr in vrs:
            spec = self._spec(vr, call)
            if spec is None or spec.kind != kind:
                if spec is not None:
                    self._fail(f"{call}: '{spec.name}' is a {spec.kind}, not a {kind}")
                out.append(_PY_TYPES[kind]())
                continue
            out.append(_PY_TYPES[kind](getattr(self, spec.name)))
        return out

    def set_real(self, vrs, values):
        self._set("Real", vrs, values)

    def set_integer(self, vrs, values):
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    def set_string(self, vrs, values):
        self._set("String", vrs, values)

    def get_real(self, vrs):
        return self._get("Real", vrs)

    def get_integer(self, vrs):
        return self._get("Integer", vrs)

    def get_boolean(self, vrs):
        return self._get("Boolean", vrs)

    def get_string(self, vrs):
        return self._get("String", vrs)

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self) -> dict:
        core = b""
        if self._phase is Phase.STEPPING:
            core = self._guard("fmi2GetFMUstate", self.core_state, default=b"") or b""
        return {
            "format": STATE_FORMAT,
            "model": self.modelName,
            "phase": self._phase.name,
            "time": self._time,
            "step_index": self._step_index,
            "vars": {s.name: getattr(self, s.name) for s in self.VARIABLES},
            "core": base64.b64encode(core).decode("ascii"),
        }

    def _set_fmu_state(self, state: dict) -> None:
        def restore() -> None:
            if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
                raise ValueError("not an FMU state of this FMU (unknown format)")
            if state.get("model") != self.modelName:
                raise ValueError(f"FMU state of '{state.get('model')}' given to {self.modelName}")
            phase = Phase[state["phase"]]
            values = state["vars"]
            for spec in self.VARIABLES:
                setattr(self, spec.name, _PY_TYPES[spec.kind](values[spec.name]))
            core = base64.b64decode(state["core"])
            if phase is Phase.STEPPING:
                self.restore_core_state(core)
            self._time = float(state["time"])
            self._step_index = int(state["step_index"])
            self._phase = phase
            self._pending.clear()

        self._guard("fmi2SetFMUstate", restore)

    @staticmethod
    def _fmu_state_to_bytes(state: dict) -> bytes:
        return json.dumps(state, sort_keys=True).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict:
        try:
            state = json.loads(bytes(data).decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            return {"format": f"invalid: {exc}"}
        return state if isinstance(state, dict) else {"format": "invalid"}
