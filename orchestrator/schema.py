"""Scenario file schema (declared once, pydantic v2, unknown keys refused).

A scenario keeps the *system* (FMUs, instance names, parameter and start values, connections,
coupling) apart from the *run* (time span, step, timed events, recording, output folder), an
optional *metrics* section naming the signals the summary and the plots use, and the *report*
plug-in those signals belong to (:mod:`orchestrator.reports`; its roles and options are checked
here against the report named, :func:`report_problems`). This module only
checks the shape of the file; :mod:`orchestrator.checks` then checks it against the FMUs'
modelDescriptions. Both collect every problem with its YAML path before raising
:class:`~orchestrator.errors.ScenarioError`.

See ``docs/orchestrator.md`` for the format with an example.
"""

from __future__ import annotations

import math
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import (AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field,
                      ValidationError, model_validator)

from .errors import Problem, ScenarioError, shown
from .yamlfile import MAX_DEPTH, MAX_FILE_BYTES, StrictLoader, file_stem, read_yaml

__all__ = ["MAX_DEPTH", "MAX_FILE_BYTES", "Scenario", "StrictLoader", "file_stem",
           "load_scenario", "parse_scenario", "read_yaml", "report_problems", "suggest"]

ScalarValue = Union[bool, int, float, str]


def _scalar(value: Any) -> ScalarValue:
    """Accept a YAML scalar (bool, int, finite float, string) as a variable value."""
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"value must be finite, got {shown(value)}")
    if isinstance(value, (bool, int, float, str)):
        return value
    raise ValueError(f"expected a number, a boolean or a string, got {type(value).__name__}")


#: A variable's value in ``parameters``, ``inputs`` or an event's ``set``, checked per key (so
#: a problem's YAML path ends with the variable's name).
VariableValue = Annotated[Any, AfterValidator(_scalar)]


def _time_value(value: Any) -> Any:
    """An integer too large for a float is refused (like inf) instead of overflowing later."""
    if isinstance(value, int) and not isinstance(value, bool):
        try:
            return float(value)
        except OverflowError:
            raise ValueError(f"{shown(value)} is too large for a floating-point number"
                             ) from None
    return value


#: Real-valued scalar of the file: a YAML int or float, never a string or a bool.
Seconds = Annotated[float, BeforeValidator(_time_value), Field(strict=True, allow_inf_nan=False)]
PositiveSeconds = Annotated[float, BeforeValidator(_time_value),
                            Field(strict=True, allow_inf_nan=False, gt=0.0)]


class _Section(BaseModel):
    """Base of every section: frozen, unknown keys are errors."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class InstanceSpec(_Section):
    """One FMU instance of the system."""

    fmu: str
    """Path of the ``.fmu`` file; a relative path is resolved against the scenario's folder."""
    parameters: dict[str, VariableValue] = {}
    """Values of variables with causality ``parameter``, set in initialisation mode."""
    inputs: dict[str, VariableValue] = {}
    """Start values of (unconnected) inputs, set in initialisation mode."""
    step_size: PositiveSeconds | None = None
    """Communication step of this instance [s]; an integer multiple of ``run.step_size``."""
    logging: bool = True
    """``loggingOn`` passed to fmi2Instantiate (pythonfmu drops every message when false)."""


class ConnectionSpec(_Section):
    """A connection ``from: instance.output`` -> ``to: instance.input``."""

    source: str = Field(alias="from")
    """Output, written ``instance.variable``."""
    target: str = Field(alias="to")
    """Input, written ``instance.variable``."""


class CouplingSpec(_Section):
    """Master algorithm."""

    scheme: Literal["gauss-seidel", "jacobi"] = "gauss-seidel"
    """Gauss-Seidel: each instance gets its inputs right before its own step, in ``order``.
    Jacobi: all inputs are taken from the outputs at t_k, then all instances step."""
    order: list[str] | None = None
    """Stepping order (Gauss-Seidel); default: the order of ``system.instances``."""


class SystemSpec(_Section):
    """What is simulated: instances, connections, coupling."""

    instances: dict[str, InstanceSpec] = Field(min_length=1)
    connections: list[ConnectionSpec] = []
    coupling: CouplingSpec = CouplingSpec()


class EventSpec(_Section):
    """A timed event: values set at the first communication point t_k >= ``time``."""

    time: Seconds
    set: dict[str, VariableValue] = Field(min_length=1)
    """``instance.variable: value`` (inputs, or parameters with variability tunable)."""
    description: str = ""


class RecordSpec(_Section):
    """What goes into ``result.csv``."""

    signals: list[str] | None = None
    """``instance.variable`` names; default: every output plus every unconnected input."""
    decimation: Annotated[int, Field(strict=True, ge=1)] = 1
    """Write every n-th communication point (the last point is always written)."""


