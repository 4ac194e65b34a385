"""An FMU's modelDescription read as FMI 2.0 says, optional attributes with the standard's defaults.

Read with lxml straight from the zip (never fmpy's reader, which raises on some of the defects
the checks must report), keeping every element's line so each finding can name it. Nothing here
loads a binary: this module is safe in pytest's own process.

Defaults applied (FMI 2.0, 2.2.7 and 4.3.1): ``causality`` local, ``variability`` continuous,
``initial`` from the causality/variability table, every CoSimulation capability flag false
(``canHandleVariableCommunicationStepSize`` too), ``DefaultExperiment`` attributes absent meaning
"the importer chooses" (the suite's choices are in :func:`experiment`).
"""
from __future__ import annotations

import zipfile
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from lxml import etree

TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")

LEGAL = {
    "constant": {"output", "local"},
    "fixed": {"parameter", "calculatedParameter", "local"},
    "tunable": {"parameter", "calculatedParameter", "local"},
    "discrete": {"input", "output", "local"},
    "continuous": {"input", "output", "local", "independent"},
}
"""FMI 2.0, 2.2.7: the causalities each variability may be combined with."""

INITIAL = {
    ("parameter", "fixed"): ("exact", {"exact"}),
    ("parameter", "tunable"): ("exact", {"exact"}),
    ("calculatedParameter", "fixed"): ("calculated", {"calculated", "approx"}),
    ("calculatedParameter", "tunable"): ("calculated", {"calculated", "approx"}),
    ("input", "discrete"): (None, set()),  # (D): no initial attribute, a start value
    ("input", "continuous"): (None, set()),
    ("output", "constant"): ("exact", {"exact"}),
    ("output", "discrete"): ("calculated", {"calculated", "exact", "approx"}),
    ("output", "continuous"): ("calculated", {"calculated", "exact", "approx"}),
    ("local", "constant"): ("exact", {"exact"}),
    ("local", "fixed"): ("calculated", {"calculated", "approx"}),
    ("local", "tunable"): ("calculated", {"calculated", "approx"}),
    ("local", "discrete"): ("calculated", {"calculated", "exact", "approx"}),
    ("local", "continuous"): ("calculated", {"calculated", "exact", "approx"}),
    ("independent", "continuous"): (None, set()),
}
"""FMI 2.0, 2.2.7: (causality, variability) -> (default initial, allowed initial values)."""

CS_FLAGS = ("needsExecutionTool", "canHandleVariableCommunicationStepSize", "canInterpolateInputs",
            "canRunAsynchronuously", "canBeInstantiatedOnlyOncePerProcess",
            "canNotUseMemoryManagementFunctions", "canGetAndSetFMUstate", "canSerializeFMUstate",
            "providesDirectionalDerivative")


@dataclass(frozen=True)
class Variable:
    """One ScalarVariable with the defaults applied; ``given`` keeps what the XML said."""

    index: int
    name: str
    vr: int | None
    type: str | None
    causality: str
    variability: str
    initial: str | None
    start: str | None
    attrs: dict
    """The type element's attributes (unit, min, max, declaredType, ...)."""
    given: dict
    """The ScalarVariable element's own attributes as written."""
    line: int

    def where(self) -> str:
        return f'"{self.name}" (line {self.line})'


def platform_binary(model_identifier: str) -> str:
    """The binary FMI 2.0 (2.3) names for this host: only linux64 is run here."""
    return f"binaries/linux64/{model_identifier}.so"


class FmuFile:
    """An FMU file (zip) and its parsed modelDescription."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        with zipfile.ZipFile(self.path) as z:
            self.names = set(z.namelist())
            self.xml = z.read("modelDescription.xml")
        self.root = etree.fromstring(self.xml)

    @property
    def name(self) -> str:
        return self.path.stem

    @cached_property
    def cs(self):
        """The CoSimulation element or None."""
        return self.root.find("CoSimulation")

    def flag(self, name: str) -> bool:
        """A CoSimulation capability flag; absent means false (FMI 2.0, 4.3.1)."""
        value = self.cs.get(name) if self.cs is not None else None
        return value in ("true", "1")

    @cached_property
    def variables(self) -> list:
        out = []
        element = self.root.find("ModelVariables")
        for i, sv in enumerate(element if element is not None else [], start=1):
            if not isinstance(sv.tag, str):  # comments
                continue
            typed = next((c for c in sv if c.tag in TYPES), None)
            causality = sv.get("causality", "local")
            variability = sv.get("variability", "continuous")
            default_initial = INITIAL.get((causality, variability), (None, set()))[0]
            vr = sv.get("valueReference")
            out.append(Variable(
                index=i, name=sv.get("name", ""), vr=int(vr) if vr is not None and vr.isdigit() else None,
                type=typed.tag if typed is not None else None, causality=causality,
                variability=variability, initial=sv.get("initial", default_initial),
                start=typed.get("start") if typed is not None else None,
                attrs=dict(typed.attrib) if typed is not None else {}, given=dict(sv.attrib),
                line=sv.sourceline))
        return out

    def by_index(self, index: int) -> Variable | None:
        return self.variables[index - 1] if 1 <= index <= len(self.variables) else None

    @cached_property
    def declared_units(self) -> dict:
        """SimpleType name -> unit of its Real element (or None)."""
        units = {}
        for t in self.root.iterfind("TypeDefinitions/SimpleType"):
            real = t.find("Real")
            units[t.get("name")] = real.get("unit") if real is not None else None
        return units

    def unit(self, var: Variable) -> str | None:
        """A Real's unit: its own, else its declaredType's (FMI 2.0, 2.2.3)."""
        return var.attrs.get("unit") or self.declared_units.get(var.attrs.get("declaredType"))

    @cached_property
    def unit_names(self) -> set:
        return {u.get("name") for u in self.root.iterfind("UnitDefinitions/Unit")}

    def unknowns(self, kind: str) -> list:
        """ModelStructure/<kind>/Unknown elements (``Outputs``, ``Derivatives``, ``InitialUnknowns``)."""
        return list(self.root.iterfind(f"ModelStructure/{kind}/Unknown"))


def experiment(fmu: FmuFile) -> dict:
    """The DefaultExperiment as an importer reads it, and what the suite chooses where it is absent.

    FMI 2.0 (2.2.5): every attribute is optional. ``startTime`` absent: the suite starts at 0.0;
    ``stepSize`` absent: the suite steps (stopTime - startTime) / 100 when stopTime is given,
    else 1e-3. Returns ``start``, ``stop`` (or None), ``step``, ``step_given`` and ``line``.
    """
    de = fmu.root.find("DefaultExperiment")
    get = (lambda k: de.get(k)) if de is not None else (lambda k: None)
    start = float(get("startTime")) if get("startTime") is not None else 0.0
    stop = float(get("stopTime")) if get("stopTime") is not None else None
    if get("stepSize") is not None:
        step, given = float(get("stepSize")), True
    else:
        span = (stop - start) if stop is not None and stop > start else None
        step, given = (span / 100 if span else 1e-3), False
    return {"start": start, "stop": stop, "step": step, "step_given": given,
            "line": de.sourceline if de is not None else None}
