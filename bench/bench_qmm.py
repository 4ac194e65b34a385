"""Per-sample cost of the exact QMM mode over a closed-loop run, with baselines in the same run.

Runs the paper's 1 m depth step (default controller settings: quintic reference, box
polytope, Ts = 8 ms) against the plant core and times every ``QMMController.step``. For every
sample in which the exact mode solved the LMI problem, the same problem data is also solved

* ``naive``: by a cvxpy problem built from scratch (new variables, constraints and
  canonicalisation every sample, the usual first implementation), and
* ``exact, Clarabel defaults``: by the persistent DPP problem with Clarabel's default
  options (to show what the tuned options buy),

each followed by the same certificate. Baseline solutions are timed only, never applied.

Usage::

    .venv/bin/python bench/bench_qmm.py [--T 1.2] [--k-rc 1.0] [--json out.json]

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "fmu_controller"), str(ROOT / "fmu_plant")]

t_import = time.perf_counter()
import cvxpy as cp  # noqa: E402

from scv_qmm import ControllerSettings, QMMController  # noqa: E402
from scv_qmm.certificate import certify  # noqa: E402
from scv_qmm.exact import ExactStrategy  # noqa: E402
from scv_qmm.lmi import ScaledProblem  # noqa: E402

t_import = time.perf_counter() - t_import
TS = 0.008


def _plant(k_Rc: float):
    from scv_plant import PlantSimulator, VehicleParams
    return PlantSimulator(VehicleParams(k_Rc=k_Rc), x0=(0.0, 0.0, 0.0, 0.0), dt=0.0005)


def _naive(ctl: QMMController, req, prev) -> float:
    """Build a fresh problem for this sample, solve and certify it; wall time [s]."""
    t0 = time.perf_counter()
    st = ctl.strategy
    fresh = ExactStrategy.__new__(ExactStrategy)
    fresh.__dict__.update(st.__dict__)
    s = ctl.settings
    fresh.sp = ScaledProblem(ctl.vertices, st.Dx, st.Ns, s.Q1, s.Rw, ctl.d,
                             None if s.delay_weight == "subspace" else s.w_max, s.eps)
    fresh.solve(req, prev, _checker(ctl, req))
    return time.perf_counter() - t0


def _defaults(ctl: QMMController, req, prev) -> float:
    st = ctl.strategy
    saved = st.settings
    st.settings = {k: v for k, v in saved.items() if k.startswith(("tol_", "max_iter"))}
    try:
        t0 = time.perf_counter()
        st.solve(req, prev, _checker(ctl, req))
        return time.perf_counter() - t0
    finally:
        st.settings = saved


def _checker(ctl, req):
    st = ctl.strategy
    return lambda sol: certify(sol, req.xs, req.current, ctl.vertices, st.Q1h, st.Rh, st.Nb,
                               req.u_lo, req.u_hi, req.tail, ctl.settings.cert_tol)


def _stats(a: list[float]) -> dict:
    v = np.asarray(a) * 1e3
    if v.size == 0:
        return {"n": 0}
    return {"n": int(v.size), "median_ms": float(np.median(v)),
            "p90_ms": float(np.percentile(v, 90)), "p99_ms": float(np.percentile(v, 99)),
            "max_ms": float(v.max())}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--T", type=float, default=1.2, help="closed-loop duration [s]")
    ap.add_argument("--k-rc", type=float, default=1.0, help="plant cavity-radius scale")
    ap.add_argument("--no-baselines", action="store_true", help="time the exact mode only")
    ap.add_argument("--json", type=Path, help="also write the numbers to this file")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore", UserWarning)

    t0 = time.perf_counter()
    ctl = QMMController(ControllerSettings())
    build = time.perf_counter() - t0
    captured: list = []
    solve = ctl._solve

    def spy(req):
        out = solve(req)
        captured.append((req, ctl._sol, out[0].solver_status))
        return out

    ctl._solve = spy
    plant = _plant(args.k_rc)
    step_all, step_solved, naive, defaults, statuses = [], [], [], [], []
    for k in range(int(round(args.T / TS))):
        captured.clear()
        prev = ctl._sol
        r = ctl.step(k * TS, np.asarray(plant.x, dtype=float), 1.0)
        plant.step(u=(float(r.u[0]), float(r.u[1])), h=TS)
        step_all.append(r.solve_time)
        statuses.append(r.status)
        if captured and r.iterations > 0 and not captured[0][2].startswith("below"):
            step_solved.append(r.solve_time)
            if not args.no_baselines:
                req = captured[0][0]
                naive.append(_naive(ctl, req, prev))
                defaults.append(_defaults(ctl, req, prev))
    res = {
        "python_import_s": t_import, "build_s": build, "cvxpy": cp.__version__,
        "samples": len(step_all), "certified": int(np.sum(np.asarray(statuses) == 0)),
        "exact_step_all_samples": _stats(step_all),
        "exact_step_samples_with_solve": _stats(step_solved),
        "naive_rebuild_per_sample": _stats(naive),
        "exact_clarabel_defaults": _stats(defaults),
    }
    print(f"import of cvxpy + scv_qmm: {t_import:.2f} s, QMMController build: {build:.3f} s")
    print(f"{res['samples']} samples, {res['certified']} certified (status 0)")
    print(f"{'per-sample wall time [ms]':40s} {'n':>5s} {'median':>8s} {'p90':>8s} "
          f"{'p99':>8s} {'max':>8s}")
    for key in ("exact_step_all_samples", "exact_step_samples_with_solve",
                "naive_rebuild_per_sample", "exact_clarabel_defaults"):
        st = res[key]
        if st["n"]:
            print(f"{key:40s} {st['n']:5d} {st['median_ms']:8.1f} {st['p90_ms']:8.1f} "
                  f"{st['p99_ms']:8.1f} {st['max_ms']:8.1f}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
