"""Augmented-state mode against the paper's LK mode and the shaped reference, in one run.

Closed loops on the plant core (``scv_plant.PlantSimulator``, RK4 at 0.5 ms, Ts = 8 ms, the
command computed from y(t_k) held over [t_k, t_k + Ts)) for two cases in the three cavity cases
``k_Rc`` = 1.0, 0.8, 1.2:

* ``step``: the paper's raw 1 m depth step from rest (z_ref = 1 m from t = 0);
* ``tailslap``: start at the reference (z_ref = 0) with w0 = 1 m/s (pre-history held at it).

Controllers (every mode set explicitly):

* ``augmented box`` / ``augmented hull``: ``mode="augmented"``, raw reference, the stored nested
  sets of the paper's box / the k_Rc 0.8..1.2 hull (docs/augmented.md);
* ``LK exact raw``: the paper's setup, ``mode="exact"`` (LMIs (17)-(20) every sample), box,
  raw reference, ``last_gain`` fallback (expected to fall back from k = 0);
* ``LK exact quintic``: the shaped-reference default (``mode="exact"``, quintic over 1 s);
* ``exact_augmented raw``: the LK step combined with the augmented box sets (docs/augmented.md).

The exact modes cost about 30 ms per sample (the whole bench about 5 min on 2 cores); their
run length is a separate option (``--T-exact``, default 3 s = 375 samples, as the augmented
runs). A run stops early, as diverged, when ``|z| > 10 m`` or ``|theta| > 0.5 rad`` (outside
the small-angle model; the same rule as ``scenarios/paper_raw.yaml``).
Printed: per-sample cost (median / p90 / p99 of ``StepResult.solve_time``, the whole
controller step, and the mean; the exact modes' median is low because once the vehicle is
near rest, after about 1.5 s, their ``norm_floor`` shortcut or a quickly converging solve costs
1-2 ms, while a transient sample costs 30-90 ms, the p90; for the augmented modes also the
online law ``NestedSets.select`` alone, best of 5 repeats per sample, which removes scheduler
jitter) per controller, then a results table
per case: settling time (2 % band of the step; tail-slap: time after which ``|z| <= 1 cm`` and
``|w| <= 2 cm/s`` for good), overshoot [%] (tail-slap: peak ``|z|`` [m]), peak ``|delta_f|``,
``|delta_c|`` [deg], last planing contact [s] (``-`` = never) and the number of samples with
status != 0.

Usage::

    .venv/bin/python bench/bench_augmented.py [--T 3.0] [--T-exact 3.0] [--no-exact]
        [--json out.json]

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
.. [2] Z. Wan, M. V. Kothare, Automatica 39 (2003) (offline nested invariant ellipsoids).
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "fmu_controller"), str(ROOT / "fmu_plant")]

from orchestrator.metrics import last_nonzero_time, overshoot_percent, settling_time  # noqa: E402
from scv_plant import PlantSimulator, VehicleParams  # noqa: E402
from scv_qmm import ControllerSettings, QMMController, from_settings  # noqa: E402

TS = 0.008
CONTROLLERS = {
    "augmented box": dict(mode="augmented", reference="raw", polytope="box"),
    "augmented hull": dict(mode="augmented", reference="raw", polytope="hull"),
    "LK exact raw": dict(mode="exact", reference="raw", polytope="box"),
    "LK exact quintic": dict(mode="exact", reference="quintic", polytope="box"),
    "exact_augmented raw": dict(mode="exact_augmented", reference="raw", polytope="box"),
}
EXACT = ("LK exact raw", "LK exact quintic", "exact_augmented raw")
CASES = {"step": ((0.0, 0.0, 0.0, 0.0), 1.0), "tailslap": ((0.0, 1.0, 0.0, 0.0), 0.0)}
K_RC = (1.0, 0.8, 1.2)


@dataclass
class Record:
    """One closed loop: per-sample arrays (truncated at divergence)."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    status: np.ndarray
    contact: np.ndarray
    cost: np.ndarray
    diverged: tuple | None
    """``(time [s], criterion)`` when the run was stopped as diverged."""
    ctl: object = None


