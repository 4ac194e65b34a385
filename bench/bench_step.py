"""Co-simulation step and controller step cost, in machine-independent units (issue 15).

The **unit** is one ``np.linalg.eigvalsh`` of a 16x16 symmetric matrix, timed in this process
(before and after the measurements; the median of all batches is used), in wall time for the
wall-time figures and in thread CPU time for the CPU-time figures. Printed:

* **co-simulation step**: the wall time of the master loop of ``orchestrate.py`` for
  ``scenarios/paper_nominal.yaml`` with ``--no-plots`` (``summary.json`` ``timing.wall_time_s``:
  master, both FMUs, the FMI boundary, recording), divided by its 1250 steps; run in this
  process through :func:`orchestrator.runner.run` (what ``orchestrate.py`` calls), ``--repeat``
  times; also the loop's thread CPU time per step (less sensitive to other jobs than the wall
  time, which is the issue's figure). Then one more run with each FMU's doStep and every get/set call timed, to split the
  step into the FMUs' doStep, the FMI get/set calls (the FMUs' side of them included) and the
  rest (master, recorders; the timing itself adds about 1 us per call);
* **start-up**: ``orchestrate.py scenarios/paper_nominal.yaml --no-plots`` as a process, its
  whole wall time (and CPU time) against its own loop time;
* **controller step** (:func:`controller_step`): thread CPU time of the default controller's
  ``step`` (``make_controller(ControllerSettings())``: the FMU's controller, ``command_latency``
  auto) on the paper 1 m step against the plant core, 1250 samples, median and p99; after the
  co-simulation figures it runs in child processes (the FMUs leave their own ``scv_qmm``
  loaded), once with the compiled kernels (as shipped) and once with the numpy forms
  (``SCV_QMM_KERNELS=0``) as the baseline;
* ``--soak STOP_TIME``: only VmRSS along a run of the paper scenario to STOP_TIME (issue 16).

The machine (cores, platform) and the load average at start and end are printed: on a shared
machine the wall-time figures move with the load; the units take some of that out.

Usage::

    .venv/bin/python bench/bench_step.py [--fmu-dir build/fmus] [--repeat 3] [--samples 1250]
        [--no-cosim] [--no-controller] [--json out.json]
    .venv/bin/python bench/bench_step.py --soak 600      # VmRSS over 75,000 steps
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "paper_nominal.yaml"
TS = 0.008


def measure_unit(batches: int = 7, n: int = 2000, clock=time.perf_counter) -> list[float]:
    """Per-call times [s] of a 16x16 ``eigvalsh`` (``clock``: wall by default, or
    ``time.thread_time`` for the unit of CPU-time figures), one value per batch of ``n``."""
    rng = np.random.default_rng(0)
    a = rng.standard_normal((16, 16))
    a = a + a.T
    for _ in range(200):
        np.linalg.eigvalsh(a)
    out = []
    for _ in range(batches):
        t0 = clock()
        for _ in range(n):
            np.linalg.eigvalsh(a)
        out.append((clock() - t0) / n)
    return out


def _run_scenario(fmu_dir: Path, out: Path) -> dict:
    """One in-process run; the summary plus ``loop_cpu_s``, the loop's thread CPU time."""
    sys.path.insert(0, str(ROOT))
    from orchestrator import master
    from orchestrator.runner import RunOptions, run
    cpu: list[float] = []
    loop = master.Master._loop

    def timed_loop(self, *args, **kwargs):
        c0 = time.thread_time()
        try:
            return loop(self, *args, **kwargs)
        finally:
            cpu.append(time.thread_time() - c0)
    master.Master._loop = timed_loop
    try:
        report = run(RunOptions(scenario=SCENARIO, out=out, force=True, plots=False,
                                fmu_dir=fmu_dir))
    finally:
        master.Master._loop = loop
    return {**report.summary, "loop_cpu_s": cpu[0]}


