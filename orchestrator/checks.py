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
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import Problem, ScenarioError
from .plan import (STEP_TOL, Assignment, FmuInfo, Link, MasterConfig, RunPlan, StopWhen, TimedEvent,
                   Value, VarRef, convert_value, steps_of)
from .reports import report_class
from .schema import Scenario, report_problems, suggest

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription, ModelVariable

#: Base step used when neither the scenario nor any FMU's DefaultExperiment gives one [s].
DEFAULT_STEP = 0.008
#: Most base steps of one run (a bound on its time; 10 h at 1 ms is 3.6e7 steps).
MAX_STEPS = 100_000_000
#: Most values the recorders may record (8 bytes each: 8 GB). They stream their rows to a spool
#: file in the output folder (memory stays flat), so this bounds disk, not memory: 10 h at 8 ms
#: with the full recording of the shipped scenarios (about 1.9e8 values) fits.
MAX_RECORDED_VALUES = 1_000_000_000
_TYPES = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
          "String": "String"}
_SECTIONS = ("system.instances", "system.connections", "system.coupling", "run.start_time",
             "run.stop_time", "run.step_size", "run.events", "run.record", "metrics", "report")


def _rank(problem: Problem) -> int:
    """Position of a problem's section in the file (problems are reported in file order)."""
    return next((i for i, s in enumerate(_SECTIONS) if problem.path.startswith(s)),
                len(_SECTIONS))


class _Checker:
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
        vtype = _TYPES.get(var.type)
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


