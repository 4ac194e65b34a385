"""Benchmark: parallel efficiency of ``orchestrate sweep`` with 2 workers against 1.

Target (issue 7): efficiency T1 / (2 T2) >= 80 % on the 2-core reference machine, T_n the wall
time of the same campaign with n workers. The campaign runs the two tiny pythonfmu test FMUs
(``tests/system/tiny_fmus``, built into a temporary folder) with a long stop time, so each run is
a few seconds of real work (a fresh process: interpreter start, FMU load, ~40 000 master steps
through fmpy and pythonfmu, result.csv, summary.json), and varies the plant gain k over
``--runs`` values. Both campaigns run in the same invocation (the 1-worker one is the baseline)
and must give identical ``results.csv`` files.

With ``--project-fmus DIR`` the campaign is the project's closed loop instead: the paper's
nominal scenario with the controller in its ``realtime`` mode, k_Rc over [0.8, 1.2], 10 s per run.

Printed: the machine's CPU count and load average, then per executor and worker count the wall
time of the runs (the campaign's executor phase, from report.json) and of the whole
``orchestrate sweep`` process, the mean wall time of one run, the CPU time per run (user + sys of
all processes: it stays constant when runs do not get in each other's way) and the cores the
sweep used (CPU time / wall time), the load average
before the sweep and a CPU probe after it (how many cores two CPU-bound processes got: 2.0 on an
idle 2-core machine; less means other load, and then no campaign can reach 100 % on 2 workers
either), and the efficiency of 2 workers on both wall times. ``--repeat N`` alternates 1- and
2-worker sweeps N times and keeps the fastest of each.

Usage: ``.venv/bin/python bench/bench_campaign.py [--runs 8] [--stop-time S] [--repeat 1]
[--dask] [--project-fmus DIR]``
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "system" / "tiny_fmus"

BASE = """
name: bench_base
system:
  instances:
    controller: {fmu: fmus/OrchTinyController.fmu, parameters: {kp: 10.0, mode: p}}
    plant: {fmu: fmus/OrchTinyPlant.fmu, parameters: {k: 1.0, z0: 0.0}}
  connections:
    - {from: plant.z, to: controller.z}
    - {from: controller.delta_f, to: plant.delta_f}
run:
  stop_time: 1.0
  step_size: 0.01
  events:
    - {time: 0.0, set: {controller.z_ref: 1.0}}
"""

CAMPAIGN = """
name: bench_campaign
base: base.yaml
overrides: {{run: {{stop_time: {stop}, record: {{decimation: 10}}}}}}
vary:
  k: {{target: plant.k, linspace: {{start: 0.5, stop: 1.5, num: {runs}}}}}
"""

#: ``--project-fmus DIR``: the project's closed loop (paper_nominal, realtime controller).
PROJECT = """
name: bench_campaign_project
base: {base}
overrides:
  system: {{instances: {{controller: {{parameters: {{mode: realtime}}}}}}}}
  run: {{stop_time: {stop}}}
vary:
  k_Rc: {{target: plant.k_Rc, linspace: {{start: 0.8, stop: 1.2, num: {runs}}}}}