class StopCondition(_Section):
    """End the run early, cleanly, when a signal leaves a bound (checked at every t_k).

    Exactly one of ``above``, ``below``, ``abs_above`` is given. A run ended this way is not
    an error: the results up to that point are written and the summary says why.
    """

    signal: str
    """``instance.variable`` (a number)."""
    above: Seconds | None = None
    below: Seconds | None = None
    abs_above: Seconds | None = None
    reason: str = ""
    """Shown in the summary and on the console (e.g. "left the model's validity range")."""

    @model_validator(mode="after")
    def _one_bound(self) -> "StopCondition":
        given = [b for b in (self.above, self.below, self.abs_above) if b is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of above, below, abs_above")
        return self


class RunSpec(_Section):
    """How it is simulated: time span, step, events, recording, output folder."""

    start_time: Seconds = 0.0
    stop_time: Seconds
    step_size: PositiveSeconds | None = None
    """Base communication step h [s]; default: the FMUs' DefaultExperiment stepSize, else 0.008."""
    events: list[EventSpec] = []
    record: RecordSpec = RecordSpec()
    stop_when: list[StopCondition] = []
    """Conditions that end the run early (see :class:`StopCondition`)."""
    output: str | None = None
    """Results folder (relative to the current directory); default ``results/<name>``."""


class MetricsSpec(_Section):
    """Which signals the summary and the plots use, and the report's options.

    The core's keys are ``settling_band`` and the report's signal roles, each
    ``instance.variable`` (the ``generic`` report: ``output``, ``reference``, ``status``,
    ``solve_time``; the ``supercav`` report: ``depth``, ``reference``, ``delta_f``, ...). A role
    left out is looked up by the report's default variable name. Any other key is an option
    of the report (e.g. ``deflection_limit_deg``); the report named in the scenario checks
    them (:func:`report_problems`).
    """

    model_config = ConfigDict(extra="allow", frozen=True)

    settling_band: Annotated[float, Field(strict=True, gt=0.0, lt=1.0)] = 0.02
    """Settling band as a fraction of the reference change."""

    @property
    def entries(self) -> dict[str, Any]:
        """The keys of the section other than ``settling_band`` (roles and options)."""
        return dict(self.model_extra or {})


class Scenario(_Section):
    """A complete scenario file."""

    name: str | None = Field(default=None, pattern=r"^[A-Za-z0-9_.-]+$")
    """Default: the file name without ``.yaml``; names the default output folder."""
    description: str = ""
    system: SystemSpec
    run: RunSpec
    metrics: MetricsSpec = MetricsSpec()
    report: str | None = None
    """Report plug-in (:mod:`orchestrator.reports`): ``supercav`` (default), ``generic`` or
    ``module:Class``."""

    @property
    def report_name(self) -> str:
        """``report``, or the default report when the file names none."""
        from .reports import DEFAULT_REPORT
        return self.report or DEFAULT_REPORT


def report_problems(scenario: Scenario) -> tuple[list[Problem], dict[str, str], dict[str, Any]]:
    """Check ``report`` and the ``metrics`` entries against the named report.

    Returns
    -------
    problems : list of Problem
    roles : dict of str to str
        Role -> ``instance.variable`` as written in the file.
    options : dict
        The report's options as written (validated).
    """
    from .reports import report_class
    try:
        cls = report_class(scenario.report_name)
    except ValueError as exc:
        return [Problem("report", str(exc))], {}, {}
    problems: list[Problem] = []
    roles: dict[str, str] = {}
    options: dict[str, Any] = {}
    allowed_options = [f.alias or n for n, f in cls.options.model_fields.items()]
    allowed = ["settling_band", *cls.roles, *allowed_options]
    for key, value in scenario.metrics.entries.items():
        if key in cls.roles:
            if isinstance(value, str):
                roles[key] = value
            else:
                problems.append(Problem(f"metrics.{key}", f"expected 'instance.variable', got "
                                                         f"{shown(value)}"))
        elif key in allowed_options:
            options[key] = value
        else:
            hint = suggest(key, allowed) or f"; allowed: {', '.join(allowed)}"
            problems.append(Problem(f"metrics.{key}", f"unknown key '{key}' for report "
                                                      f"'{cls.name}'{hint}"))
    try:
        cls.options.model_validate(options)
    except ValidationError as exc:
        problems.extend(problem_from_error({**e, "loc": ("metrics", *e["loc"])},
                                           lambda loc: allowed) for e in exc.errors())
    return problems, roles, options


def format_path(loc: tuple[Any, ...]) -> str:
    """Format a pydantic location as a YAML path, e.g. ``system.connections[2].to``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def suggest(name: str, candidates: typing.Iterable[str]) -> str:
    """Return ``"; did you mean 'x'?"`` for the closest candidate, or an empty string.

    ``difflib`` is imported here: only a scenario with a problem needs it (issue 15, start-up).
    """
    import difflib
    match = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean '{match[0]}'?" if match else ""


def _unwrap(annotation: Any) -> Any:
    """Strip ``Annotated``/``Optional`` from an annotation."""
    while True:
        origin = typing.get_origin(annotation)
        if origin is Annotated:
            annotation = typing.get_args(annotation)[0]
        elif origin in (Union, types.UnionType):
            args = [a for a in typing.get_args(annotation) if a is not type(None)]
            annotation = args[0] if len(args) == 1 else annotation
            if len(args) != 1:
                return annotation
        else:
            return annotation


def _keys_at(loc: tuple[Any, ...], root: Any = None) -> list[str]:
    """Keys allowed by the schema ``root`` (default :class:`Scenario`) in the mapping at
    ``loc`` (for misspelling suggestions)."""
    node: Any = Scenario if root is None else root
    for part in loc:
        node = _unwrap(node)
        origin = typing.get_origin(node)
        if isinstance(node, type) and issubclass(node, BaseModel):
            field = next((f for n, f in node.model_fields.items()
                          if (f.alias or n) == part), None)
            if field is None:
                return []
            node = field.annotation
        elif origin in (list, dict):
            node = typing.get_args(node)[-1]
        else:
            return []
    node = _unwrap(node)
    if isinstance(node, type) and issubclass(node, BaseModel):
        return [f.alias or n for n, f in node.model_fields.items()]
    return []


def problem_from_error(error: dict[str, Any], keys_at: Any,
                       drop: tuple[str, ...] = ()) -> Problem:
    """Turn one pydantic error into a :class:`Problem` with a readable message.

    Parameters
    ----------
    error : dict
        One entry of ``ValidationError.errors()``.
    keys_at : callable
        ``keys_at(loc) -> list[str]``: the keys allowed at a location (for suggestions).
    drop : tuple of str
        Location parts that are union-branch names, not YAML keys (left out of the path).
    """
    loc = tuple(p for p in error["loc"] if p not in drop)
    kind, value = error["type"], error.get("input")
    if kind == "extra_forbidden":
        key = str(loc[-1])
        allowed = keys_at(loc[:-1])
        hint = suggest(key, allowed) or (f"; allowed: {', '.join(allowed)}" if allowed else "")
        return Problem(format_path(loc), f"unknown key '{key}'{hint}")
    if kind == "missing":
        return Problem(format_path(loc), "required key is missing")
    message = error["msg"].removeprefix("Value error, ")
    if isinstance(value, str) and kind.startswith("float"):
        try:
            float(value)
        except ValueError:
            pass
        else:
            message += (f" (YAML reads {value!r} as text: write the mantissa with a point, "
                        "e.g. 8.0e-3, or plain 0.008)")
    if isinstance(value, (dict, list)) or kind == "value_error":  # validators name the value
        return Problem(format_path(loc), message)
    return Problem(format_path(loc), f"{message}, got {shown(value)}")


def parse_scenario(data: Any, source: str, default_name: str = "scenario") -> Scenario:
    """Validate already-parsed YAML data against the schema.

    Parameters
    ----------
    data : Any
        The object ``yaml.safe_load`` returned.
    source : str
        Label used in error messages (the file path).
    default_name : str
        Scenario name used when the file has no ``name`` key.

    Returns
    -------
    Scenario
        The validated scenario (``name`` filled in).

    Raises
    ------
    ScenarioError
        With every schema problem, each with its YAML path.
    """
    if not isinstance(data, dict):
        kind = "empty" if data is None else f"a {type(data).__name__}"
        raise ScenarioError(source, [Problem("", f"the file is {kind}, expected a mapping with "
                                                 "keys 'system' and 'run'")])
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(source, [problem_from_error(e, _keys_at) for e in exc.errors()]) from None
    problems = report_problems(scenario)[0]
    if problems:
        raise ScenarioError(source, problems)
    if scenario.name is None:
        scenario = scenario.model_copy(update={"name": default_name})
    return scenario


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file (shape only, no FMU needed).

    Parameters
    ----------
    path : str or Path
        The scenario file.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Unreadable file, malformed YAML (with line and column) or schema problems.
    """
    path = Path(path)
    return parse_scenario(read_yaml(path, ScenarioError), str(path),
                          default_name=file_stem(path, "scenario"))
