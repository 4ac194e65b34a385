"""Instructions per controller sample and per co-simulation step (callgrind): figures the load
does not move (issue 15).

On a shared machine the wall-time figures of ``bench_step.py`` move with whatever else runs
(its unit, one 16x16 eigvalsh, ranged 19-35 us within one series on the project VM). The
instruction count of the same work does not: this bench runs the work under valgrind's
callgrind with collection switched on only around it (a two-line helper compiled here against
``valgrind/callgrind.h``, ``CALLGRIND_TOGGLE_COLLECT``) and prints instructions per sample or
step:

* ``controller``: the default controller's ``step`` (as ``bench_step.controller_step``: the
  FMU's controller on the paper 1 m step against the plant core), the mean over ``--samples``
  samples (default 1250: the 10 s of the paper step, its transition and the hold after it),
  the first 20 not counted (their one-time imports and caches);
* ``loop``: ``Master._loop`` of ``orchestrate.py``'s run of ``scenarios/paper_nominal.yaml``
  (``--no-plots``, in process through ``orchestrator.runner.run``), per step;
* ``controller-doStep``, ``plant-doStep``, ``get``, ``set``: the same run, counting only that
  part of the loop (both FMUs' doStep through the master, every fmi2Get*/fmi2Set* call).

``--tree DIR --fmu-dir DIR`` measures another checkout (its sources, its FMUs) with this
bench: run it once per tree for a before/after. Needs valgrind with its headers and a C
compiler (Debian: ``valgrind``, ``gcc``); about a minute per figure, two run at a time.

Usage::

    .venv/bin/python bench/bench_instructions.py [--tree .] [--fmu-dir build/fmus]
        [--samples 1250] [--only controller,loop,get]
"""
from __future__ import annotations

import argparse
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ("controller", "loop", "controller-doStep", "plant-doStep", "get", "set")
WARMUP = 20

_TOGGLE_C = "#include <valgrind/callgrind.h>\nvoid cg_toggle(void) { CALLGRIND_TOGGLE_COLLECT; }\n"

#: The child: ``python -c CHILD tree fmu_dir figure samples toggle_lib`` (runs under callgrind).
CHILD = r'''
import ctypes, sys, tempfile
from pathlib import Path
tree, fmu_dir, what, samples, lib = sys.argv[1:6]
sys.path[:0] = [tree, tree + "/fmu_controller", tree + "/fmu_plant"]
tog = ctypes.CDLL(lib).cg_toggle
if what == "controller":
    import numpy as np
    from scv_plant import PlantSimulator, VehicleParams
    from scv_qmm import ControllerSettings
    from scv_qmm.factory import make_controller
    ctl = make_controller(ControllerSettings())
    plant = PlantSimulator(VehicleParams(k_Rc=1.0), x0=(0.0, 0.0, 0.0, 0.0), dt=0.0005)
    for k in range(int(samples)):
        x = np.asarray(plant.x, dtype=float)
        on = k >= WARMUP
        if on: tog()
        r = ctl.step(k * 0.008, x, 1.0)
        if on: tog()
        plant.step(u=(float(r.u[0]), float(r.u[1])), h=0.008)
    print("UNITS", int(samples) - WARMUP)
    raise SystemExit(0)
from orchestrator import fmu, master
from orchestrator.runner import RunOptions, run

def counted(f):
    def g(*a, **k):
        tog()
        try:
            return f(*a, **k)
        finally:
            tog()
    return g

if what == "loop":
    master.Master._loop = counted(master.Master._loop)
elif what.endswith("-doStep"):
    name, plain = what[:-len("-doStep")], fmu.FmpySlave.do_step
    fmu.FmpySlave.do_step = lambda self, t, h: (counted(plain) if self.name == name
                                                else plain)(self, t, h)
else:
    raw, kind = fmu.FmpySlave._raw, what.capitalize()
    fmu.FmpySlave._raw = lambda self, function, *a: (counted(raw(self, function, *a))
                                                     if function == kind
                                                     else raw(self, function, *a))
out = Path(tempfile.mkdtemp(prefix="bench-instr-"))
report = run(RunOptions(scenario=Path(tree) / "scenarios" / "paper_nominal.yaml", out=out / "r",
                        force=True, plots=False, fmu_dir=Path(fmu_dir)))
print("UNITS", report.summary["run"]["steps_done"])
'''.replace("WARMUP", str(WARMUP))


