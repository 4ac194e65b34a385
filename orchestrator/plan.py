"""Resolved, checked description of one run, as the master consumes it.

:func:`orchestrator.checks.build_plan` turns a scenario plus the FMUs' modelDescriptions into a
:class:`RunPlan`; the master (and a unit test with mock slaves) only needs these frozen
dataclasses, never the YAML nor fmpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal, Union

from .errors import shown

#: FMI 2.0 base types the master moves (Enumeration travels as Integer).
VarType = Literal["Real", "Integer", "Boolean", "String"]
Value = Union[float, int, bool, str]
Scheme = Literal["gauss-seidel", "jacobi"]
#: Tolerance on step counts: |n - round(n)| must stay below this.
STEP_TOL = 1e-6
#: FMI 2.0 ``fmi2Integer`` is a C ``int``: values outside this range are refused, not wrapped.
INT32_MIN, INT32_MAX = -2**31, 2**31 - 1


def steps_of(duration: float, step: float) -> int | None:
    """Return ``duration / step`` as an int if it is one within :data:`STEP_TOL`, else None."""
    try:
        ratio = duration / step
    except (OverflowError, ZeroDivisionError):
        return None
    if not math.isfinite(ratio):
        return None
    n = round(ratio)
    return int(n) if abs(ratio - n) <= STEP_TOL else None


def convert_value(var_type: VarType, value: Any) -> Value:
    """Convert a YAML value to the FMI type of a variable.

    Raises
    ------
    ValueError
        With a message saying what the variable expects.
    """
    if var_type == "Real" and isinstance(value, (int, float)) and not isinstance(value, bool):
        try:
            return float(value)
        except OverflowError:
            raise ValueError(f"is a Real variable and {shown(value)} is too large for a "
                             "floating-point number") from None
    if var_type == "Integer" and isinstance(value, int) and not isinstance(value, bool):
        if not INT32_MIN <= value <= INT32_MAX:
            raise ValueError(f"is an Integer variable (32-bit) and {shown(value)} is outside "
                             f"[{INT32_MIN}, {INT32_MAX}]")
        return value
    if var_type == "Boolean" and isinstance(value, bool):
        return value
    if var_type == "String" and isinstance(value, str):
        return value
    if var_type == "String" and isinstance(value, int) and not isinstance(value, bool):
        return str(value)              # `command_latency: 1` in YAML is the text "1"
    expected = {"Real": "a number", "Integer": "an integer", "Boolean": "true or false",
                "String": "a string (or an integer, written as its digits)"}[var_type]
    raise ValueError(f"is a {var_type} variable and expects {expected}, got {shown(value)}")


@dataclass(frozen=True)
class VarRef:
    """One variable of one instance.

    Attributes
    ----------
    instance : str
        Instance name.
    name : str
        FMI variable name.
    vr : int
        Value reference.
    type : VarType
        FMI base type used for get/set.
    """

    instance: str
    name: str
    vr: int
    type: VarType

    @property
    def key(self) -> str:
        """``instance.variable``, the column name in ``result.csv``."""
        return f"{self.instance}.{self.name}"


@dataclass(frozen=True)
class Link:
    """A connection: the value of ``source`` (an output) is copied to ``target`` (an input)."""

    source: VarRef
    target: VarRef


@dataclass(frozen=True)
class Assignment:
    """A value to set on a variable."""

    ref: VarRef
    value: Value


@dataclass(frozen=True)
class TimedEvent:
    """Assignments applied at the start of communication step ``step`` (t_k = t0 + k h).

    Attributes
    ----------
    step : int
        k, the first step with t_k >= the requested time.
    time : float
        Requested time [s] (t_k may be later when the time is off the grid).
    assignments : tuple of Assignment
        Values set before the inputs are transferred and before the doStep calls of step k.
    """

    step: int
    time: float
    assignments: tuple[Assignment, ...]


@dataclass(frozen=True)
class StopWhen:
    """A checked stop condition: end the run when ``ref`` crosses ``threshold``.

    Attributes
    ----------
    ref : VarRef
        Watched signal.
    kind : {"above", "below", "abs_above"}
        Comparison.
    threshold : float
        Bound.
    reason : str
        Text for the summary.
    """

    ref: VarRef
    kind: str
    threshold: float
    reason: str = ""

    def violated(self, value: float) -> bool:
        """True when ``value`` is past the bound (NaN counts as past it)."""
        if value != value:
            return True
        if self.kind == "above":
            return value > self.threshold
        if self.kind == "below":
            return value < self.threshold
        return abs(value) > self.threshold

    def describe(self, value: float) -> str:
        """One line: which signal, which bound, the value, the reason."""
        op = {"above": ">", "below": "<", "abs_above": "|.| >"}[self.kind]
        text = f"stop condition {self.ref.key} {op} {self.threshold:g} met ({self.ref.key} = {value:.6g})"
        return text + (f": {self.reason}" if self.reason else "")


@dataclass(frozen=True)
class MasterConfig:
    """Everything the master loop needs.

    Attributes
    ----------
    start_time : float
        t0 [s].
    step_size : float
        Base communication step h [s]; t_k = t0 + k h.
    n_steps : int
        Number of base steps; the stop time is t0 + n_steps h.
    order : tuple of str
        Instance stepping order (Gauss-Seidel; for Jacobi only the call order).
    scheme : {"gauss-seidel", "jacobi"}
        Coupling scheme.
    links : tuple of Link
        Connections.
    multiples : dict of str to int
        Per instance, its step as a multiple of h (1 = every base step).
    pre_init : tuple of Assignment
        Values set after fmi2SetupExperiment, before initialisation mode (initial="approx").
    init : tuple of Assignment
        Values set in initialisation mode (parameters with initial="exact", input starts).
    events : tuple of TimedEvent
        Sorted by step.
    stop_when : tuple of StopWhen
        Checked at every communication point, after the observers sampled it.
    """

    start_time: float
    step_size: float
    n_steps: int
    order: tuple[str, ...]
    scheme: Scheme = "gauss-seidel"
    links: tuple[Link, ...] = ()
    multiples: dict[str, int] = field(default_factory=dict)
    pre_init: tuple[Assignment, ...] = ()
    init: tuple[Assignment, ...] = ()
    events: tuple[TimedEvent, ...] = ()
    stop_when: tuple[StopWhen, ...] = ()

    @property
    def stop_time(self) -> float:
        """t0 + n_steps h [s]."""
        return self.time_at(self.n_steps)

    def time_at(self, k: int) -> float:
        """Communication point t_k = t0 + k h [s] (computed, never accumulated)."""
        return self.start_time + k * self.step_size

    def multiple(self, instance: str) -> int:
        """Step multiple of ``instance`` (1 when not declared)."""
        return self.multiples.get(instance, 1)


@dataclass(frozen=True)
class FmuInfo:
    """Where an instance's FMU comes from (for loading and for the summary)."""

    instance: str
    path: str
    model_name: str
    guid: str
    model_identifier: str
    logging: bool = True
    generation_tool: str = ""


