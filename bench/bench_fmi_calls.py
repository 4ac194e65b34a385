"""Cost of the FMI calls a master makes per co-simulation step, one call at a time, in units.

The master of ``orchestrate.py`` makes, per step of ``scenarios/paper_nominal.yaml``, five get
calls and two set calls (docs/orchestrator.md, *The loop's data movement*) besides the two
doSteps. This bench times those calls alone on the built FMUs, made as the master makes them
(``orchestrator.fmu.FmpySlave.reader``/``writer``: ctypes handles without ``argtypes``,
straight into preallocated arrays) and, as the baseline in the same run, through fmpy's own
ctypes handles (``argtypes`` declared, the master's calls until 2026-12-18): each call
``--number`` times in a row, the best of ``--repeat`` batches, so the figure is the call's
cost without the other processes of a shared machine (the best batch) and without the cache
misses of a real loop, where the FMUs' own work between the calls evicts it (bench_step.py
shows the calls in the loop). Unit: one 16x16 ``np.linalg.eigvalsh`` timed in this process
(the unit of bench_step.py), in wall clock and in thread CPU time (the steadier of the two
on a loaded machine).

Printed per FMU: fmi2GetReal of all its Real outputs (plus the unconnected inputs the
recorder reads, for the controller: read once per step, after its doStep), fmi2GetInteger /
fmi2GetBoolean of one value, fmi2SetReal of its connected inputs, and the sum per step.

Usage::

    .venv/bin/python bench/bench_fmi_calls.py [--fmu-dir build/fmus] [--number 2000] [--repeat 7]
"""
from __future__ import annotations

import argparse
import shutil
import sys
import time
import timeit
from ctypes import POINTER, c_double, c_int
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_step import _load, measure_unit  # noqa: E402
from fmpy.fmi2 import fmi2ValueReference  # noqa: E402

#: (FMU, calls per step): (label, FMI type, variable names, direction)
CALLS = {
    "SupercavPlant": [
        ("get Real (12 outputs)", "Real",
         ("z", "w", "theta", "q", "F_p", "pi1", "pi3", "h_imm", "alpha", "Delta", "Rc", "dRc"),
         "Get"),
        ("get Integer (contact)", "Integer", ("contact",), "Get"),
        ("set Real (delta_f, delta_c)", "Real", ("delta_f", "delta_c"), "Set"),
    ],
    "QMMController": [
        ("get Real (11: outputs, z_ref, pi*_in)", "Real",
         ("delta_f", "delta_c", "gamma", "solve_time", "z_ref_applied", "pi1", "pi3",
          "aug_level", "z_ref", "pi1_in", "pi3_in"), "Get"),
        ("get Integer (status)", "Integer", ("status",), "Get"),
        ("get Boolean (governed)", "Boolean", ("governed",), "Get"),
        ("set Real (z, w, theta, q)", "Real", ("z", "w", "theta", "q"), "Set"),
    ],
}


def time_calls(fmu_dir: Path, number: int, repeat: int
               ) -> dict[str, list[tuple[str, float, float, float]]]:
    """Best per-call wall and thread CPU time [s] of each call of :data:`CALLS` as the master
    makes it, and the wall time through fmpy's handle, per FMU."""
    import tempfile

    from fmpy import extract, read_model_description

    from orchestrator.fmu import FmpySlave
    from orchestrator.plan import FmuInfo
    out: dict[str, list[tuple[str, float, float, float]]] = {}
    for model, calls in CALLS.items():
        path = fmu_dir / f"{model}.fmu"
        md = read_model_description(str(path))
        refs = {v.name: v.valueReference for v in md.modelVariables}
        unzipped = extract(str(path), unzipdir=tempfile.mkdtemp(prefix="bench-fmi-"))
        slave = FmpySlave(FmuInfo(model, str(path), md.modelName, md.guid,
                                  md.coSimulation.modelIdentifier, logging=False), unzipped)
        slave.setup_experiment(0.0, None)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        slave.do_step(0.0, 0.008)
        fmu = slave._fmu
        rows = []
        for label, vtype, names, direction in calls:
            n = len(names)
            vr_list = [refs[x] for x in names]
            buf = np.zeros(n, dtype=np.float64 if vtype == "Real" else np.intc)
            if direction == "Set":
                buf[:] = slave.get(vtype, vr_list)
            call = (slave.reader if direction == "Get" else slave.writer)(vtype, vr_list, buf)
            call()
            vrs = (fmi2ValueReference * n)(*vr_list)       # the baseline: fmpy's handle
            ptr = buf.ctypes.data_as(POINTER(c_double if vtype == "Real" else c_int))
            fun = getattr(fmu.dll, f"fmi2{direction}{vtype}")
            assert fun(fmu.component, vrs, n, ptr) == 0, f"{model}: {label} failed"

            def old(fun=fun, comp=fmu.component, vrs=vrs, n=n, ptr=ptr):
                fun(comp, vrs, n, ptr)
            best = min(timeit.repeat(call, number=number, repeat=repeat)) / number
            best_cpu = min(timeit.repeat(call, timer=time.thread_time, number=number,
                                         repeat=repeat)) / number
            best_old = min(timeit.repeat(old, number=number, repeat=repeat)) / number
            rows.append((label, best, best_cpu, best_old))
        out[model] = rows
        slave.terminate()
        slave.free()
        shutil.rmtree(unzipped, ignore_errors=True)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fmu-dir", type=Path, default=ROOT / "build" / "fmus")
    p.add_argument("--number", type=int, default=2000)
    p.add_argument("--repeat", type=int, default=7)
    args = p.parse_args(argv)
    load0 = _load()
    units, cpu_units = measure_unit(), measure_unit(clock=time.thread_time)
    res = time_calls(args.fmu_dir, args.number, args.repeat)
    units += measure_unit()
    cpu_units += measure_unit(clock=time.thread_time)
    unit, cpu_unit = float(np.median(units)), float(np.median(cpu_units))
    print(f"FMUs {args.fmu_dir}; load average {load0} at start, "
          f"{_load()} at end; unit {unit * 1e6:.2f} us wall, "
          f"{cpu_unit * 1e6:.2f} us thread CPU")
    total = total_cpu = total_old = 0.0
    print(f"  {'':14s} {'':40s} {'as the master calls':>28s}; CPU units; fmpy's handle")
    for model, rows in res.items():
        for label, sec, cpu, sec_old in rows:
            total, total_cpu, total_old = total + sec, total_cpu + cpu, total_old + sec_old
            print(f"  {model:14s} {label:40s} {sec / unit:6.3f} units = {sec * 1e6:6.2f} us"
                  f" wall; {cpu / cpu_unit:6.3f}; {sec_old * 1e6:6.2f} us wall")
    print(f"  the master's 5 gets + 2 sets per step: {total / unit:.2f} units = "
          f"{total * 1e6:.1f} us wall, {total_cpu / cpu_unit:.2f} CPU units = "
          f"{total_cpu * 1e6:.1f} us thread CPU (best batches); through fmpy's handles "
          f"{total_old * 1e6:.1f} us wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