def cosim_step(fmu_dir: Path, repeat: int, tmp: Path) -> dict:
    """Loop wall time per step of the paper scenario, ``repeat`` runs, and a doStep split."""
    per_step, per_step_cpu = [], []
    for i in range(repeat):
        s = _run_scenario(fmu_dir, tmp / f"run{i}")
        per_step.append(s["timing"]["wall_time_s"] / s["run"]["steps_done"])
        per_step_cpu.append(s["loop_cpu_s"] / s["run"]["steps_done"])
    from orchestrator import fmu as fmu_mod
    spent: dict[str, float] = {}
    plain = fmu_mod.FmpySlave.do_step

    def timed(self, t, h):
        t0 = time.perf_counter()
        try:
            return plain(self, t, h)
        finally:
            spent[self.name] = spent.get(self.name, 0.0) + time.perf_counter() - t0
    raw = getattr(fmu_mod.FmpySlave, "_raw", None)   # absent before the direct FMI calls

    def timed_raw(self, function, var_type, vrs, buf):
        call = raw(self, function, var_type, vrs, buf)
        key = f"fmi2{function}* (all instances)"

        def timed_call():
            t0 = time.perf_counter()
            try:
                call()
            finally:
                spent[key] = spent.get(key, 0.0) + time.perf_counter() - t0
        return timed_call
    fmu_mod.FmpySlave.do_step = timed
    if raw is not None:
        fmu_mod.FmpySlave._raw = timed_raw
    try:
        s = _run_scenario(fmu_dir, tmp / "split")
    finally:
        fmu_mod.FmpySlave.do_step = plain
        if raw is not None:
            fmu_mod.FmpySlave._raw = raw
    steps = s["run"]["steps_done"]
    loop = s["timing"]["wall_time_s"] / steps
    split = {(k if k.startswith("fmi2") else f"fmi2DoStep {k}"): v / steps
             for k, v in spent.items()}
    split["rest (master, recorders, timing)" if raw is not None else
          "rest (master, get/set, recorders)"] = loop - sum(split.values())
    return {"per_step_s": per_step, "per_step_cpu_s": per_step_cpu, "split_loop_s": loop,
            "split_s": split, "steps": steps}


def _children_cpu() -> float:
    import resource
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def startup(fmu_dir: Path, tmp: Path, repeat: int) -> list[dict]:
    """Whole-process wall time of ``orchestrate.py ... --no-plots`` against its loop time."""
    runs = []
    for i in range(repeat):
        out = tmp / f"proc{i}"
        t0, c0 = time.perf_counter(), _children_cpu()
        proc = subprocess.run([sys.executable, str(ROOT / "orchestrate.py"), str(SCENARIO),
                               "--fmu-dir", str(fmu_dir), "--out", str(out), "--force",
                               "--quiet", "--no-plots"], capture_output=True, text=True)
        wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
        if proc.returncode != 0:
            raise SystemExit(f"orchestrate.py failed ({proc.returncode}):\n{proc.stderr}")
        loop = json.loads((out / "summary.json").read_text())["timing"]["wall_time_s"]
        runs.append({"process_s": wall, "process_cpu_s": cpu, "loop_s": loop,
                     "ratio": wall / loop})
    return runs


# ---- soak: resident memory over a long run (issue 16) -------------------------------------
def _rss_kib() -> int:
    with open("/proc/self/status", encoding="ascii") as fh:
        return next(int(line.split()[1]) for line in fh if line.startswith("VmRSS:"))


