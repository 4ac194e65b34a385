"""Benchmark: wall time of one 8 ms communication step of the plant core.

Prints median and p90 per step for the straightforward numpy RK4 (baseline, ``fast=False``)
and the optimised core (``fast=True``) in the same run, in three situations:

* ``cavity``  : at trim, inside the cavity (linear fast path; state restored every 20 steps so
                the unstable open loop never drifts into contact),
* ``contact`` : a stretch of sustained tail-slap after a 1 deg cavitator kick (every step has
                planing contact; restored every 10 steps),
* ``kick``    : the whole 0.4 s trim + kick run (mixed),

plus the adapter-side calls ``outputs()``, ``get_state()`` and ``set_state()``.

Usage: ``.venv/bin/python bench/bench_plant_core.py [--repeat N]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "fmu_plant"))

from scv_plant import PlantSimulator, VehicleParams, trim_inputs  # noqa: E402

H = 0.008


def _inputs(p: VehicleParams, n: int = 50) -> list[tuple[float, float]]:
    ut = trim_inputs(p)
    return [(float(ut[0]), float(ut[1] + (np.radians(1.0) if k * H < 0.1 else 0.0)))
            for k in range(n)]


def _time_steps(sim: PlantSimulator, state: bytes, useq, repeat: int) -> np.ndarray:
    """Per-step wall times [s] of ``useq`` started from ``state``, ``repeat`` times."""
    out = []
    clock = time.perf_counter
    for _ in range(repeat):
        sim.set_state(state)
        for u in useq:
            t0 = clock()
            sim.step(u, H)
            out.append(clock() - t0)
    return np.array(out)


def _time_call(fn, n: int) -> np.ndarray:
    out = []
    clock = time.perf_counter
    for _ in range(n):
        t0 = clock()
        fn()
        out.append(clock() - t0)
    return np.array(out)


def _scenarios(fast: bool, repeat: int) -> dict[str, np.ndarray]:
    p = VehicleParams()
    ut = tuple(trim_inputs(p).tolist())
    kick = _inputs(p)
    sim = PlantSimulator(p, fast=fast)
    for _ in range(5):
        sim.step(ut, H)
    res = {"cavity": _time_steps(sim, sim.get_state(), [ut] * 20, repeat)}
    sim.reset()
    for u in kick[:30]:
        sim.step(u, H)
    res["contact"] = _time_steps(sim, sim.get_state(), kick[30:40], repeat)
    sim.reset()
    res["kick"] = _time_steps(sim, sim.get_state(), kick, max(1, repeat // 4))
    state = sim.get_state()
    res["outputs()"] = _time_call(sim.outputs, 20 * repeat)
    res["get_state()"] = _time_call(sim.get_state, 5 * repeat)
    res["set_state()"] = _time_call(lambda: sim.set_state(state), 5 * repeat)
    return res


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=100, help="repetitions per scenario")
    args = ap.parse_args(argv)
    base = _scenarios(False, max(1, args.repeat // 10))
    opt = _scenarios(True, args.repeat)
    print(f"plant core, one {H * 1e3:g} ms step (16 RK4 substeps of 0.5 ms), times in us")
    print(f"{'case':<13}{'baseline med':>13}{'p90':>9}{'optimised med':>15}{'p90':>9}"
          f"{'speed-up':>10}")
    for case in opt:
        b, o = base[case] * 1e6, opt[case] * 1e6
        bm, om = np.median(b), np.median(o)
        print(f"{case:<13}{bm:>13.1f}{np.percentile(b, 90):>9.1f}{om:>15.1f}"
              f"{np.percentile(o, 90):>9.1f}{bm / om:>9.1f}x")
    print("baseline = numpy RK4 calling rhs() and a numpy Hermite lookup at every stage; "
          "target through the FMU: <= 100 us per doStep")


if __name__ == "__main__":
    main()
