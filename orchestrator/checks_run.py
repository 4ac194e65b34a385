"""Checks of a scenario's run: the time grid, the events, the bounds on steps and recorded values.

Part of :mod:`orchestrator.checks` (which re-exports the limits below).
"""

from __future__ import annotations

import math

from .checker import Checker
from .plan import STEP_TOL, Assignment, Link, TimedEvent, VarRef, steps_of

#: Base step used when neither the scenario nor any FMU's DefaultExperiment gives one [s].
DEFAULT_STEP = 0.008
#: Most base steps of one run (a bound on its time; 10 h at 1 ms is 3.6e7 steps).
MAX_STEPS = 100_000_000
#: Most values the recorders may record (8 bytes each: 8 GB). They stream their rows to a spool
#: file in the output folder (memory stays flat), so this bounds disk, not memory: 10 h at 8 ms
#: with the full recording of the shipped scenarios (about 1.9e8 values) fits.
MAX_RECORDED_VALUES = 1_000_000_000

def _base_step(c: Checker) -> float:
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


def _check_time(c: Checker, step: float) -> tuple[int, dict[str, int]]:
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


def _check_events(c: Checker, step: float, n_steps: int,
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


def _check_memory(c: Checker, n_steps: int, decimation: int, record: list[VarRef],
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
