"""FMI cross-check artefacts of the built FMUs: ``<Model>_in.csv``, ``<Model>_ref.csv``, ``<Model>_ref.opt``.

Layout and formats follow the FMI cross-check rules (modelica/fmi-cross-check): one folder per
model, input and reference CSV with ``time`` first and quoted names, ``_ref.opt`` with StartTime,
StopTime, StepSize and RelTol. The reference is what fmpy's own master (``fmpy.simulate_fmu``)
computes from ``_in.csv`` on the communication grid, so any importer can reproduce it with
``fmpy simulate <Model>.fmu --input-file <Model>_in.csv --stop-time ... --output-interval ...``.

Inputs are smooth signals sampled on the communication grid (no events), so linear interpolation
and zero-order hold give the same values at the communication points. Outputs that are wall-clock
measurements (the controller's ``solve_time``) are left out of the reference.

Simulations run in a fresh interpreter each (pythonfmu FMUs live in the host interpreter).
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Nominal trim of the benchmark vehicle (fin, cavitator) [rad], as in tests/fmu/test_plant_fmu.py.
_TRIM_F, _TRIM_C = 0.09933, 0.03214


class CrossCheckError(RuntimeError):
    """A cross-check artefact could not be produced; the message names the model and why."""


@dataclass(frozen=True)
class CrossCheckCase:
    """One model's cross-check experiment.

    Attributes
    ----------
    model : str
        modelIdentifier; the FMU is ``<model>.fmu`` in the build folder.
    stop_time, step_size : float
        Experiment [s]; the stop time is a whole number of steps.
    signals : dict
        Input name -> function of time [s] giving its value; inputs not listed keep their start
        value (written to ``_in.csv`` too).
    exclude : tuple of str
        Outputs left out of the reference (not reproducible, e.g. wall-clock times).
    rel_tol : float
        RelTol written to ``_ref.opt``.
    """

    model: str
    stop_time: float
    step_size: float
    signals: dict = field(default_factory=dict)
    exclude: tuple = ()
    rel_tol: float = 1e-4


CASES = (
    CrossCheckCase(
        "SupercavPlant", stop_time=0.6, step_size=0.008,  # open loop: bounded, includes planing
        signals={
            "delta_f": lambda t: _TRIM_F + 0.01 * math.sin(2 * math.pi * t / 0.8),
            "delta_c": lambda t: _TRIM_C + 0.005 * math.sin(2 * math.pi * t / 0.5),
        }),
    CrossCheckCase(
        "QMMController", stop_time=0.4, step_size=0.008,
        signals={
            "z": lambda t: 0.05 * (1.0 - math.cos(math.pi * t / 0.4)),
            "w": lambda t: 0.05 * math.pi / 0.4 * math.sin(math.pi * t / 0.4),
            "theta": lambda t: 0.0,
            "q": lambda t: 0.0,
            "z_ref": lambda t: 1.0,
        },
        exclude=("solve_time",)),
)


def write_csv(path: Path, names: list, columns: list) -> None:
    """Write columns as CSV: quoted header, full-precision numbers (integers as integers)."""
    lines = [",".join(f'"{n}"' for n in names)]
    for row in zip(*columns):
        lines.append(",".join(_fmt(v) for v in row))
    Path(path).write_text("\n".join(lines) + "\n")


def _fmt(value) -> str:
    if isinstance(value, (bool, int)) or (hasattr(value, "dtype") and value.dtype.kind in "biu"):
        return str(int(value))
    return repr(float(value))


def read_csv(path: Path) -> tuple[list, list]:
    """Read a cross-check CSV: (names, rows of floats)."""
    text = Path(path).read_text().splitlines()
    names = [n.strip().strip('"') for n in text[0].split(",")]
    rows = [[float(v) for v in line.split(",")] for line in text[1:] if line.strip()]
    return names, rows


def _grid(case: CrossCheckCase) -> list:
    n = round(case.stop_time / case.step_size)
    if not math.isclose(n * case.step_size, case.stop_time, rel_tol=1e-12):
        raise CrossCheckError(f"{case.model}: stop time {case.stop_time} is not a multiple of {case.step_size}")
    return [k * case.step_size for k in range(n + 1)]


def _variables(fmu: Path) -> tuple[list, list, dict]:
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    return inputs, outputs, {v.name: v for v in md.modelVariables}


_SIMULATE = r"""
import json, sys
import numpy as np
from fmpy import simulate_fmu
from buildtools.crosscheck import read_csv, write_csv
fmu, in_csv, out_csv, stop, h, outputs = sys.argv[1:7]
outputs = json.loads(outputs)
names, rows = read_csv(in_csv)
signals = np.array([tuple(r) for r in rows], dtype=[(n, np.float64) for n in names])
res = simulate_fmu(fmu, start_time=0.0, stop_time=float(stop), step_size=float(h),
                   output_interval=float(h), input=signals, output=outputs)
