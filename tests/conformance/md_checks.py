"""modelDescription checks: what an importer reads before it loads a binary (no FMU is loaded).

Each function takes a :class:`model.FmuFile` and returns a :class:`levels.Result` whose reason
names the variable, attribute and line. :data:`CHECKS` tags each with its level and section.
"""
from __future__ import annotations

import math

from levels import Check, Level, failed, from_problems, passed, skipped
from model import INITIAL, LEGAL, experiment, platform_binary

R, REC, H = Level.required, Level.recommended, Level.house


def fmi2_cosimulation(fmu):
    problems = []
    if fmu.root.get("fmiVersion") != "2.0":
        problems.append(f'fmiVersion="{fmu.root.get("fmiVersion")}" (line {fmu.root.sourceline}), not "2.0"')
    if not fmu.root.get("guid"):
        problems.append(f"fmiModelDescription has no guid (line {fmu.root.sourceline})")
    if fmu.cs is None:
        problems.append("no CoSimulation element")
    elif not fmu.cs.get("modelIdentifier"):
        problems.append(f"CoSimulation (line {fmu.cs.sourceline}) has no modelIdentifier")
    return from_problems(problems, "FMI 2.0 Co-Simulation")


def binary_present(fmu):
    if fmu.cs is None or not fmu.cs.get("modelIdentifier"):
        return skipped("no CoSimulation modelIdentifier to look for")
    want = platform_binary(fmu.cs.get("modelIdentifier"))
    if want in fmu.names:
        return passed(want)
    others = sorted(n for n in fmu.names if n.startswith("binaries/") and not n.endswith("/"))
    return failed(f"{want} is missing from the FMU (binaries: {others or 'none'})")


def fmpy_validate(fmu):
    from fmpy.validation import validate_fmu

    return from_problems([f"fmpy validate: {p}" for p in validate_fmu(str(fmu.path))])


def causality_variability(fmu):
    problems = []
    for v in fmu.variables:
        if v.causality not in {c for cs in LEGAL.values() for c in cs}:
            problems.append(f'{v.where()}: causality="{v.causality}" is not an FMI 2.0 causality')
        elif v.variability not in LEGAL:
            problems.append(f'{v.where()}: variability="{v.variability}" is not an FMI 2.0 variability')
        elif v.causality not in LEGAL[v.variability]:
            shown = (f'variability="{v.variability}"' if "variability" in v.given
                     else 'no variability (default "continuous")')
            problems.append(f'{v.where()}: causality="{v.causality}" with {shown} is not allowed')
    return from_problems(problems)


def continuous_only_real(fmu):
    problems = []
    for v in fmu.variables:
        if v.variability == "continuous" and v.type not in (None, "Real"):
            how = "declares" if "variability" in v.given else "has no variability, and the default is"
            problems.append(f'{v.where()}: an {v.type} {how} variability="continuous" (only Real may be)')
    return from_problems(problems)


def initial_and_start(fmu):
    problems = []
    for v in fmu.variables:
        rule = INITIAL.get((v.causality, v.variability))
        if rule is None:
            continue  # an illegal combination: reported by causality_variability
        _, allowed = rule
        if "initial" in v.given and v.given["initial"] not in allowed:
            if not allowed:
                problems.append(f'{v.where()}: causality="{v.causality}" must not have an initial attribute')
                continue
            problems.append(f'{v.where()}: initial="{v.given["initial"]}" is not allowed for '
                            f'causality="{v.causality}", variability="{v.variability}"')
            continue
        needs_start = (v.initial in ("exact", "approx") or v.causality == "input") and v.type is not None
        if needs_start and v.start is None:
            why = "an input" if v.causality == "input" else f'initial="{v.initial}"'
            problems.append(f'{v.where()}: {why} needs a start value')
        if v.initial == "calculated" and v.start is not None:
            problems.append(f'{v.where()}: initial="calculated" must not have a start value')
        if v.causality == "independent" and v.start is not None:
            problems.append(f'{v.where()}: the independent variable must not have a start value')
    return from_problems(problems)