"""


def build(folder: Path) -> None:
    fmus = folder / "fmus"
    fmus.mkdir()
    for script in ("OrchTinyPlant.py", "OrchTinyController.py"):
        subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(TINY / script),
                        "-d", str(fmus)], check=True, capture_output=True, cwd=fmus)


SPIN = "import time; w, c = time.perf_counter(), time.process_time(); " \
       "sum(i * i for i in range(6_000_000)); " \
       "print(time.process_time() - c, time.perf_counter() - w)"


def cpu_probe() -> float:
    """Cores this benchmark gets: two CPU-bound spinners at once, their CPU time over the wall
    time. 2.0 on an idle 2-core machine; less when other work shares the cores (then no
    campaign can reach 100 % on 2 workers either)."""
    spinners = [subprocess.Popen([sys.executable, "-c", SPIN], stdout=subprocess.PIPE,
                                 text=True) for _ in range(2)]
    cpu_wall = [tuple(map(float, p.communicate()[0].split())) for p in spinners]
    return sum(c for c, _ in cpu_wall) / max(w for _, w in cpu_wall)


def sweep(folder: Path, executor: str, workers: int, fmu_dir: Path | None) -> dict:
    out = folder / f"out-{executor}-{workers}"
    shutil.rmtree(out, ignore_errors=True)
    load = os.getloadavg()[0]
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(ROOT / "orchestrate.py"), "sweep",
                           str(folder / "camp.yaml"), "--out", str(out), "--workers",
                           str(workers), "--executor", executor, "--quiet", "--no-plots",
                           *(["--fmu-dir", str(fmu_dir)] if fmu_dir else [])],
                          capture_output=True, text=True, cwd=folder)
    total = time.perf_counter() - t0
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    if proc.returncode != 0:
        raise SystemExit(f"sweep failed ({proc.returncode}):\n{proc.stderr}")
    report = json.loads((out / "report.json").read_text())
    if report["runs"]["ok"] != report["runs"]["planned"]:
        raise SystemExit(f"{report['runs']['failed']} runs failed: {report['failed_runs']}")
    return {"executor": executor, "workers": workers, "process_s": total,
            "runs_s": report["timing"]["session_wall_time_s"],
            "run_mean_s": report["timing"]["run_wall_time_s_mean"],
            "cpu_s": cpu, "probe": cpu_probe(), "load_before": load,
            "csv": (out / "results.csv").read_text()}


def pair(folder: Path, executor: str, repeat: int, fmu_dir: Path | None) -> tuple[dict, dict]:
    """The fastest of ``repeat`` sweeps with 1 and with 2 workers, alternated (1, 2, 1, 2, ...)
    so that a change of the machine's load hits both worker counts alike."""
    ones, twos = [], []
    for _ in range(repeat):
        ones.append(sweep(folder, executor, 1, fmu_dir))
        twos.append(sweep(folder, executor, 2, fmu_dir))
    return min(ones, key=lambda r: r["runs_s"]), min(twos, key=lambda r: r["runs_s"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=8, help="runs in the campaign (default 8)")
    ap.add_argument("--stop-time", type=float, default=None,
                    help="simulated time of a run [s] (default 400 at h = 0.01 s for the tiny "
                         "FMUs, 10 for --project-fmus)")
    ap.add_argument("--repeat", type=int, default=1,
                    help="sweeps per worker count, the fastest counts (default 1)")
    ap.add_argument("--dask", action="store_true", help="also time the Dask LocalCluster")
    ap.add_argument("--project-fmus", type=Path, metavar="DIR",
                    help="bench the project's closed loop instead (SupercavPlant.fmu and "
                         "QMMController.fmu from DIR; paper_nominal, realtime controller, k_Rc "
                         "over [0.8, 1.2]); --stop-time then defaults to 10 s")
    args = ap.parse_args()
    results = []
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmp:
        folder = Path(tmp)
        if args.project_fmus:
            stop = 10.0 if args.stop_time is None else args.stop_time
            step = 0.008
            text = PROJECT.format(base=ROOT / "scenarios" / "paper_nominal.yaml", stop=stop,
                                  runs=args.runs)
            what = "the project's closed loop (realtime controller)"
        else:
            stop = 400.0 if args.stop_time is None else args.stop_time
            step = 0.01
            build(folder)
            (folder / "base.yaml").write_text(BASE)
            text = CAMPAIGN.format(stop=stop, runs=args.runs)
            what = "the tiny test FMUs"
        (folder / "camp.yaml").write_text(text)
        print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at the "
              f"start; CPU probe {cpu_probe():.2f} cores")
        for executor in ("local", "dask") if args.dask else ("local",):
            one, two = pair(folder, executor, args.repeat, args.project_fmus)
            if one["csv"] != two["csv"]:
                raise SystemExit(f"{executor}: results differ between 1 and 2 workers")
            results += [one, two]
            eff = one["runs_s"] / (2 * two["runs_s"])
            eff_total = one["process_s"] / (2 * two["process_s"])
            print(f"{executor}: {args.runs} runs of {stop:g} s simulated ({stop / step:.0f} "
                  f"steps each) with {what}")
            for label, r in (("1 worker ", one), ("2 workers", two)):
                print(f"  {label}: runs {r['runs_s']:6.2f} s, whole sweep {r['process_s']:6.2f} s,"
                      f" mean run {r['run_mean_s']:5.2f} s, CPU {r['cpu_s'] / args.runs:5.2f} s "
                      f"per run, cores used {r['cpu_s'] / r['process_s']:.2f}; load before "
                      f"{r['load_before']:.2f}, CPU probe after {r['probe']:.2f} cores")
            print(f"  efficiency T1/(2 T2): runs {100 * eff:.1f} %, whole sweep "
                  f"{100 * eff_total:.1f} % (target >= 80 %); results identical: yes")
            print(f"  CPU per run, 1 worker / 2 workers: {100 * one['cpu_s'] / two['cpu_s']:.1f} %"
                  " (estimates the efficiency on 2 idle cores, where wall time ~ CPU time; "
                  "a wall-time efficiency far below it means other work held the cores)")
    print(f"machine at the end: load average {os.getloadavg()[0]:.2f}")
    print(json.dumps([{k: v for k, v in r.items() if k != "csv"} for r in results]))


if __name__ == "__main__":
    main()