write_csv(out_csv, ["time"] + outputs, [res["time"]] + [res[n] for n in outputs])
"""


def simulate(fmu: Path, in_csv: Path, out_csv: Path, case: CrossCheckCase, outputs: list) -> None:
    """Run fmpy's master on ``fmu`` with ``in_csv`` in a fresh interpreter; write ``out_csv``."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [env.get("PYTHONPATH")] if p])
    proc = subprocess.run(
        [sys.executable, "-c", _SIMULATE, str(fmu), str(in_csv), str(out_csv),
         repr(case.stop_time), repr(case.step_size), json.dumps(outputs)],
        capture_output=True, text=True, timeout=900, cwd=ROOT, env=env)
    if proc.returncode != 0 or not out_csv.is_file():
        raise CrossCheckError(f"{case.model}: reference simulation failed ({proc.returncode}):\n"
                              f"{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")


def _start(var) -> float:
    return float(var.start) if var.start is not None else 0.0


def write_case(fmu: Path, case: CrossCheckCase, folder: Path) -> Path:
    """Write the three artefacts of ``case`` for ``fmu`` into ``folder``; return the folder."""
    inputs, outputs, by_name = _variables(fmu)
    unknown = sorted(set(case.signals) - {v.name for v in inputs})
    if unknown:
        raise CrossCheckError(f"{case.model}: signals for non-inputs {unknown}")
    folder.mkdir(parents=True, exist_ok=True)
    times = _grid(case)
    names = ["time"] + [v.name for v in inputs]
    columns = [times] + [[case.signals[v.name](t) if v.name in case.signals else _start(v)
                          for t in times] for v in inputs]
    in_csv = folder / f"{case.model}_in.csv"
    write_csv(in_csv, names, columns)
    kept = [n for n in outputs if n not in case.exclude and by_name[n].type in ("Real", "Integer", "Boolean")]
    simulate(fmu, in_csv, folder / f"{case.model}_ref.csv", case, kept)
    (folder / f"{case.model}_ref.opt").write_text(
        f"StartTime, 0.0\nStopTime, {case.stop_time!r}\nStepSize, {case.step_size!r}\n"
        f"RelTol, {case.rel_tol!r}\n")
    (folder / "ReadMe.txt").write_text(
        f"{case.model}: FMI 2.0 Co-Simulation, linux64 (win64 binary unshimmed, see docs/fmi-import.md).\n"
        f"Reference computed by fmpy.simulate_fmu from {case.model}_in.csv on the communication grid\n"
        f"(step {case.step_size} s, inputs applied at each communication point).\n"
        + (f"Left out of the reference (wall-clock, not reproducible): {', '.join(case.exclude)}.\n"
           if case.exclude else ""))
    return folder


def write_crosscheck(fmu_dir: Path, out_dir: Path, cases=CASES) -> list:
    """Write the cross-check artefacts of every case whose FMU is in ``fmu_dir``."""
    done = []
    for case in cases:
        fmu = Path(fmu_dir) / f"{case.model}.fmu"
        if not fmu.is_file():
            raise CrossCheckError(f"{case.model}: {fmu} not found")
        done.append(write_case(fmu, case, Path(out_dir) / case.model))
    return done
