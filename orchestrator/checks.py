"""Semantic checks of a scenario against the FMUs' modelDescriptions, giving a RunPlan.

Rules (each failure is a :class:`~orchestrator.errors.Problem` with its YAML path, all are
collected and raised together):

- names: instance names are identifiers; every ``instance.variable`` exists (a misspelt name gets
  a difflib suggestion);
- connections: the source is an output, the target an input, the types are equal, each input is
  driven once;
- values: ``parameters`` are causality parameter, ``inputs`` causality input, neither constant;
  the YAML value fits the FMI type (Real: number, Integer/Enumeration: a 32-bit integer,
  Boolean: bool, String: text) and the variable's declared min/max; an unconnected input
  needs a value from ``inputs`` *or* a start value in the modelDescription (FMI 2.0 requires one for every input, so the second normally holds);
- events set unconnected inputs or parameters with variability tunable;
- time: stop > start, (stop - start) / h and every instance step / h are integers (checked on
  step counts with a tolerance of 1e-6 step), events lie in [start, stop).

The problem collector is :class:`orchestrator.checker.Checker`; the checks of the run (time
grid, events, the limits ``MAX_STEPS`` and ``MAX_RECORDED_VALUES``, re-exported here) are in
:mod:`orchestrator.checks_run`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from .checker import FMI_TYPES, Checker
from .checks_run import (DEFAULT_STEP, MAX_RECORDED_VALUES, MAX_STEPS,  # noqa: F401
                         _base_step, _check_events, _check_memory, _check_time, recorded_values)
from .errors import Problem, ScenarioError
from .plan import Assignment, FmuInfo, Link, MasterConfig, RunPlan, StopWhen, VarRef
from .reports import report_class
from .schema import Scenario, report_problems, suggest

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription

_SECTIONS = ("system.instances", "system.connections", "system.coupling", "run.start_time",
             "run.stop_time", "run.step_size", "run.events", "run.record", "metrics", "report")


def _rank(problem: Problem) -> int:
    """Position of a problem's section in the file (problems are reported in file order)."""
    return next((i for i, s in enumerate(_SECTIONS) if problem.path.startswith(s)),
                len(_SECTIONS))


def _check_instances(c: Checker, connected: dict[str, int]) -> tuple[list[Assignment],
                                                                       list[Assignment]]:
    """Instance names and their parameters/inputs; returns (pre_init, init) assignments."""
    pre_init: list[Assignment] = []
    init: list[Assignment] = []
    for inst, spec in c.scenario.system.instances.items():
        base = f"system.instances.{inst}"
        if not inst.isidentifier():
            c.fail(base, f"instance name '{inst}' must be an identifier (letters, digits, _; "
                         "no dot: columns are named instance.variable)")
        table = c.vars.get(inst)
        if table is None:
            continue
        for section, wanted in (("parameters", "parameter"), ("inputs", "input")):
            for name, raw in getattr(spec, section).items():
                path = f"{base}.{section}.{name}"
                found = c.variable(path, inst, name, table)
                if found is None:
                    continue
                var, ref = found
                if var.causality != wanted:
                    other = {"parameter": "parameters", "input": "inputs"}.get(var.causality)
                    fix = f": put it under {base}.{other}" if other else ", it cannot be set"
                    c.fail(path, f"{ref.key} has causality {var.causality}, not {wanted}{fix}")
                    continue
                if var.variability == "constant":
                    c.fail(path, f"{ref.key} is a constant and cannot be set")
                    continue
                if wanted == "input" and ref.key in connected:
                    c.fail(path, f"{ref.key} is driven by system.connections"
                                 f"[{connected[ref.key]}]; remove its value here")
                    continue
                value = c.value(path, ref, raw, var)
                if value is not None:
                    (pre_init if var.initial == "approx" else init).append(Assignment(ref, value))
        for var in table.values():
            key = f"{inst}.{var.name}"
            if (var.causality == "input" and key not in connected and var.name not in spec.inputs
                    and var.start is None):
                c.fail(f"{base}.inputs", f"input {key} is not connected and has no start value "
                                         "in the modelDescription: connect it or give it a value")
    return pre_init, init