def soak(fmu_dir: Path, stop_time: float, tmp: Path) -> dict:
    """VmRSS of this process along a ``stop_time`` run of the paper scenario (in process).

    An extra observer reads VmRSS every 5000 steps; the growth from step 1000 (FMUs loaded,
    first chunk written) to the last step, and per recorded row, is returned.
    """
    import yaml
    sys.path.insert(0, str(ROOT))
    from orchestrator import runner
    from orchestrator.master import Master, Observer
    doc = yaml.safe_load(SCENARIO.read_text())
    doc["run"]["stop_time"] = float(stop_time)
    for inst in doc["system"]["instances"].values():
        inst["fmu"] = str((fmu_dir / Path(inst["fmu"]).name).resolve())
    scen = tmp / "soak.yaml"
    scen.write_text(yaml.safe_dump(doc, sort_keys=False))
    seen: list[tuple[int, int]] = []

    class Rss(Observer):
        def on_sample(self, k: int, time: float) -> None:
            if k % 5000 == 0 or k == 1000:
                seen.append((k, _rss_kib()))

    class Watched(Master):
        def __init__(self, slaves, config, observers=()):
            super().__init__(slaves, config, [*observers, Rss()])
    plain, runner.Master = runner.Master, Watched
    try:
        rep = runner.run(runner.RunOptions(scenario=scen, out=tmp / "soak", force=True,
                                           plots=False, fmu_dir=fmu_dir))
    finally:
        runner.Master = plain
    steps = rep.summary["run"]["steps_done"]
    rss = dict(seen)
    base = rss.get(1000, seen[0][1])
    growth = (seen[-1][1] - base) * 1024
    return {"steps": steps, "rss_kib": seen, "growth_bytes": growth,
            "bytes_per_step": growth / max(steps - 1000, 1),
            "loop_s": rep.summary["timing"]["wall_time_s"]}


# ---- the controller-step figure (issue 15) -------------------------------------------------
def controller_step(samples: int = 1250, z_ref: float = 1.0) -> dict:
    """Thread CPU time [s] of the default controller's ``step`` per sample.

    The controller the FMU runs (``scv_qmm.latency_controller.make_controller`` with the
    default ``ControllerSettings()``: ``realtime_augmented``, ``command_latency`` auto) on the
    paper's 1 m depth step against the plant core (``scv_plant.PlantSimulator``, nominal
    cavity), Gauss-Seidel exchange (the command acts over the sample of its measurement),
    ``samples`` samples of 8 ms. Returns the per-sample CPU times and the statuses.
    """
    sys.path[:0] = [str(ROOT / "fmu_controller"), str(ROOT / "fmu_plant")]
    from scv_plant import PlantSimulator, VehicleParams
    from scv_qmm import ControllerSettings, kernels
    from scv_qmm.factory import make_controller
    ctl = make_controller(ControllerSettings())
    plant = PlantSimulator(VehicleParams(k_Rc=1.0), x0=(0.0, 0.0, 0.0, 0.0), dt=0.0005)
    cpu, statuses = [], []
    for k in range(samples):
        x = np.asarray(plant.x, dtype=float)
        c0 = time.thread_time()
        r = ctl.step(k * TS, x, z_ref)
        cpu.append(time.thread_time() - c0)
        statuses.append(int(r.status))
        plant.step(u=(float(r.u[0]), float(r.u[1])), h=TS)
    return {"cpu_s": cpu, "certified": sum(s == 0 for s in statuses), "samples": samples,
            "kernels": kernels.LIB is not None}


def report_controller(ctl: dict, unit: float) -> None:
    """Print the controller-step figure (thread CPU time, in the thread-CPU unit of the
    process that ran it)."""
    cpu = np.asarray(ctl["cpu_s"])
    unit = ctl.get("unit_s", unit)
    how = "compiled kernels" if ctl.get("kernels") else "numpy forms, no compiled kernels"
    print(f"controller step (default controller, {how}, thread CPU, {ctl['samples']} samples, "
          f"{ctl['certified']} certified; CPU unit {unit * 1e6:.2f} us in its process): median "
          f"{_fig(float(np.median(cpu)), unit)}, p99 {_fig(float(np.percentile(cpu, 99)), unit)}")


def _load() -> str:
    return "%.2f %.2f %.2f" % os.getloadavg()


