"""The Python side of the project's FMUs, on top of pythonfmu: registration, containment, state.

Who checks what (docs/fmi-import.md, "One FMI guard"): the FMU's C shim (``fmu_common/shim/``,
Linux) is the one authority on the FMI rules: the call sequence (its table of the calls allowed
per state), ``doStep``'s time and step checks, value references, causality/variability of a
set, finite values, parameter ranges, and the FMU state container. This layer has no copy of
those rules. It keeps what only Python can do:

* **variable registration** from one declaration per variable (:class:`VarSpec`), with its type
  conversion and, for String parameters, the allowed values (a model rule the shim's table,
  generated from the modelDescription, cannot carry);
* **containment**: every adapter hook and every get/set runs inside a guard; an exception or a
  refused value becomes a logged error (which the shim turns into fmi2Error for that call) and
  the next ``doStep`` answers fmi2Discard (pythonfmu's only non-fatal failure status reachable
  from Python; it is what an importer sees where the shim does not exist, pythonfmu's win64
  binary). pythonfmu would answer fmi2Fatal instead. Errors are also written to ``stderr``,
  because pythonfmu drops every log message while ``loggingOn`` is false;
* **the core-state hook**: the FMU state holds the registered variables and the core's full
  state (:meth:`HardenedSlave.core_state`), not only pythonfmu's variables;
* **reload safety**: each instance reads its resources from its own ``fmuResourceLocation``
  (:func:`bind_packages`).

This module is vendored into each FMU under the FMU's own package name by ``build_fmus.py``
(``scv_plant_fmi``, ``scv_qmm_fmi``) so two FMUs in one process never share it. It imports
nothing but the standard library and pythonfmu, and is importable and testable in-process
(tests/unit/fmi/).
"""
from __future__ import annotations

import base64
import itertools
import json
import operator
import os
import sys
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

STATE_FORMAT = "scv-fmu-state/2"
"""Version tag of this layer's part of the FMU state; a state with another tag is refused.
(Version 2: no call-sequence phase of its own; the shim's container records that.)"""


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
        Physical range, written to the modelDescription (the shim checks parameters against it).
    choices : tuple of str
        Allowed values of a String parameter (empty: any), checked on set by this layer.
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
    choices: tuple = field(default=())


def _in_fmu_resources(folder: str) -> bool:
    """``folder`` is a package folder of an extracted pythonfmu FMU's resources."""
    return os.path.isfile(os.path.join(os.path.dirname(folder), "slavemodule.txt"))