def start_within_bounds(fmu):
    problems = []
    for v in fmu.variables:
        if v.type not in ("Real", "Integer", "Enumeration"):
            continue
        lo, hi, start = (v.attrs.get(k) for k in ("min", "max", "start"))
        try:
            lo_f, hi_f = (float(x) if x is not None else None for x in (lo, hi))
            if lo_f is not None and hi_f is not None and lo_f > hi_f:
                problems.append(f"{v.where()}: min {lo} > max {hi}")
            if start is not None:
                s = float(start)
                if lo_f is not None and s < lo_f:
                    problems.append(f"{v.where()}: start {start} < min {lo}")
                if hi_f is not None and s > hi_f:
                    problems.append(f"{v.where()}: start {start} > max {hi}")
        except ValueError as exc:
            problems.append(f"{v.where()}: a number that does not parse ({exc})")
    return from_problems(problems)


def units_defined(fmu):
    problems = []
    for v in fmu.variables:
        if v.type != "Real":
            continue
        unit = fmu.unit(v)
        if unit and unit not in fmu.unit_names:
            problems.append(f'{v.where()}: unit="{unit}" is not in UnitDefinitions')
        shown = v.attrs.get("displayUnit")
        if shown and not unit:
            problems.append(f'{v.where()}: displayUnit="{shown}" without a unit')
    return from_problems(problems)


def value_references(fmu):
    """Every variable has an unsigned integer valueReference (equal ones are aliases, allowed)."""
    problems = []
    for v in fmu.variables:
        if v.vr is None:
            problems.append(f'{v.where()}: valueReference="{v.given.get("valueReference")}" is not an unsigned integer')
    return from_problems(problems)


def _index_list(text: str, where: str, problems: list) -> list:
    try:
        return [int(x) for x in text.split()]
    except ValueError:
        problems.append(f"{where}: indices that are not integers: {text!r}")
        return []


def outputs_and_initial_unknowns(fmu):
    problems = []
    outputs = {v.index for v in fmu.variables if v.causality == "output"}
    listed = [int(u.get("index", 0)) for u in fmu.unknowns("Outputs")]
    if set(listed) != outputs or len(listed) != len(set(listed)):
        problems.append(f"ModelStructure/Outputs lists {sorted(listed)}, the outputs are {sorted(outputs)}")
    expected = {v.index for v in fmu.variables
                if (v.causality == "output" and v.initial in ("approx", "calculated"))
                or v.causality == "calculatedParameter"}
    for u in fmu.unknowns("Derivatives"):
        der = fmu.by_index(int(u.get("index", 0)))
        state = fmu.by_index(int(der.attrs.get("derivative", 0))) if der and der.attrs.get("derivative") else None
        expected |= {x.index for x in (der, state) if x is not None and x.initial in ("approx", "calculated")}
    initial = {int(u.get("index", 0)) for u in fmu.unknowns("InitialUnknowns")}
    if initial != expected:
        name = lambda ids: sorted(fmu.by_index(i).name if fmu.by_index(i) else str(i) for i in ids)
        if expected - initial:
            problems.append(f"ModelStructure/InitialUnknowns misses {name(expected - initial)}")
        if initial - expected:
            problems.append(f"ModelStructure/InitialUnknowns lists {name(initial - expected)}, "
                            "which are not outputs/calculated parameters/states with initial approx or calculated")
    return from_problems(problems)


KINDS = {"dependent", "constant", "fixed", "tunable", "discrete"}