def closed_loop(settings: ControllerSettings, k_Rc: float, x0, z_ref: float, T: float) -> Record:
    """Run one controller against the plant core for ``T`` seconds (``t_k = k Ts``)."""
    ctl = from_settings(settings)
    plant = PlantSimulator(VehicleParams(k_Rc=k_Rc), x0=tuple(x0), dt=0.0005)
    n = int(round(T / TS))
    X, U, S = np.zeros((n, 4)), np.zeros((n, 2)), np.zeros(n, dtype=int)
    C, cost, diverged = np.zeros(n, dtype=int), np.zeros(n), None
    for k in range(n):
        X[k] = plant.x
        r = ctl.step(k * TS, X[k], z_ref)
        U[k], S[k], cost[k] = r.u, r.status, r.solve_time
        plant.step(u=(float(r.u[0]), float(r.u[1])), h=TS)
        C[k] = plant.outputs().contact
        if abs(plant.x[0]) > 10.0 or abs(plant.x[2]) > 0.5 or not np.all(np.isfinite(plant.x)):
            why = "|z| > 10 m" if abs(plant.x[0]) > 10.0 else "|theta| > 0.5 rad"
            diverged, n = ((k + 1) * TS, why), k + 1
            break
    rec = Record(np.arange(n) * TS, X[:n], U[:n], S[:n], C[:n], cost[:n], diverged)
    rec.ctl = ctl
    return rec


def selection_cost(rec: Record, z_ref: float, repeats: int = 5) -> np.ndarray:
    """Wall time of the online law alone (``NestedSets.select``) per sample [s], best of
    ``repeats``, on the augmented deviations of a raw-reference run."""
    x_r = np.array([z_ref, 0.0, 0.0, 0.0])
    n = rec.t.size
    xis = [np.concatenate([rec.x[max(k - i, 0)] - x_r for i in range(4)]) for k in range(n)]
    best = np.full(n, np.inf)
    for _ in range(repeats):
        for k, xi in enumerate(xis):
            t0 = time.perf_counter()
            rec.ctl.backup.sets.select(xi, 1.0)
            best[k] = min(best[k], time.perf_counter() - t0)
    return best


def recovery_time(rec: Record, z_ref: float) -> float | None:
    """Time after which ``|z - z_ref| <= 1 cm`` and ``|w| <= 2 cm/s`` to the end [s]."""
    bad = np.flatnonzero((np.abs(rec.x[:, 0] - z_ref) > 0.01) | (np.abs(rec.x[:, 1]) > 0.02))
    if bad.size == 0:
        return 0.0
    return None if bad[-1] + 1 >= rec.t.size else float(rec.t[bad[-1] + 1])


def metrics(rec: Record, case: str, z_ref: float) -> dict:
    """Summary metrics of one run (None: not settled / undefined)."""
    z = rec.x[:, 0]
    if case == "step":
        r = np.full_like(z, z_ref)
        ts, os_ = settling_time(rec.t, z, r), overshoot_percent(rec.t, z, r)
    else:
        ts, os_ = recovery_time(rec, z_ref), float(np.max(np.abs(z - z_ref)))
    return {"settle": None if rec.diverged else ts, "overshoot": os_,
            "df": float(np.rad2deg(np.max(np.abs(rec.u[:, 0])))),
            "dc": float(np.rad2deg(np.max(np.abs(rec.u[:, 1])))),
            "contact": last_nonzero_time(rec.t, rec.contact),
            "fallbacks": int(np.count_nonzero(rec.status)), "samples": int(rec.t.size),
            "z_end": float(z[-1]), "diverged": rec.diverged}