def _check_connections(c: Checker) -> tuple[list[Link], dict[str, int]]:
    """Connections; returns the links and input key -> index of the connection driving it."""
    links: list[Link] = []
    driven: dict[str, int] = {}
    for i, con in enumerate(c.scenario.system.connections):
        path = f"system.connections[{i}]"
        src = c.lookup(f"{path}.from", con.source)
        dst = c.lookup(f"{path}.to", con.target)
        if src is not None and src[0].causality != "output":
            hint = (" (are 'from' and 'to' swapped?)" if src[0].causality == "input" else "")
            c.fail(f"{path}.from", f"{src[1].key} has causality {src[0].causality}; a connection "
                                   f"starts at an output{hint}")
            src = None
        if dst is not None and dst[0].causality != "input":
            c.fail(f"{path}.to", f"{dst[1].key} has causality {dst[0].causality}; a connection "
                                 "ends at an input")
            dst = None
        if dst is not None:
            key = dst[1].key
            if key in driven:
                c.fail(f"{path}.to", f"{key} is already driven by system.connections"
                                     f"[{driven[key]}]; an input takes one connection")
                continue
            driven[key] = i
        if src is None or dst is None:
            continue
        if src[1].type != dst[1].type:
            c.fail(path, f"type mismatch: {src[1].key} is {src[0].type}, {dst[1].key} is "
                         f"{dst[0].type}")
            continue
        links.append(Link(src[1], dst[1]))
    return links, driven


def _check_once_per_process(c: Checker, paths: dict[str, Path]) -> None:
    """An FMU flagged canBeInstantiatedOnlyOncePerProcess may back one instance only."""
    seen: dict[Path, str] = {}
    for inst, md in c.mds.items():
        if md is None or not md.coSimulation.canBeInstantiatedOnlyOncePerProcess:
            continue
        if paths[inst] in seen:
            c.fail(f"system.instances.{inst}.fmu", f"{paths[inst].name} can be instantiated only "
                                                   f"once per process and already backs "
                                                   f"'{seen[paths[inst]]}'")
        seen.setdefault(paths[inst], inst)


def _check_order(c: Checker) -> tuple[str, ...]:
    """The stepping order: every instance exactly once (default: declaration order)."""
    names = list(c.scenario.system.instances)
    order = c.scenario.system.coupling.order
    if order is None:
        return tuple(names)
    for i, name in enumerate(order):
        if name not in names:
            c.fail(f"system.coupling.order[{i}]", f"unknown instance '{name}'"
                                                  f"{suggest(name, names)}")
        elif order.index(name) != i:
            c.fail(f"system.coupling.order[{i}]", f"instance '{name}' is listed twice")
    missing = [n for n in names if n not in order]
    if missing:
        c.fail("system.coupling.order", f"missing instance(s) {', '.join(missing)}: list every "
                                        "instance once")
    return tuple(order)


def _check_stop_conditions(c: Checker) -> list[StopWhen]:
    """Stop conditions: the signal exists and is a number."""
    out: list[StopWhen] = []
    for i, cond in enumerate(c.scenario.run.stop_when):
        path = f"run.stop_when[{i}].signal"
        found = c.lookup(path, cond.signal)
        if found is None:
            continue
        if found[1].type == "String":
            c.fail(path, f"{cond.signal} is a String; a stop condition needs a number")
            continue
        kind, value = next((k, v) for k, v in (("above", cond.above), ("below", cond.below),
                                               ("abs_above", cond.abs_above)) if v is not None)
        out.append(StopWhen(found[1], kind, float(value), cond.reason))
    return out