def bind_packages(resources: Optional[Path]) -> list[str]:
    """Let the packages of this FMU already in ``sys.modules`` import from ``resources`` too.

    pythonfmu FMUs share the host's module cache: a package imported by an earlier instance
    keeps the ``__path__`` of that instance's extraction folder, which the host may have
    deleted since (``fmpy.simulate_fmu`` does). A submodule imported lazily later (a mode's
    own module) would then not be found. Every package folder shipped in ``resources`` is put
    first on its package's ``__path__`` (folders that no longer exist are dropped, those of
    other live instances kept), so imports resolve in a folder that exists. Only packages
    imported from an FMU's resources (a folder beside a ``slavemodule.txt``, or one deleted
    since) are touched; a package the host installed itself (e.g. pythonfmu in its
    site-packages) is left alone. Returns the names of the packages rebound.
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
        if any(os.path.isdir(p) and not _in_fmu_resources(p) for p in list(path)):
            continue   # (also) the host's own installation: not ours to move
        kept = [p for p in list(path) if p != here and os.path.isdir(p)]
        module.__path__ = [here] + kept
        bound.append(entry.name)
    return bound


_KINDS = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_PY_TYPES = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


def _fast_get(kind: str) -> Callable:
    """``get_<kind>`` of :class:`HardenedSlave`: the cached fast path, else ``_get``."""
    convert = _PY_TYPES[kind]

    def get(self: "HardenedSlave", vrs: list) -> list:
        key = tuple(vrs)
        read = self._readers[kind].get(key) or self._reader(kind, key)
        if read is not None:
            getter, single = read
            try:
                return [convert(getter(self))] if single else list(map(convert, getter(self)))
            except Exception:  # noqa: BLE001 - _get reports it
                pass
        return self._get(kind, vrs)

    get.__name__ = get.__qualname__ = f"get_{kind.lower()}"
    return get


def _fast_set(kind: str) -> Callable:
    """``set_<kind>`` of :class:`HardenedSlave`: the cached fast path, else ``_set``."""
    convert = _PY_TYPES[kind]

    def set_(self: "HardenedSlave", vrs: list, values: list) -> None:
        key = tuple(vrs)
        names = self._writers[kind].get(key) or self._writer(kind, key)
        if names is not None:
            try:
                converted = list(map(convert, values))
            except Exception:  # noqa: BLE001 - _set reports it
                pass
            else:
                for name, value in zip(names, converted):
                    setattr(self, name, value)
                return
        self._set(kind, vrs, values)

    set_.__name__ = set_.__qualname__ = f"set_{kind.lower()}"
    return set_


class HardenedSlave(Fmi2Slave):
    """Base class of the project's FMU adapters: variables declared once, failures contained.

    Subclasses declare ``VARIABLES`` (a tuple of :class:`VarSpec`) and implement
    :meth:`on_initialize`, :meth:`on_step`, :meth:`core_state` and :meth:`restore_core_state`.
    Variable values live as attributes named after the variables. The FMI call sequence and
    argument rules are the shim's; this class assumes the calls it gets are legal and only
    refuses to step a core that was never built (initialisation failed or never ran).
    """

    VARIABLES: tuple = ()

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.resource_dir: Optional[Path] = Path(self.resources) if self.resources else None
        """This instance's resources folder (from its ``fmuResourceLocation``), or None."""
        bind_packages(self.resource_dir)
        self._ready = False      # the core was built by a successful on_initialize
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
        # the get/set fast paths (_fast_get, _fast_set): per FMI type, the value-reference
        # lists seen before -> their attribute getter / their attribute names
        self._readers: dict[str, dict[tuple, tuple]] = {k: {} for k in _KINDS}
        self._writers: dict[str, dict[tuple, tuple]] = {k: {} for k in _KINDS}
        # pythonfmu's binary calls _get_log_queue() after every FMI call to forward the
        # messages; the list is never rebound, so a C-level callable returning it spares a
        # Python frame per call
        self._get_log_queue = itertools.repeat(self.log_queue).__next__

    @staticmethod
    def _initial(spec: VarSpec) -> Optional[Fmi2Initial]:
        if spec.causality in ("output", "local"):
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

    # ------------------------------------------------------------------ logging, containment
    def report(self, msg: str, status: Fmi2Status = Fmi2Status.ok) -> None:
        """Log ``msg`` through the FMU logger; errors also go to stderr (logging may be off)."""
        text = f"[{self.instance_name}] {msg}"
        self.log(text, status)
        if status >= Fmi2Status.error:
            print(f"{self.modelName} {status.name}: {text}", file=sys.stderr)

    def _fail(self, reason: str) -> None:
        """Log an error now (fmi2Error for this call behind the shim); discard the next step."""
        self.report(reason, Fmi2Status.error)
        self._pending.append(reason)

    def _guard(self, what: str, fn: Callable[[], Any], default: Any = None) -> Any:
        """Run ``fn``; an exception becomes a logged error, never fmi2Fatal."""
        try:
            return fn()
        except Exception as exc:  # noqa: BLE001 - the point is to contain anything
            self._contained(what, exc)
            return default

    def _contained(self, what: str, exc: Exception) -> None:
        """Log ``exc``, caught while doing ``what``, as this call's error (see ``_guard``)."""
        tb = traceback.format_exc(limit=3)
        self._fail(f"{what} failed: {type(exc).__name__}: {exc}\n{tb}")

    # ------------------------------------------------------------------ life cycle
    def exit_initialization_mode(self) -> None:
        self._ready = False
        problems = self._guard("initialisation", self.on_initialize, default=None)
        if problems is None:
            return
        if problems:
            for p in problems:
                self._fail(p)
            return
        self._ready = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._pending:
            reasons = "; ".join(self._pending)
            self._pending.clear()
            self.report(f"fmi2DoStep discarded: earlier error(s): {reasons}", Fmi2Status.discard)
            return False
        if not self._ready:
            self.report("fmi2DoStep discarded: the model was not initialised successfully "
                        "(fmi2ExitInitializationMode reported why)", Fmi2Status.error)
            return False
        try:                  # _guard inline: no closure and one frame less per step
            reason = self.on_step(current_time, step_size)
        except Exception as exc:  # noqa: BLE001 - the point is to contain anything
            self._contained("doStep", exc)
            reason = "error"
        if reason is not None:
            self._pending.clear()
            if reason != "error":
                self.report(f"fmi2DoStep at t={current_time}: {reason}", Fmi2Status.error)
            return False
        return True

    # ------------------------------------------------------------------ get / set
    def _typed(self, vr: int, kind: str) -> VarSpec:
        spec = self._by_vr.get(vr)
        if spec is None:
            raise KeyError(f"unknown value reference {vr}")
        if spec.kind != kind:
            raise TypeError(f"'{spec.name}' is a {spec.kind}, not a {kind}")
        return spec

    def _set(self, kind: str, vrs: list, values: list) -> None:
        def assign() -> None:
            specs = [self._typed(vr, kind) for vr in vrs]
            for spec, value in zip(specs, values):
                if spec.choices and value not in spec.choices:
                    raise ValueError(f"'{spec.name}' = {value!r} is not one of "
                                     f"{', '.join(spec.choices)}; no value of this call was set")
            for spec, value in zip(specs, values):
                setattr(self, spec.name, _PY_TYPES[kind](value))

        self._guard(f"fmi2Set{kind}", assign)

    def _get(self, kind: str, vrs: list) -> list:
        def read() -> list:
            return [_PY_TYPES[kind](getattr(self, self._typed(vr, kind).name)) for vr in vrs]

        return self._guard(f"fmi2Get{kind}", read, default=[_PY_TYPES[kind]() for _ in vrs])

    # The fast paths. pythonfmu passes a new list per FMI call, but an importer passes the
    # same value references at every step: each distinct list is checked once (every value
    # reference known and of this type; no String choices to check) and cached as an
    # attribute getter / the attribute names. A list that fails that check, or any exception,
    # goes to _get/_set, which redo the call with their checks, messages and defaults: the
    # fast path has changed nothing by then (getattr and the conversions have no effect, a
    # set assigns only after every value converted).
    _CACHED_LISTS = 256
    """Distinct value-reference lists kept per type and direction (then the cache restarts)."""

    def _reader(self, kind: str, key: tuple) -> Optional[tuple[Callable[[Any], Any], bool]]:
        """``(getter, single)``: ``getter(self)`` is the value (``single``) or the tuple of
        values of the value references ``key``; None when one is unknown or of another type."""
        specs = [self._by_vr.get(vr) for vr in key]
        if any(spec is None or spec.kind != kind for spec in specs):
            return None
        names = [spec.name for spec in specs]
        read = (operator.attrgetter(*names), len(names) == 1) if names else \
            ((lambda obj: ()), False)
        return self._remember(self._readers[kind], key, read)

    def _writer(self, kind: str, key: tuple) -> Optional[tuple]:
        """The attribute names of the value references ``key``; None when one is unknown, of
        another type, or has choices to check."""
        specs = [self._by_vr.get(vr) for vr in key]
        if any(spec is None or spec.kind != kind or spec.choices for spec in specs):
            return None
        return self._remember(self._writers[kind], key, tuple(spec.name for spec in specs))

    def _remember(self, cache: dict, key: tuple, value: Any) -> Any:
        """``cache[key] = value``, the cache restarted at :data:`_CACHED_LISTS` lists."""
        if len(cache) >= self._CACHED_LISTS:
            cache.clear()
        cache[key] = value
        return value

    get_real = _fast_get("Real")
    get_integer = _fast_get("Integer")
    get_boolean = _fast_get("Boolean")
    get_string = _fast_get("String")
    set_real = _fast_set("Real")
    set_integer = _fast_set("Integer")
    set_boolean = _fast_set("Boolean")

    def set_string(self, vrs, values):
        self._set("String", vrs, values)     # the choices are checked there

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self) -> dict:
        core = b""
        if self._ready:
            core = self._guard("fmi2GetFMUstate", self.core_state, default=b"") or b""
        return {
            "format": STATE_FORMAT,
            "model": self.modelName,
            "ready": self._ready,
            "vars": {s.name: getattr(self, s.name) for s in self.VARIABLES},
            "core": base64.b64encode(core).decode("ascii"),
        }

    def _set_fmu_state(self, state: dict) -> None:
        def restore() -> None:
            if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
                raise ValueError("not an FMU state of this FMU (unknown format)")
            if state.get("model") != self.modelName:
                raise ValueError(f"FMU state of '{state.get('model')}' given to {self.modelName}")
            values = state["vars"]
            typed = {spec.name: _PY_TYPES[spec.kind](values[spec.name]) for spec in self.VARIABLES}
            ready = bool(state["ready"])
            core = base64.b64decode(state["core"])
            for name, value in typed.items():
                setattr(self, name, value)
            if ready:
                self.restore_core_state(core)
            self._ready = ready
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