def _check_instances(c: _Checker, connected: dict[str, int]) -> tuple[list[Assignment],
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


def _check_connections(c: _Checker) -> tuple[list[Link], dict[str, int]]:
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


def _check_once_per_process(c: _Checker, paths: dict[str, Path]) -> None:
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


def _check_order(c: _Checker) -> tuple[str, ...]:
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


def _base_step(c: _Checker) -> float:
    """run.step_size, else the FMUs' common DefaultExperiment stepSize, else 0.008 s."""
    run = c.scenario.run
    if run.step_size is not None:
        return run.step_size
    declared = {}
    for inst, md in c.mds.items():
        de = md.defaultExperiment if md else None
        if de is not None and de.stepSize is not None:
            declared[inst] = float(de.stepSize)
    bad = {k: v for k, v in declared.items() if not (math.isfinite(v) and v > 0)}
    if bad:
        c.fail("run.step_size", f"the default experiment of {', '.join(bad)} has no usable "
                                "stepSize; set run.step_size")
        return DEFAULT_STEP
    values = sorted(set(declared.values()))
    if not values:
        return DEFAULT_STEP
    if values[-1] - values[0] > STEP_TOL * values[0]:
        listed = ", ".join(f"{k}: {v:g} s" for k, v in declared.items())
        c.fail("run.step_size", f"the FMUs' default experiments disagree ({listed}); set "
                                "run.step_size")
    return values[0]


def _check_time(c: _Checker, step: float) -> tuple[int, dict[str, int]]:
    """Time span and per-instance steps as integer step counts; returns (n_steps, multiples).

    Refused: a span that is not a whole number of steps, zero steps (``stop_time: 1e-9``,
    ``step_size: 1e300``), more than :data:`MAX_STEPS` steps, spans and ratios that overflow.
    """
    run = c.scenario.run
    n_steps = 0
    duration = run.stop_time - run.start_time
    if not math.isfinite(duration):
        c.fail("run.stop_time", f"the run from {run.start_time:g} s to {run.stop_time:g} s is "
                                "too long to compute (the span overflows)")
    elif duration <= 0:
        c.fail("run.stop_time", f"stop_time {run.stop_time:g} s must be after start_time "
                                f"{run.start_time:g} s")
    elif not duration / step <= MAX_STEPS + 0.5:
        c.fail("run.stop_time", f"the run ({duration:g} s) has {duration / step:.4g} steps of "
                                f"{step:g} s, more than the limit of {MAX_STEPS}; use a shorter "
                                "run or a larger step_size")
    elif duration / step < 1.0 - STEP_TOL:
        c.fail("run.stop_time", f"the run ({duration:g} s) is shorter than one step of {step:g} "
                                "s: nothing would be simulated; use a longer run or a smaller "
                                "step_size")
    else:
        n = steps_of(duration, step)
        if n is None:
            lo = math.floor(duration / step) * step + run.start_time
            c.fail("run.stop_time", f"the run ({duration:g} s) is not an integer multiple of the "
                                    f"step {step:g} s ({duration / step:.4f} steps); use stop_time "
                                    f"{lo:g} or {lo + step:g}")
        else:
            n_steps = n
    multiples: dict[str, int] = {}
    for inst, spec in c.scenario.system.instances.items():
        if spec.step_size is None:
            continue
        path = f"system.instances.{inst}.step_size"
        m = steps_of(spec.step_size, step)
        if m is None or m < 1:
            c.fail(path, f"{spec.step_size:g} s is not an integer multiple of the base step "
                         f"{step:g} s")
        elif n_steps and n_steps % m:
            c.fail(path, f"the run ({n_steps} base steps) is not a whole number of this "
                         f"instance's steps ({m} base steps each)")
        else:
            multiples[inst] = m
    return n_steps, multiples


def _event_step(time: float, start: float, step: float) -> int | None:
    """k of the first point t_k >= ``time`` (within STEP_TOL), None when it overflows."""
    ratio = (time - start) / step
    if not math.isfinite(ratio) or abs(ratio) > 2.0 * MAX_STEPS:
        return None
    return math.ceil(ratio - STEP_TOL)


def _check_events(c: _Checker, step: float, n_steps: int,
                  connected: dict[str, int]) -> list[TimedEvent]:
    """Timed events: time range, grid (warning when off it), settable targets."""
    run = c.scenario.run
    events: list[TimedEvent] = []
    for i, ev in enumerate(run.events):
        path = f"run.events[{i}]"
        k = _event_step(ev.time, run.start_time, step)
        if k is None:
            c.fail(f"{path}.time", f"{ev.time:g} s is far outside the run [{run.start_time:g}, "
                                   f"{run.stop_time:g}] s: never applied")
            k = 0
        elif ev.time < run.start_time - STEP_TOL * step:
            c.fail(f"{path}.time", f"{ev.time:g} s is before start_time {run.start_time:g} s")
        elif n_steps and k >= n_steps:
            c.fail(f"{path}.time", f"{ev.time:g} s is at or after the last step's start "
                                   f"({run.start_time + (n_steps - 1) * step:g} s): never applied")
        elif abs(run.start_time + k * step - ev.time) > STEP_TOL * step:
            c.warnings.append(f"{path}: time {ev.time:g} s is off the {step:g} s grid, applied "
                              f"at t = {run.start_time + k * step:g} s")
        assignments = []
        for key, raw in ev.set.items():
            vpath = f"{path}.set.{key}"
            found = c.lookup(vpath, key)
            if found is None:
                continue
            var, ref = found
            if var.causality == "input" and key in connected:
                c.fail(vpath, f"{key} is driven by system.connections[{connected[key]}]; an event "
                              "cannot override it")
                continue
            if var.causality == "parameter" and var.variability != "tunable":
                c.fail(vpath, f"{key} has variability {var.variability}: only tunable parameters "
                              f"change during a run; set it in system.instances.{ref.instance}"
                              ".parameters")
                continue
            if var.causality not in ("input", "parameter"):
                c.fail(vpath, f"{key} has causality {var.causality}; events set inputs or tunable "
                              "parameters")
                continue
            value = c.value(vpath, ref, raw, var)
            if value is not None:
                assignments.append(Assignment(ref, value))
        events.append(TimedEvent(max(k, 0), ev.time, tuple(assignments)))
    return sorted(events, key=lambda e: e.step)


def recorded_values(n_steps: int, decimation: int, record: int, metrics: int) -> int:
    """Values the two recorders hold for a run: ``result.csv``'s ``record`` columns every
    ``decimation``-th point, the metrics recorder's ``metrics`` columns at every point."""
    return (n_steps // decimation + 2) * record + (n_steps + 2) * metrics


def _check_memory(c: _Checker, n_steps: int, decimation: int, record: list[VarRef],
                  metrics: dict[str, VarRef], links: list[Link]) -> None:
    """The recorders spool their rows to disk: refuse a run whose rows would exceed
    :data:`MAX_RECORDED_VALUES` (the limit says how to fit: decimation, fewer signals)."""
    refs = set(metrics.values())
    refs |= {lk.target for lk in links if lk.source in refs}   # the applied inputs
    need = recorded_values(n_steps, decimation, len(record), len(refs))
    if need > MAX_RECORDED_VALUES:
        c.fail("run.stop_time", f"the run would record {need:.3g} values ({n_steps} steps, "
                                f"{len(record)} signals every {decimation} point(s), {len(refs)} "
                                f"metric signals every point), more than the limit of "
                                f"{MAX_RECORDED_VALUES:.3g} ({MAX_RECORDED_VALUES * 8 >> 20} MiB of "
                                "spool in the output folder); "
                                "shorten the run, record fewer signals or raise "
                                "run.record.decimation")


def _check_stop_conditions(c: _Checker) -> list[StopWhen]:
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


def _check_signals(c: _Checker, connected: dict[str, int]) -> tuple[list[VarRef],
                                                                     dict[str, VarRef]]:
    """Recorded signals (default: outputs + unconnected inputs) and the metrics signals."""
    record: list[VarRef] = []
    spec = c.scenario.run.record
    if spec.signals is None:
        for inst, table in c.vars.items():
            for kind in ("output", "input"):
                record.extend(VarRef(inst, v.name, int(v.valueReference), _TYPES[v.type])
                              for v in (table or {}).values()
                              if v.causality == kind and _TYPES.get(v.type, "String") != "String"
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
                metrics[role] = VarRef(inst, name, int(var.valueReference), _TYPES[var.type])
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
    c = _Checker(scenario, mds)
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