def _check_signals(c: Checker, connected: dict[str, int]) -> tuple[list[VarRef],
                                                                     dict[str, VarRef]]:
    """Recorded signals (default: outputs + unconnected inputs) and the metrics signals."""
    record: list[VarRef] = []
    spec = c.scenario.run.record
    if spec.signals is None:
        for inst, table in c.vars.items():
            for kind in ("output", "input"):
                record.extend(VarRef(inst, v.name, int(v.valueReference), FMI_TYPES[v.type])
                              for v in (table or {}).values()
                              if v.causality == kind and FMI_TYPES.get(v.type, "String") != "String"
                              and (kind == "output" or f"{inst}.{v.name}" not in connected))
    else:
        for i, key in enumerate(spec.signals):
            found = c.lookup(f"run.record.signals[{i}]", key)
            if found is None:
                continue
            if found[1].type == "String":
                c.fail(f"run.record.signals[{i}]", f"{key} is a String; only numbers are recorded")
            elif found[1] in record:
                c.fail(f"run.record.signals[{i}]", f"{key} is listed twice")
            else:
                record.append(found[1])
    metrics: dict[str, VarRef] = {}
    problems, given_roles, _ = report_problems(c.scenario)
    c.problems.extend(problems)
    if problems:
        return record, metrics
    report = report_class(c.scenario.report_name)
    for role in report.roles:
        given = given_roles.get(role)
        if given is not None:
            found = c.lookup(f"metrics.{role}", given)
            if found is not None and found[1].type == "String":
                c.fail(f"metrics.{role}", f"{given} is a String; metrics need a number")
            elif found is not None:
                metrics[role] = found[1]
            continue
        if role not in report.defaults:
            continue
        name, causality = report.defaults[role]
        for inst, table in c.vars.items():
            var = (table or {}).get(name)
            if var is not None and var.causality == causality and var.type != "String":
                metrics[role] = VarRef(inst, name, int(var.valueReference), FMI_TYPES[var.type])
                break
    return record, metrics


def build_plan(scenario: Scenario, source: str, paths: dict[str, Path],
               mds: dict[str, ModelDescription | None],
               load_problems: list[Problem] | None = None) -> RunPlan:
    """Check a schema-valid scenario against its FMUs and resolve it into a :class:`RunPlan`.

    Parameters
    ----------
    scenario : Scenario
        Output of :func:`orchestrator.schema.load_scenario`.
    source : str
        Scenario file (for messages).
    paths : dict of str to Path
        Instance -> FMU file.
    mds : dict of str to ModelDescription or None
        Instance -> modelDescription (None when unreadable; its problem is in load_problems).
    load_problems : list of Problem, optional
        Problems met while reading the FMUs; reported together with the others.

    Returns
    -------
    RunPlan

    Raises
    ------
    ScenarioError
        With every problem found, each with its YAML path.
    """
    c = Checker(scenario, mds)
    c.problems.extend(load_problems or [])
    links, connected = _check_connections(c)
    pre_init, init = _check_instances(c, connected)
    _check_once_per_process(c, paths)
    order = _check_order(c)
    step = _base_step(c)
    n_steps, multiples = _check_time(c, step)
    events = _check_events(c, step, n_steps, connected)
    record, metrics = _check_signals(c, connected)
    stop_when = _check_stop_conditions(c)
    _check_memory(c, n_steps, scenario.run.record.decimation, record, metrics, links)
    if c.problems:
        raise ScenarioError(source, sorted(c.problems, key=_rank))
    config = MasterConfig(
        start_time=scenario.run.start_time, step_size=step, n_steps=n_steps, order=order,
        scheme=scenario.system.coupling.scheme, links=tuple(links), multiples=multiples,
        pre_init=tuple(pre_init), init=tuple(init), events=tuple(events),
        stop_when=tuple(stop_when))
    fmus = tuple(FmuInfo(inst, str(paths[inst]), md.modelName or "", md.guid or "",
                         md.coSimulation.modelIdentifier, scenario.system.instances[inst].logging,
                         md.generationTool or "")
                 for inst, md in mds.items() if md is not None)
    return RunPlan(
        name=scenario.name or "scenario", source=source, fmus=fmus, master=config,
        record=tuple(record), decimation=scenario.run.record.decimation, metric_signals=metrics,
        settling_band=scenario.metrics.settling_band, report=scenario.report_name,
        report_options=report_problems(scenario)[2], output=scenario.run.output,
        parameter_starts={f"{inst}.{v.name}": str(v.start) for inst, md in mds.items()
                          if md is not None for v in md.modelVariables
                          if v.causality == "parameter" and v.start is not None},
        warnings=tuple(c.warnings))