@dataclass(frozen=True)
class RunPlan:
    """A checked scenario, ready to run.

    Attributes
    ----------
    name : str
        Scenario name.
    source : str
        Scenario file.
    fmus : tuple of FmuInfo
        One per instance, in declaration order.
    master : MasterConfig
        The loop configuration.
    record : tuple of VarRef
        Columns of ``result.csv`` after ``time``.
    decimation : int
        Write every n-th communication point.
    metric_signals : dict of str to VarRef
        Role of the report (``depth``, ``delta_f``, ... for ``supercav``; ``output``,
        ``reference``, ... for ``generic``) to signal, for the summary and the plots.
    settling_band : float
        Fraction of the final reference change.
    report : str
        Report plug-in (:mod:`orchestrator.reports`).
    report_options : dict
        The report's own options from the ``metrics`` section (e.g. a deflection limit).
    parameter_starts : dict of str to str
        ``instance.parameter`` -> its start value in the modelDescription (as written there),
        for reports that name a configuration the scenario leaves at its default.
    output : str or None
        ``run.output`` of the scenario.
    warnings : tuple of str
        Non-fatal remarks (an event off the time grid...).
    """

    name: str
    source: str
    fmus: tuple[FmuInfo, ...]
    master: MasterConfig
    record: tuple[VarRef, ...]
    decimation: int = 1
    metric_signals: dict[str, VarRef] = field(default_factory=dict)
    settling_band: float = 0.02
    report: str = "supercav"
    report_options: dict[str, Any] = field(default_factory=dict)
    parameter_starts: dict[str, str] = field(default_factory=dict)
    output: str | None = None
    warnings: tuple[str, ...] = ()