def dependencies(fmu):
    """dependencies / dependenciesKind (2.2.8): same length, kind needs dependencies, indices of
    existing variables in ascending order; absent dependencies means "depends on all knowns"."""
    problems = []
    for kind in ("Outputs", "Derivatives", "InitialUnknowns"):
        for u in fmu.unknowns(kind):
            where = f"{kind}/Unknown index={u.get('index')} (line {u.sourceline})"
            deps, kinds = u.get("dependencies"), u.get("dependenciesKind")
            if deps is None:
                if kinds is not None:
                    problems.append(f"{where}: dependenciesKind without dependencies")
                continue
            idx = _index_list(deps, where, problems)
            if kinds is not None and len(kinds.split()) != len(idx):
                problems.append(f"{where}: {len(idx)} dependencies ({deps!r}) but {len(kinds.split())} "
                                f"dependenciesKind ({kinds!r}); they must have the same number of elements")
            bad_kind = sorted(set((kinds or "").split()) - KINDS)
            if bad_kind:
                problems.append(f"{where}: dependenciesKind values {bad_kind} are not FMI 2.0 kinds")
            if any(fmu.by_index(i) is None for i in idx):
                problems.append(f"{where}: dependencies {idx} name a variable index that does not exist")
            if idx != sorted(set(idx)):
                problems.append(f"{where}: dependencies {idx} are not in ascending order without repeats")
    return from_problems(problems)


def initial_unknowns_sorted(fmu):
    """2.2.8: InitialUnknowns ordered by ScalarVariable index, no duplicates (the order of
    Outputs and Derivatives is the exporting tool's choice, so it is not checked)."""
    idx = [int(u.get("index", 0)) for u in fmu.unknowns("InitialUnknowns")]
    if idx != sorted(set(idx)):
        return failed(f"ModelStructure/InitialUnknowns indices {idx} are not in ascending order without duplicates")
    return passed()


def dependency_knowns(fmu):
    """2.2.8: the knowns a dependency may name. Outputs, Derivatives: inputs, continuous-time
    states, the independent variable (and tunable parameters, which the output function's
    arguments include; "dependencies of variables that are fixed ... are not shown").
    InitialUnknowns: inputs, initial="exact" variables, the independent variable. For CS,
    Derivatives are ignored unless providesDirectionalDerivative is true."""
    states = set()
    for u in fmu.unknowns("Derivatives"):
        der = fmu.by_index(int(u.get("index", 0)))
        if der is not None and str(der.attrs.get("derivative", "")).isdigit():
            states.add(int(der.attrs["derivative"]))
    kinds = ["Outputs", "InitialUnknowns"] + (["Derivatives"] if fmu.flag("providesDirectionalDerivative") else [])
    problems = []
    for kind in kinds:
        for u in fmu.unknowns(kind):
            for i in [int(x) for x in (u.get("dependencies") or "").split() if x.isdigit()]:
                known = fmu.by_index(i)
                if known is None:
                    continue  # reported by md.dependencies
                if kind == "InitialUnknowns":
                    ok = known.causality in ("input", "independent") or known.initial == "exact"
                    what = 'an input, an initial="exact" variable or the independent variable'
                else:
                    ok = known.causality in ("input", "independent") or i in states or (
                        known.causality == "parameter" and known.variability == "tunable")
                    what = "an input, a continuous-time state, a tunable parameter or the independent variable"
                if not ok:
                    problems.append(f"{kind}/Unknown index={u.get('index')} (line {u.sourceline}) depends on "
                                    f'{known.where()} ({known.causality}, {known.variability}), which is not {what}')
    return from_problems(problems)


def default_experiment_valid(fmu):
    de = fmu.root.find("DefaultExperiment")
    if de is None:
        return passed("no DefaultExperiment (optional): the importer chooses start, stop and step")
    problems, values = [], {}
    for key in ("startTime", "stopTime", "tolerance", "stepSize"):
        if de.get(key) is None:
            continue
        try:
            values[key] = float(de.get(key))
        except ValueError:
            problems.append(f'DefaultExperiment (line {de.sourceline}): {key}="{de.get(key)}" is not a number')
            continue
        if not math.isfinite(values[key]):
            problems.append(f"DefaultExperiment (line {de.sourceline}): {key} is not finite")
    for key in ("tolerance", "stepSize"):
        if key in values and not values[key] > 0:
            problems.append(f"DefaultExperiment (line {de.sourceline}): {key}={values[key]} must be > 0")
    if "stopTime" in values and values["stopTime"] <= values.get("startTime", 0.0):
        problems.append(f"DefaultExperiment (line {de.sourceline}): stopTime {values['stopTime']} "
                        f"is not after startTime {values.get('startTime', 0.0)}")
    e = experiment(fmu)
    absent = [k for k in ("startTime", "stopTime", "stepSize") if de.get(k) is None]
    note = f"absent {absent}: start {e['start']}, step {e['step']} chosen by the suite" if absent else ""
    return from_problems(problems, note)


