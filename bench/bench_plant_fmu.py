"""Benchmark: wall time of one 8 ms doStep of the built SupercavPlant FMU through fmpy.

Target (issue 2): median <= 0.1 ms on the 2-core reference machine. Prints, in one run and each
in a fresh interpreter (pythonfmu FMUs share the host's module cache):

* ``core``  : the plant core's step alone (the baseline: what the physics cost),
* ``fmu``   : fmpy ``fmi2DoStep`` of the FMU (hardened FMI layer + adapter + core),
* ``cycle`` : one full master cycle (setReal of both inputs, doStep, getReal of 12 outputs),

for two situations: ``cavity`` (trim, inside the cavity, state restored every 20 steps so the
open-loop unstable vehicle never drifts into contact) and ``kick`` (trim + a 1 deg cavitator kick
for 0.1 s, 0.4 s long, with planing contact in most steps).

Usage: ``.venv/bin/python bench/bench_plant_fmu.py [--fmu build/fmus/SupercavPlant.fmu] [--repeat N]``
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

COMMON = """
import json, sys, time
import numpy as np
H = 0.008
TRIM = (0.09933, 0.03214)
def useq(case, n):
    if case == "cavity":
        return [TRIM] * n
    return [(TRIM[0], TRIM[1] + (np.radians(1.0) if (k % 50) * H < 0.1 else 0.0)) for k in range(n)]
def stats(ts):
    ts = np.asarray(ts) * 1e6
    return {"median_us": float(np.median(ts)), "p90_us": float(np.percentile(ts, 90)),
            "p99_us": float(np.percentile(ts, 99)), "n": int(ts.size)}
"""

CORE = COMMON + """
sys.path.insert(0, sys.argv[1])
from scv_plant import PlantSimulator, VehicleParams
repeat = int(sys.argv[2]); out = {}
for case in ("cavity", "kick"):
    sim = PlantSimulator(VehicleParams(), x0=(0, 0, 0, 0), dt=0.0005)
    s0 = sim.get_state(); ts = []
    period = 20 if case == "cavity" else 50
    for k, u in enumerate(useq(case, 50 * repeat)):
        if k % period == 0:
            sim.set_state(s0)
        t0 = time.perf_counter(); sim.step(u=u, h=H); ts.append(time.perf_counter() - t0)
    out[case] = stats(ts)
print(json.dumps(out))
"""

FMU = COMMON + """
sys.path.insert(0, sys.argv[3])
from fmu_tools import Driver
d = Driver(sys.argv[1], "bench", logging=False)
d.init()
repeat = int(sys.argv[2]); out = {}
s = d.slave
vin = [d.vars[n].valueReference for n in ("delta_f", "delta_c")]
vout = [d.vars[n].valueReference for n in ("z", "w", "theta", "q", "F_p", "pi1", "pi3", "h_imm", "alpha", "Rc", "dRc", "Delta")]
state0 = s.getFMUstate()
for case in ("cavity", "kick"):
    step_ts, cycle_ts = [], []
    period = 20 if case == "cavity" else 50
    k0 = 0
    for k, u in enumerate(useq(case, 50 * repeat)):
        if k % period == 0:
            s.setFMUstate(state0); k0 = k
        c0 = time.perf_counter()
        s.setReal(vin, list(u))
        t0 = time.perf_counter(); s.doStep((k - k0) * H, H); t1 = time.perf_counter()
        s.getReal(vout)
        c1 = time.perf_counter()
        step_ts.append(t1 - t0); cycle_ts.append(c1 - c0)
    out[case] = {"fmu": stats(step_ts), "cycle": stats(cycle_ts)}
print(json.dumps(out))
"""


def _run(code: str, *args: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code), *args],
                          capture_output=True, text=True, timeout=900)
    if proc.returncode != 0:
        sys.exit(f"benchmark subprocess failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", type=Path, default=ROOT / "build" / "fmus" / "SupercavPlant.fmu")
    parser.add_argument("--repeat", type=int, default=40, help="50-step runs per case")
    args = parser.parse_args()
    if not args.fmu.is_file():
        sys.exit(f"{args.fmu} not found: run `python build_fmus.py` first")
    core = _run(CORE, str(ROOT / "fmu_plant"), str(args.repeat))
    fmu = _run(FMU, str(args.fmu), str(args.repeat), str(ROOT / "tests"))
    print(f"SupercavPlant, one 8 ms step [us]  (target: FMU doStep median <= 100 us)")
    print(f"{'case':8s} {'what':6s} {'median':>8s} {'p90':>8s} {'p99':>8s}")
    for case in ("cavity", "kick"):
        rows = (("core", core[case]), ("fmu", fmu[case]["fmu"]), ("cycle", fmu[case]["cycle"]))
        for what, s in rows:
            print(f"{case:8s} {what:6s} {s['median_us']:8.1f} {s['p90_us']:8.1f} {s['p99_us']:8.1f}")
    print("fmu/core overhead (median): " + ", ".join(
        f"{c}: {fmu[c]['fmu']['median_us'] - core[c]['median_us']:.1f} us" for c in ("cavity", "kick")))


if __name__ == "__main__":
    main()