def _fig(seconds: float, unit: float) -> str:
    return f"{seconds / unit:6.2f} units = {seconds * 1e3:.3f} ms"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fmu-dir", type=Path, default=ROOT / "build" / "fmus")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--samples", type=int, default=1250)
    p.add_argument("--no-cosim", action="store_true", help="skip the co-simulation figures")
    p.add_argument("--no-controller", action="store_true", help="skip the controller figure")
    p.add_argument("--soak", type=float, metavar="STOP_TIME",
                   help="only the soak: VmRSS along a paper_nominal run to STOP_TIME s "
                        "(600 s = 75,000 steps)")
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)
    res: dict = {"machine": f"{platform.platform()}, {platform.machine()}, "
                            f"{os.cpu_count()} cores (os.cpu_count), Python "
                            f"{platform.python_version()}, numpy {np.__version__}",
                 "load_start": _load(), "date": time.strftime("%Y-%m-%d %H:%M UTC",
                                                              time.gmtime())}
    if args.soak is not None:
        with tempfile.TemporaryDirectory(prefix="bench_soak_") as tmpname:
            res["soak"] = r = soak(args.fmu_dir, args.soak, Path(tmpname))
        print(f"soak ({res['load_start']} load): {r['steps']} steps in {r['loop_s']:.0f} s; "
              f"VmRSS from step 1000 to the end {r['growth_bytes'] / 1024:+.0f} KiB "
              f"({r['bytes_per_step']:.1f} B per step); samples (step, KiB): {r['rss_kib']}")
        if args.json:
            args.json.write_text(json.dumps(res, indent=1) + "\n")
        return 0
    unit_runs, cpu_unit_runs = measure_unit(), measure_unit(clock=time.thread_time)
    with tempfile.TemporaryDirectory(prefix="bench_step_") as tmpname:
        tmp = Path(tmpname)
        if not args.no_cosim:
            res["cosim"] = cosim_step(args.fmu_dir, args.repeat, tmp)
            res["startup"] = startup(args.fmu_dir, tmp, args.repeat)
        if not args.no_controller and args.no_cosim:
            res["controller"] = controller_step(args.samples)
        elif not args.no_controller:   # a fresh process: the FMUs left their scv_qmm loaded
            # with the compiled kernels (as shipped), then the numpy forms as the baseline
            for key, flag in (("controller", "1"), ("controller_numpy", "0")):
                child = tmp / f"{key}.json"
                subprocess.run([sys.executable, __file__, "--no-cosim", "--samples",
                                str(args.samples), "--json", str(child)], check=True,
                               capture_output=True, env={**os.environ, "SCV_QMM_KERNELS": flag})
                got = json.loads(child.read_text())
                res[key] = {**got["controller"], "unit_s": got["cpu_unit_s"]}
    unit_runs += measure_unit()
    cpu_unit_runs += measure_unit(clock=time.thread_time)
    unit, cpu_unit = float(np.median(unit_runs)), float(np.median(cpu_unit_runs))
    res.update(unit_s=unit, unit_batches_s=unit_runs, cpu_unit_s=cpu_unit, load_end=_load())
    print(f"machine: {res['machine']}\n{res['date']}; load average at start {res['load_start']}, "
          f"at end {res['load_end']}")
    print(f"unit (16x16 eigvalsh, median of {len(unit_runs)} batches): {unit * 1e6:.2f} us "
          f"(batches {min(unit_runs) * 1e6:.2f}..{max(unit_runs) * 1e6:.2f} us); in thread CPU "
          f"time {cpu_unit * 1e6:.2f} us")
    if "cosim" in res:
        c = res["cosim"]
        ps = c["per_step_s"]
        print(f"co-simulation step (paper_nominal --no-plots, loop / {c['steps']} steps, "
              f"{len(ps)} runs): median {_fig(float(np.median(ps)), unit)}, "
              f"best {_fig(min(ps), unit)}")
        pc = c["per_step_cpu_s"]
        print(f"  same runs, loop thread CPU time per step (in CPU units): median "
              f"{_fig(float(np.median(pc)), cpu_unit)}")
        print(f"  split (one run with timed doSteps, {_fig(c['split_loop_s'], unit)} per step):")
        for what, sec in c["split_s"].items():
            print(f"    {what:34s} {_fig(sec, unit)}")
        for r in res["startup"]:
            print(f"start-up: orchestrate.py process {r['process_s']:.2f} s (CPU "
                  f"{r['process_cpu_s']:.2f} s), loop {r['loop_s']:.2f} s, process / loop = "
                  f"{r['ratio']:.2f}")
    for key in ("controller", "controller_numpy"):
        if key in res:
            report_controller(res[key], cpu_unit)
    if args.json:
        args.json.write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