def numpy_version() -> str:
    """The numpy of the interpreter the children run (this one), without importing it here."""
    from importlib.metadata import version
    return version("numpy")


def toggle_library(where: Path) -> Path:
    """Compile the callgrind toggle helper into ``where``; RuntimeError if it cannot."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise RuntimeError("no C compiler (cc) found")
    src, lib = where / "cgtoggle.c", where / "cgtoggle.so"
    src.write_text(_TOGGLE_C)
    proc = subprocess.run([cc, "-O2", "-fPIC", "-shared", "-o", str(lib), str(src)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"cannot build the callgrind helper (valgrind headers installed?):"
                           f"\n{proc.stderr.strip()}")
    return lib


def count(tree: Path, fmu_dir: Path, what: str, samples: int, lib: Path, tmp: Path) -> float:
    """Instructions per sample (controller) or per step (the rest) of one figure."""
    out = tmp / f"cg.{what}.out"
    env = {**os.environ, "PYTHONHASHSEED": "0", "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.run(["valgrind", "--tool=callgrind", "--collect-atstart=no",
                           f"--callgrind-out-file={out}", sys.executable, "-c", CHILD,
                           str(tree), str(fmu_dir), what, str(samples), str(lib)],
                          capture_output=True, text=True, env=env, cwd=tree)
    collected = re.search(r"Collected\s*:\s*(\d+)", proc.stderr)
    units = re.search(r"^UNITS (\d+)", proc.stdout, re.M)
    if proc.returncode != 0 or not collected or not units:
        raise RuntimeError(f"{what}: the callgrind run failed:\n{proc.stderr[-2000:]}")
    return int(collected.group(1)) / int(units.group(1))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tree", type=Path, default=ROOT)
    p.add_argument("--fmu-dir", type=Path, default=None, help="default: TREE/build/fmus")
    p.add_argument("--samples", type=int, default=1250)
    p.add_argument("--only", default=",".join(FIGURES),
                   help=f"comma-separated figures of {', '.join(FIGURES)}")
    args = p.parse_args(argv)
    tree = args.tree.resolve()
    fmu_dir = (args.fmu_dir or tree / "build" / "fmus").resolve()
    figures = [f.strip() for f in args.only.split(",") if f.strip()]
    unknown = sorted(set(figures) - set(FIGURES))
    if unknown:
        p.error(f"unknown figure(s) {', '.join(unknown)}; known: {', '.join(FIGURES)}")
    if not shutil.which("valgrind"):
        print("bench_instructions: valgrind is not installed (Debian: apt install valgrind)",
              file=sys.stderr)
        return 2
    if figures != ["controller"] and not (fmu_dir / "QMMController.fmu").is_file():
        print(f"bench_instructions: no FMUs in {fmu_dir} (build_fmus.py --out {fmu_dir})",
              file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="bench-instr-") as tmp:
        try:
            lib = toggle_library(Path(tmp))
            with ThreadPoolExecutor(2) as pool:
                res = dict(zip(figures, pool.map(
                    lambda f: count(tree, fmu_dir, f, args.samples, lib, Path(tmp)), figures)))
        except RuntimeError as exc:
            print(f"bench_instructions: {exc}", file=sys.stderr)
            return 1
    vg = subprocess.run(["valgrind", "--version"], capture_output=True, text=True).stdout.strip()
    print(f"tree {tree}, FMUs {fmu_dir}; callgrind instructions (Ir); {platform.machine()}, "
          f"Python {platform.python_version()}, numpy {numpy_version()}, {vg} (the counts "
          "depend on these versions, not on the load)")
    for f, v in res.items():
        per = "per controller sample" if f == "controller" else "per co-simulation step"
        print(f"  {f:18s} {v / 1e3:9.1f}k {per}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
