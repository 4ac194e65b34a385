"""Two trees' ``bench_step.py`` figures, runs alternated, as medians (issue 15).

On a shared machine one run of ``bench/bench_step.py`` moves with whatever else runs; even its
unit (one 16x16 eigvalsh) can double between runs. This runs the bench of tree A (the baseline,
e.g. a worktree of an older commit with its FMUs built by its own ``build_fmus.py``) and of
tree B (default: this tree) alternately ``--runs`` times each, A first in odd rounds and B first
in even ones, and prints per figure the median, the smallest and the largest over the runs, with
the load average before and after: the baseline in the same run, as the figures need.

Usage::

    git worktree add /tmp/old <commit> && (cd /tmp/old && ../path/.venv/bin/python build_fmus.py
        --out /tmp/old_fmus && .venv/bin/python fmu_controller/scv_qmm/kernels.py)
    .venv/bin/python bench/bench_step_ab.py --a /tmp/old --a-fmus /tmp/old_fmus [--runs 6]
"""
from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: figure name -> pattern of bench_step.py's output (first group: the value)
FIGURES = {
    "controller step median [units]": r"controller, compiled kernels.*?median\s+([\d.]+) units",
    "controller step p99 [units]": r"controller, compiled kernels.*?p99\s+([\d.]+) units",
    "same, numpy forms, median [units]": r"numpy forms, no compiled.*?median\s+([\d.]+) units",
    "co-simulation step [units]": r"co-simulation step.*?median\s+([\d.]+) units",
    "co-simulation step [ms]": r"co-simulation step.*?median\s+[\d.]+ units = ([\d.]+) ms",
    "controller doStep [units]": r"fmi2DoStep controller\s+([\d.]+)",
    "plant doStep [units]": r"fmi2DoStep plant\s+([\d.]+)",
    "unit [us]": r"unit \(16x16[^:]*: ([\d.]+) us",
    "process [s]": r"start-up: orchestrate.py process ([\d.]+) s",
    "loop [s]": r"start-up: .*?loop ([\d.]+) s",
}


def run(tree: Path, fmus: Path, repeat: int) -> str:
    """One ``bench_step.py`` run of ``tree`` on ``fmus`` (this interpreter), its output."""
    proc = subprocess.run([sys.executable, str(tree / "bench" / "bench_step.py"), "--repeat",
                           str(repeat), "--fmu-dir", str(fmus)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"bench_step.py of {tree} failed:\n{proc.stderr[-2000:]}")
    return proc.stdout


def figures(out: str) -> dict[str, list[float]]:
    """Every value of each figure in one run's output (the start-up lines repeat)."""
    return {name: [float(v) for v in re.findall(pat, out)] for name, pat in FIGURES.items()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--a", type=Path, required=True, help="baseline tree")
    p.add_argument("--a-fmus", type=Path, required=True, help="the baseline tree's FMUs")
    p.add_argument("--b", type=Path, default=ROOT, help="tree to compare (default: this one)")
    p.add_argument("--b-fmus", type=Path, default=None, help="default: B/build/fmus")
    p.add_argument("--runs", type=int, default=6, help="runs of each tree")
    p.add_argument("--repeat", type=int, default=2, help="bench_step.py --repeat")
    args = p.parse_args(argv)
    trees = {"A": (args.a, args.a_fmus), "B": (args.b, args.b_fmus or args.b / "build" / "fmus")}
    got: dict[str, dict[str, list[float]]] = {k: {n: [] for n in FIGURES} for k in trees}
    print("load average at start: %.2f %.2f %.2f" % os.getloadavg())
    for i in range(args.runs):
        for key in ("A", "B") if i % 2 == 0 else ("B", "A"):
            for name, values in figures(run(*trees[key], args.repeat)).items():
                got[key][name] += values
    print("load average at end:   %.2f %.2f %.2f" % os.getloadavg())
    for key, (tree, fmus) in trees.items():
        print(f"{key}: {tree} (FMUs {fmus})")
    print(f"{'figure':32s} {'A median (min-max)':>24s} {'B median (min-max)':>24s}")
    for name in FIGURES:
        cells = [f"{statistics.median(v):.3g} ({min(v):.3g}-{max(v):.3g})" if v else "-"
                 for v in (got["A"][name], got["B"][name])]
        print(f"{name:32s} {cells[0]:>24s} {cells[1]:>24s}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
