"""Do two builds of the FMUs give the same trajectories? Every shipped scenario, bit for bit.

Runs ``orchestrate.py SCENARIO --no-plots --fmu-dir DIR`` for each scenario in ``scenarios/``
(or the ones given) once with ``--a`` and once with ``--b``, then compares every recorded
column of the result tables (but the wall-time columns) exactly (float64 bit patterns) and reports, per scenario, the
largest absolute and relative difference where they differ. Use it to prove that a refactor
changed no behaviour: build the FMUs of the old commit into one folder (``build_fmus.py --out``
in a worktree of that commit) and of the new one into another.

Usage::

    .venv/bin/python bench/compare_builds.py --a /tmp/fmus_old --b build/fmus [NAME ...]

Exit status 0 when every scenario is identical, 1 otherwise.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def run(scenario: Path, fmu_dir: Path, out: Path) -> Path:
    cmd = [sys.executable, str(ROOT / "orchestrate.py"), str(scenario), "--no-plots", "--quiet",
           "--fmu-dir", str(fmu_dir), "--out", str(out), "--force"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if proc.returncode not in (0, 3):
        raise RuntimeError(f"{scenario.name}: exit {proc.returncode}: {proc.stderr[-400:]}")
    return out


TIMING = ("solve_time",)
"""Columns that are wall times (differ from run to run by nature; not compared)."""


def tables(folder: Path) -> dict[str, dict[str, np.ndarray]]:
    """``{csv path: {column: values}}`` of a result folder (timing columns left out)."""
    out = {}
    for f in sorted(folder.rglob("*.csv")):
        with f.open(encoding="utf-8") as fh:
            names = fh.readline().strip().split(",")
        data = np.atleast_2d(np.genfromtxt(f, delimiter=",", skip_header=1, dtype=float))
        out[str(f.relative_to(folder))] = {n: data[:, i] for i, n in enumerate(names)
                                           if not any(t in n for t in TIMING)}
    return out


def compare(a: dict, b: dict) -> list[str]:
    diffs = []
    for name in sorted(set(a) | set(b)):
        if name not in a or name not in b:
            diffs.append(f"{name}: only in {'a' if name in a else 'b'}")
            continue
        ta, tb = a[name], b[name]
        if list(ta) != list(tb) or len(next(iter(ta.values()))) != len(next(iter(tb.values()))):
            diffs.append(f"{name}: columns or rows differ")
            continue
        for col in ta:
            x, y = ta[col], tb[col]
            same = (x.view(np.int64) == y.view(np.int64)) | (np.isnan(x) & np.isnan(y))
            if not np.all(same):
                d = np.abs(x - y)
                rel = d / np.maximum(np.abs(x), 1e-300)
                diffs.append(f"{name}:{col}: {int(np.sum(~same))} rows differ, max abs "
                             f"{np.nanmax(d):.3g}, max rel {np.nanmax(rel):.3g}")
    return diffs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a", type=Path, required=True, help="first FMU folder")
    ap.add_argument("--b", type=Path, required=True, help="second FMU folder")
    ap.add_argument("names", nargs="*", help="scenario names (default: all in scenarios/)")
    args = ap.parse_args()
    scen = sorted((ROOT / "scenarios").glob("*.yaml"))
    if args.names:
        scen = [s for s in scen if s.stem in args.names]
    bad = 0
    with tempfile.TemporaryDirectory(prefix="compare-builds-") as tmp:
        for s in scen:
            ra = run(s, args.a.resolve(), Path(tmp) / "a" / s.stem)
            rb = run(s, args.b.resolve(), Path(tmp) / "b" / s.stem)
            diffs = compare(tables(ra), tables(rb))
            bad += bool(diffs)
            print(f"{s.stem}: {'identical' if not diffs else 'DIFFERENT'}", flush=True)
            for d in diffs[:12]:
                print(f"    {d}")
    print(f"{len(scen) - bad} of {len(scen)} scenarios identical bit for bit")
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