def _f(v, fmt="{:.3f}") -> str:
    return "-" if v is None else fmt.format(v)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--T", type=float, default=3.0, help="run length, augmented modes [s]")
    ap.add_argument("--T-exact", type=float, default=3.0, help="run length, exact modes [s]")
    ap.add_argument("--no-exact", action="store_true", help="skip the exact (LK) modes")
    ap.add_argument("--json", type=Path, default=None, help="write all numbers as JSON")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")          # cvxpy "solution may be inaccurate" chatter
    names = [n for n in CONTROLLERS if not (a.no_exact and n in EXACT)]
    t_start = time.perf_counter()
    print(f"bench_augmented: {time.strftime('%Y-%m-%d %H:%M %Z')}, {platform.node()}, "
          f"{platform.processor() or platform.machine()}, Python {platform.python_version()}")
    print(f"runs: augmented {a.T} s, exact {a.T_exact} s; cases {list(CASES)} x k_Rc "
          f"{list(K_RC)}", flush=True)
    results, costs = {}, {}
    for name in names:
        T = a.T_exact if name in EXACT else a.T
        costs[name] = []
        for case, (x0, z_ref) in CASES.items():
            for k_Rc in K_RC:
                t0 = time.perf_counter()
                rec = closed_loop(ControllerSettings(**CONTROLLERS[name]), k_Rc, x0, z_ref, T)
                costs[name].append(rec.cost)
                if name.startswith("augmented"):
                    costs.setdefault(f"{name} (select only)", []).append(
                        selection_cost(rec, z_ref))
                results[(name, case, k_Rc)] = m = metrics(rec, case, z_ref)
                print(f"  {name:20s} {case:8s} k_Rc {k_Rc}: {m['samples']} samples, "
                      f"{m['fallbacks']} fallbacks ({time.perf_counter() - t0:.1f} s)",
                      flush=True)
    print("\nper-sample cost of QMMController.step [ms] (all samples of all runs above):")
    print(f"  {'controller':28s} {'samples':>7} {'median':>8} {'p90':>8} {'p99':>8} {'max':>8}"
          f" {'mean':>8}")
    cost_out = {}
    for name in costs:
        c = np.concatenate(costs[name]) * 1e3
        q = np.percentile(c, [50, 90, 99])
        cost_out[name] = {"median": q[0], "p90": q[1], "p99": q[2], "max": float(c.max()),
                          "mean": float(c.mean())}
        print(f"  {name:28s} {c.size:>7} {q[0]:>8.3f} {q[1]:>8.3f} {q[2]:>8.3f} {c.max():>8.3f}"
              f" {c.mean():>8.3f}")
    for case in CASES:
        head = ("settle [s]", "overshoot [%]") if case == "step" else ("recover [s]",
                                                                       "peak |z| [m]")
        print(f"\n{case}: " + ("raw 1 m depth step from rest" if case == "step" else
                             "tail-slap start w0 = 1 m/s, z_ref = 0"))
        print(f"  {'controller':20s} {'k_Rc':>4} {head[0]:>11} {head[1]:>13} {'|df| deg':>9} "
              f"{'|dc| deg':>9} {'contact':>8} {'fallback':>9} {'z_end':>8}")
        for name in names:
            for k_Rc in K_RC:
                m = results[(name, case, k_Rc)]
                fb = f"{m['fallbacks']}/{m['samples']}"
                note = (f"  stopped at {m['diverged'][0]:.3f} s: {m['diverged'][1]}"
                        if m["diverged"] else "")
                print(f"  {name:20s} {k_Rc:>4} {_f(m['settle']):>11} "
                      f"{_f(m['overshoot'], '{:.4f}'):>13} {m['df']:>9.2f} {m['dc']:>9.2f} "
                      f"{_f(m['contact']):>8} {fb:>9} {m['z_end']:>8.4f}{note}")
    print(f"\ntotal bench time {time.perf_counter() - t_start:.0f} s")
    if a.json:
        a.json.write_text(json.dumps({"cost_ms": cost_out, "results": [
            {"controller": n, "case": c, "k_Rc": k, **m} for (n, c, k), m in results.items()]},
            indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
