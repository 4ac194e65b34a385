"""Per-sample cost of the QMM modes over a closed-loop run, and the 10 s paper scenario's wall time.

Runs the paper's 1 m depth step (quintic reference, box polytope, Ts = 8 ms) against the plant
core and times every ``QMMController.step`` (everything the controller does in one doStep):

* ``exact``: the exact online mode (persistent DPP problem + Clarabel, tuned options). For every
  sample in which it solved the LMI problem, the same problem data is also solved
  - ``naive``: by a cvxpy problem built from scratch (new variables, constraints and
    canonicalisation every sample, the usual first implementation), and
  - ``exact, Clarabel defaults``: the persistent DPP problem with Clarabel's default options,
  each followed by the same certificate (timed only, never applied);
  and by the real-time strategy, whose gamma is compared with the exact optimum.
* ``realtime``: the real-time mode (the default; docs/realtime.md) in its own closed loop over
  ``--T-rt`` seconds (every sample certified or counted as fallback).

Then the 10 s paper scenario (``scenarios/paper_nominal.yaml``, controller parameter
``mode: realtime``) runs ``--repeat`` times through ``orchestrate.py`` with the FMUs of
``--fmu-dir`` (built into a temporary folder with ``build_fmus.py`` when not given). The machine
and its load average are printed: the numbers are wall times on a shared machine.

Usage::

    .venv/bin/python bench/bench_qmm.py [--T 1.2] [--T-rt 10] [--k-rc 1.0] [--fmu-dir DIR]
        [--repeat 3] [--no-baselines] [--no-orchestrate] [--json out.json]
    .venv/bin/python bench/bench_qmm.py --units [--repeat 3]

``--units`` prints only the machine-independent figure of issue 15: the thread CPU time of the
default controller's step (``make_controller(ControllerSettings())``: realtime_augmented,
command latency auto) over the paper 1 m step against the plant core (1250 samples), in units
of one 16x16 ``np.linalg.eigvalsh`` timed in the same process (median of 2000 calls before and
after each loop), median and p99, ``--repeat`` loops.

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "fmu_controller"), str(ROOT / "fmu_plant")]

t_import = time.perf_counter()
import cvxpy as cp  # noqa: E402

from scv_qmm import ControllerSettings, QMMController, from_settings  # noqa: E402
from scv_qmm.factory import make_controller  # noqa: E402
from scv_qmm.certificate import certify  # noqa: E402
from scv_qmm.exact import ExactStrategy  # noqa: E402
from scv_qmm.lmi import ScaledProblem  # noqa: E402

t_import = time.perf_counter() - t_import
TS = 0.008
BUDGET = 8e-3  # the sample time: the per-sample budget [s]


def _plant(k_Rc: float):
    from scv_plant import PlantSimulator, VehicleParams
    return PlantSimulator(VehicleParams(k_Rc=k_Rc), x0=(0.0, 0.0, 0.0, 0.0), dt=0.0005)


def _naive(ctl: QMMController, req, prev) -> float:
    """Build a fresh problem for this sample, solve and certify it; wall time [s]."""
    t0 = time.perf_counter()
    st = ctl.solver
    fresh = ExactStrategy.__new__(ExactStrategy)
    fresh.__dict__.update(st.__dict__)
    s = ctl.settings
    fresh.sp = ScaledProblem(ctl.vertices, st.Dx, st.Ns, s.Q1, s.Rw, ctl.d,
                             None if s.delay_weight == "subspace" else s.w_max, s.eps)
    fresh.solve(req, prev, _checker(ctl, req))
    return time.perf_counter() - t0


def _defaults(ctl: QMMController, req, prev) -> float:
    st = ctl.solver
    saved = st.settings
    st.settings = {k: v for k, v in saved.items() if k.startswith(("tol_", "max_iter"))}
    try:
        t0 = time.perf_counter()
        st.solve(req, prev, _checker(ctl, req))
        return time.perf_counter() - t0
    finally:
        st.settings = saved


def _checker(ctl, req):
    st = ctl.solver
    return lambda sol: certify(sol, req.xs, req.current, ctl.vertices, st.Q1h, st.Rh, st.Nb,
                               req.u_lo, req.u_hi, req.tail, ctl.settings.cert_tol)


def _stats(a: list[float]) -> dict:
    v = np.asarray(a) * 1e3
    if v.size == 0:
        return {"n": 0}
    return {"n": int(v.size), "median_ms": float(np.median(v)),
            "p90_ms": float(np.percentile(v, 90)), "p99_ms": float(np.percentile(v, 99)),
            "max_ms": float(v.max())}


def _realtime_loop(T: float, k_Rc: float, mode: str = "realtime", composed: bool = False,
                   latency: int = 0) -> tuple[list[float], list[float], list[int], float]:
    """Closed loop of the real-time mode (or ``mode``, e.g. ``realtime_augmented``).

    ``composed``: the controller the FMU runs (``make_controller``: the mode as latency-0 law,
    the latency-1 sets, the detector); ``latency``: the plant applies each command that many
    samples late (1: a Jacobi master). Returns per-step wall times [s]
    (``StepResult.solve_time``), per-step CPU times of the calling thread [s] (not inflated by
    other processes preempting it), statuses, build time.
    """
    t0 = time.perf_counter()
    ctl = (make_controller if composed else from_settings)(ControllerSettings(mode=mode))
    build = time.perf_counter() - t0
    plant = _plant(k_Rc)
    times, cpu, statuses = [], [], []
    held = ctl.initial_command()
    for k in range(int(round(T / TS))):
        x = np.asarray(plant.x, dtype=float)
        c0 = time.thread_time()
        r = ctl.step(k * TS, x, 1.0)
        cpu.append(time.thread_time() - c0)
        u = r.u if latency == 0 else held
        held = r.u
        plant.step(u=(float(u[0]), float(u[1])), h=TS)
        times.append(r.solve_time)
        statuses.append(r.status)
    return times, cpu, statuses, build


def _unit(n: int = 2000) -> float:
    """Thread CPU time of one 16x16 ``np.linalg.eigvalsh`` (median of ``n``) [s]."""
    A = np.random.default_rng(0).standard_normal((16, 16))
    A = A + A.T
    ts = []
    for _ in range(n):
        c0 = time.thread_time()
        np.linalg.eigvalsh(A)
        ts.append(time.thread_time() - c0)
    return float(np.median(ts))


def _units(repeat: int, k_Rc: float) -> list[dict]:
    """Default controller step in units (see ``--units``), one dict per loop."""
    runs = []
    for _ in range(max(repeat, 1)):
        u0 = _unit()
        _, cpu, statuses, _ = _realtime_loop(10.0, k_Rc, ControllerSettings().mode, True)
        unit = 0.5 * (u0 + _unit())
        c = np.asarray(cpu)
        runs.append({"unit_us": unit * 1e6, "median_ms": float(np.median(c)) * 1e3,
                     "p99_ms": float(np.percentile(c, 99)) * 1e3,
                     "median_units": float(np.median(c)) / unit,
                     "p99_units": float(np.percentile(c, 99)) / unit,
                     "certified": int(np.sum(np.asarray(statuses) == 0)), "samples": c.size})
    return runs


def _print_units(runs: list[dict]) -> None:
    print("default controller step (make_controller, realtime_augmented, latency auto), paper "
          "1 m step, thread CPU time; unit = one 16x16 eigvalsh:")
    for i, r in enumerate(runs):
        print(f"  run {i}: median {r['median_units']:.2f} units ({r['median_ms']:.3f} ms), p99 "
              f"{r['p99_units']:.2f} units ({r['p99_ms']:.3f} ms); unit {r['unit_us']:.1f} us; "
              f"certified {r['certified']} of {r['samples']}")


def _orchestrate(fmu_dir: Path | None, repeat: int) -> dict:
    """Wall time of the 10 s paper scenario through orchestrate.py, realtime mode."""
    with tempfile.TemporaryDirectory(prefix="bench_qmm_") as tmp:
        return _orchestrate_in(Path(tmp), fmu_dir, repeat)


def _orchestrate_in(tmp: Path, fmu_dir: Path | None, repeat: int) -> dict:
    import yaml

    if fmu_dir is None:
        fmu_dir = tmp / "fmus"
        subprocess.run([sys.executable, str(ROOT / "build_fmus.py"), "--out", str(fmu_dir),
                        "--only", "QMMController", "SupercavPlant"], check=True,
                       capture_output=True)
    doc = yaml.safe_load((ROOT / "scenarios" / "paper_nominal.yaml").read_text())
    inst = doc["system"]["instances"]
    inst["controller"]["parameters"] = {**(inst["controller"].get("parameters") or {}),
                                        "mode": "realtime"}
    for name in inst:
        inst[name]["fmu"] = str(Path(fmu_dir) / Path(inst[name]["fmu"]).name)
    scen = tmp / "paper_nominal_realtime.yaml"
    scen.write_text(yaml.safe_dump(doc, sort_keys=False))
    runs = []
    for i in range(repeat):
        out = tmp / f"run{i}"
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, str(ROOT / "orchestrate.py"), str(scen),
                               "--fmu-dir", str(fmu_dir), "--out", str(out), "--force",
                               "--quiet", "--no-plots"], capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise SystemExit(f"orchestrate.py failed ({proc.returncode}):\n{proc.stderr}")
        summ = json.loads((out / "summary.json").read_text())
        runs.append({"process_wall_s": wall, "loop_wall_s": summ["timing"]["wall_time_s"],
                     "init_wall_s": summ["timing"]["init_wall_time_s"],
                     "rtf": summ["timing"]["real_time_factor"],
                     "settling_s": summ["metrics"]["settling_time_s"],
                     "fallbacks": summ["metrics"]["fallback_count"],
                     "solve_median_ms": 1e3 * summ["metrics"]["solve_time_median_s"],
                     "solve_p99_ms": 1e3 * summ["metrics"]["solve_time_p99_s"],
                     "simulated_s": summ["final_time_s"]})
    return {"fmu_dir": str(fmu_dir) if fmu_dir != tmp / "fmus" else "built into a temporary folder",
            "runs": runs}


def _machine() -> str:
    return (f"{platform.node()} {platform.machine()}, {os.cpu_count()} cores, "
            f"Python {platform.python_version()}, numpy {np.__version__}, cvxpy {cp.__version__}")


def _load() -> str:
    return "load average %.2f %.2f %.2f" % os.getloadavg()


def _exact_loop(args, rt_ctl: QMMController) -> dict:
    """Exact-mode closed loop; per solved sample the baselines and the real-time gamma."""
    t0 = time.perf_counter()
    ctl = from_settings(ControllerSettings(mode="exact"))
    build = time.perf_counter() - t0
    captured: list = []
    solve = ctl.solve

    def spy(req):
        out = solve(req)
        captured.append((req, out))
        return out

    ctl.solve = spy
    plant = _plant(args.k_rc)
    step_all, step_solved, naive, defaults, statuses, ratios = [], [], [], [], [], []
    for k in range(int(round(args.T / TS))):
        captured.clear()
        prev = ctl._sol
        r = ctl.step(k * TS, np.asarray(plant.x, dtype=float), 1.0)
        plant.step(u=(float(r.u[0]), float(r.u[1])), h=TS)
        step_all.append(r.solve_time)
        statuses.append(r.status)
        if not captured or r.iterations == 0 or \
                captured[0][1][0].solver_status.startswith("below"):
            continue
        step_solved.append(r.solve_time)
        req, (out, cert) = captured[0]
        if cert is not None and cert.ok:
            o2, c2 = rt_ctl.solve(req)
            ratios.append(o2.solution.gamma / out.solution.gamma
                          if c2 is not None and c2.ok else float("inf"))
        if not args.no_baselines:
            naive.append(_naive(ctl, req, prev))
            defaults.append(_defaults(ctl, req, prev))
    r = np.asarray(ratios)
    fin = np.isfinite(r)
    return {"build_s": build, "samples": len(step_all),
            "certified": int(np.sum(np.asarray(statuses) == 0)),
            "naive_rebuild_per_sample": _stats(naive),
            "exact_clarabel_defaults": _stats(defaults),
            "exact_step_all_samples": _stats(step_all),
            "exact_step_samples_with_solve": _stats(step_solved),
            "realtime_gamma_ratio": {
                "n": int(r.size), "uncertified": int(np.sum(~fin)),
                "median": float(np.median(r)) if r.size else None,
                "max_finite": float(r[fin].max()) if fin.any() else None}}


def _print_results(res: dict, args) -> None:
    print(f"import of cvxpy + scv_qmm: {res['python_import_s']:.2f} s; controller build: exact "
          f"{res['build_s']:.3f} s, realtime {res['realtime_build_s']:.3f} s")
    print(f"exact loop: {res['samples']} samples ({args.T:g} s), {res['certified']} certified; "
          f"realtime loop: {res['realtime_samples']} samples ({args.T_rt:g} s), "
          f"{res['realtime_certified']} certified")
    print(f"{'per-sample wall time [ms]':36s} {'n':>5s} {'median':>8s} {'p90':>8s} "
          f"{'p99':>8s} {'max':>8s}  {'median/8ms':>10s} {'p99/8ms':>8s}")
    rows = (("naive_rebuild_per_sample", "naive cvxpy re-built (solve+cert)"),
            ("exact_clarabel_defaults", "exact, Clarabel defaults"),
            ("exact_step_samples_with_solve", "exact mode, step (solved samples)"),
            ("exact_step_all_samples", "exact mode, step (all samples)"),
            ("realtime_step_first_T", f"realtime mode, step (first {args.T:g} s)"),
            ("realtime_step_all_samples", f"realtime mode, step ({args.T_rt:g} s)"),
            ("realtime_step_cpu_all_samples", f"  same, thread CPU time ({args.T_rt:g} s)"),
            ("realtime_augmented_step_all_samples", f"realtime_augmented, step ({args.T_rt:g} s)"),
            ("default_lat0_step_all_samples", f"default (composed), latency 0 ({args.T_rt:g} s)"),
            ("default_lat1_step_all_samples", f"default (composed), latency 1 ({args.T_rt:g} s)"))
    ms = BUDGET * 1e3
    for key, label in rows:
        st = res[key]
        if st["n"]:
            print(f"{label:36s} {st['n']:5d} {st['median_ms']:8.3f} {st['p90_ms']:8.3f} "
                  f"{st['p99_ms']:8.3f} {st['max_ms']:8.3f}  {st['median_ms'] / ms:10.3f} "
                  f"{st['p99_ms'] / ms:8.3f}")
    g = res["realtime_gamma_ratio"]
    if g["n"]:
        print(f"realtime gamma / exact gamma on the exact loop's {g['n']} solved samples: median "
              f"{g['median']:.5f}, max {g['max_finite']:.5f}, not certified {g['uncertified']}")


def _print_orchestrate(orch: dict) -> None:
    print(f"orchestrate.py scenarios/paper_nominal.yaml, mode realtime, FMUs {orch['fmu_dir']}:")
    for i, r in enumerate(orch["runs"]):
        print(f"  run {i}: {r['simulated_s']:g} s simulated, loop {r['loop_wall_s']:.2f} s wall "
              f"(RTF {r['rtf']:.1f}, {r['rtf'] / 5:.1f}x the 5x target), process "
              f"{r['process_wall_s']:.2f} s incl. start-up; settling {r['settling_s']:.3f} s, "
              f"fallbacks {r['fallbacks']}, controller solve_time median "
              f"{r['solve_median_ms']:.3f} ms p99 {r['solve_p99_ms']:.3f} ms")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--T", type=float, default=1.2, help="exact-mode closed-loop duration [s]")
    ap.add_argument("--T-rt", type=float, default=10.0,
                    help="real-time-mode closed-loop duration [s]")
    ap.add_argument("--k-rc", type=float, default=1.0, help="plant cavity-radius scale")
    ap.add_argument("--no-baselines", action="store_true", help="no naive / default-option runs")
    ap.add_argument("--fmu-dir", type=Path, help="built FMUs for the orchestrate.py run "
                    "(default: build them into a temporary folder)")
    ap.add_argument("--repeat", type=int, default=3, help="orchestrate.py runs")
    ap.add_argument("--no-orchestrate", action="store_true", help="skip the orchestrate.py run")
    ap.add_argument("--json", type=Path, help="also write the numbers to this file")
    ap.add_argument("--units", action="store_true",
                    help="only the default controller's step in eigvalsh units (issue 15)")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore", UserWarning)
    print(f"{datetime.datetime.now().isoformat(timespec='seconds')}  {_machine()}")
    print(f"at start: {_load()} (the machine is shared: wall times include other processes)")
    if args.units:
        runs = _units(args.repeat, args.k_rc)
        _print_units(runs)
        print(f"at end: {_load()}")
        if args.json:
            args.json.write_text(json.dumps({"machine": _machine(), "units": runs}, indent=2))
        return 0
    rt_ctl = from_settings(ControllerSettings(mode="realtime"))
    res = {"date": datetime.datetime.now().isoformat(timespec="seconds"), "machine": _machine(),
           "load_start": _load(), "python_import_s": t_import, "cvxpy": cp.__version__,
           **_exact_loop(args, rt_ctl)}
    rt_times, rt_cpu, rt_status, rt_build = _realtime_loop(args.T_rt, args.k_rc)
    n_win = int(round(args.T / TS))
    res.update({"realtime_build_s": rt_build, "realtime_samples": len(rt_times),
                "realtime_certified": int(np.sum(np.asarray(rt_status) == 0)),
                "realtime_step_first_T": _stats(rt_times[:n_win]),
                "realtime_step_all_samples": _stats(rt_times),
                "realtime_step_cpu_all_samples": _stats(rt_cpu)})
    ra_times = _realtime_loop(args.T_rt, args.k_rc, "realtime_augmented")[0]
    res["realtime_augmented_step_all_samples"] = _stats(ra_times)
    for lat in (0, 1):
        res[f"default_lat{lat}_step_all_samples"] = _stats(
            _realtime_loop(args.T_rt, args.k_rc, ControllerSettings().mode, True, lat)[0])
    _print_results(res, args)
    if not args.no_orchestrate:
        res["orchestrate_paper_nominal_realtime"] = _orchestrate(args.fmu_dir, args.repeat)
        _print_orchestrate(res["orchestrate_paper_nominal_realtime"])
    res["load_end"] = _load()
    print(f"at end: {_load()}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