def interface_units(fmu):
    missing = [v.where() for v in fmu.variables if v.type == "Real" and not fmu.unit(v)
               and v.causality in ("input", "output")]
    return from_problems([f"Real inputs/outputs without a unit: {', '.join(missing)}"] if missing else [])


def every_real_has_unit(fmu):
    missing = [v.where() for v in fmu.variables if v.type == "Real" and not fmu.unit(v)
               and v.causality != "independent"]
    return from_problems([f"Real variables without a unit: {', '.join(missing)}"] if missing else [])


def step_size_declared(fmu):
    e = experiment(fmu)
    if not e["step_given"]:
        line = f" (DefaultExperiment line {e['line']})" if e["line"] else " (no DefaultExperiment)"
        return failed(f"no DefaultExperiment stepSize{line}: the project's FMUs declare their base step")
    return passed(f"stepSize {e['step']}")


def value_references_increase(fmu):
    vrs = [(v.vr, v) for v in fmu.variables if v.vr is not None]
    bad = [f"{b.where()} has valueReference {vb} after {a.where()} with {va}"
           for (va, a), (vb, b) in zip(vrs, vrs[1:]) if vb <= va]
    return from_problems(bad)


def _c(id, level, section, title, run):
    return Check(id, level, section, title, run, "md")


CHECKS = [
    _c("md.fmi2_cs", R, "2.2.1, 4.3.1 fmiModelDescription, CoSimulation", "FMI 2.0 CS with guid and modelIdentifier", fmi2_cosimulation),
    _c("md.binary", R, "2.3 FMU distribution (binaries/linux64)", "a binary for this platform", binary_present),
    _c("md.fmpy_validate", R, "2.2 schema and rules (fmpy 0.3.32 validate)", "fmpy validate reports no problem", fmpy_validate),
    _c("md.causality_variability", R, "2.2.7 causality/variability combinations", "legal causality/variability", causality_variability),
    _c("md.continuous_only_real", R, "2.2.7 variability (default continuous)", "only Real variables are continuous", continuous_only_real),
    _c("md.initial_start", R, "2.2.7 initial and start", "initial allowed, start iff exact/approx", initial_and_start),
    _c("md.start_bounds", R, "2.2.7 type attributes (min <= start <= max)", "start values within min/max", start_within_bounds),
    _c("md.units_defined", R, "2.2.2 UnitDefinitions, 2.2.3 unit", "every unit used is defined", units_defined),
    _c("md.value_references", R, "2.2.7 valueReference", "every variable has a value reference", value_references),
    _c("md.outputs_initial_unknowns", R, "2.2.8 ModelStructure Outputs, InitialUnknowns", "Outputs and InitialUnknowns complete", outputs_and_initial_unknowns),
    _c("md.dependencies", R, "2.2.8 ModelStructure dependencies, dependenciesKind", "dependencies consistent", dependencies),
    _c("md.initial_unknowns_order", R, "2.2.8 ModelStructure InitialUnknowns (ordered by index)", "InitialUnknowns in index order", initial_unknowns_sorted),
    _c("md.default_experiment", R, "2.2.5 DefaultExperiment", "DefaultExperiment attributes valid", default_experiment_valid),
    _c("md.dependency_knowns", REC, "2.2.8 ModelStructure dependencies (which knowns)", "dependencies name only knowns", dependency_knowns),
    _c("md.interface_units", REC, "2.2.3 unit (optional)", "Real inputs and outputs declare a unit", interface_units),
    _c("md.every_real_unit", H, "house: a unit on every Real", "every Real variable has a unit", every_real_has_unit),
    _c("md.step_size", H, "house: DefaultExperiment stepSize declared", "the base step is declared", step_size_declared),
    _c("md.vr_increasing", H, "house: value references increase in ModelVariables order", "value references increase", value_references_increase),
]
