"""The problem collector of :mod:`orchestrator.checks`: variable lookup and value conversion
with YAML paths (shared by the checks of the system and of the run, :mod:`orchestrator.checks_run`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .errors import Problem
from .plan import Value, VarRef, convert_value
from .schema import Scenario, suggest

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription, ModelVariable

#: modelDescription type -> the FMI base type the master moves (Enumeration as Integer).
FMI_TYPES = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
          "String": "String"}


class Checker:
    """Accumulates problems while resolving a scenario into a plan."""

    def __init__(self, scenario: Scenario, mds: dict[str, ModelDescription | None]) -> None:
        self.scenario = scenario
        self.mds = mds
        self.vars = {name: ({v.name: v for v in md.modelVariables} if md else None)
                     for name, md in mds.items()}
        self.problems: list[Problem] = []
        self.warnings: list[str] = []

    def fail(self, path: str, message: str) -> None:
        self.problems.append(Problem(path, message))

    def lookup(self, path: str, text: str) -> tuple[ModelVariable, VarRef] | None:
        """Resolve ``instance.variable``; report and return None when it does not exist."""
        instance, dot, name = text.partition(".")
        if not dot or not instance or not name:
            self.fail(path, f"'{text}' is not of the form 'instance.variable'")
            return None
        if instance not in self.vars:
            self.fail(path, f"unknown instance '{instance}' in '{text}'"
                            f"{suggest(instance, self.vars)}")
            return None
        table = self.vars[instance]
        if table is None:  # FMU not readable: reported already
            return None
        return self.variable(path, instance, name, table)

    def variable(self, path: str, instance: str, name: str,
                 table: dict[str, ModelVariable]) -> tuple[ModelVariable, VarRef] | None:
        var = table.get(name)
        if var is None:
            self.fail(path, f"{instance} has no variable '{name}'{suggest(name, table)}")
            return None
        vtype = FMI_TYPES.get(var.type)
        if vtype is None:
            self.fail(path, f"{instance}.{name} has type {var.type}, which is not supported")
            return None
        return var, VarRef(instance, name, int(var.valueReference), vtype)  # type: ignore[arg-type]

    def value(self, path: str, ref: VarRef, value: Any,
              var: ModelVariable | None = None) -> Value | None:
        """The YAML value converted to the variable's type and within its declared min/max
        (``var``); reported and None when it is not."""
        try:
            converted = convert_value(ref.type, value)
        except ValueError as exc:
            self.fail(path, f"{ref.key} {exc}")
            return None
        if var is None or ref.type not in ("Real", "Integer"):
            return converted
        for bound, outside in (("min", lambda b: converted < b), ("max", lambda b: converted > b)):
            text = getattr(var, bound, None)
            try:
                limit = None if text is None else float(text)
            except (TypeError, ValueError):
                limit = None
            if limit is not None and outside(limit):
                self.fail(path, f"{ref.key} = {converted!r} is outside its declared range: "
                                f"{bound} = {text} in the modelDescription")
                return None
        return converted
