"""Reference results for the system tests: comparison, and regeneration on explicit request only.

Regenerate (never done implicitly by a test)::

    .venv/bin/python -m orchestrator.reference scenarios/paper_*.yaml \\
        [--fmu-dir build/fmus] [--dest tests/system/reference]

Each scenario runs in a fresh subprocess (pythonfmu FMUs share the host interpreter, so one
process per run), and its ``result.csv`` and ``summary.json`` are copied to
``<dest>/<name>.csv`` and ``<dest>/<name>.summary.json``. A run an FMU stopped (exit 3) is
stored too: a partial result is the honest reference of a scenario that fails.

Comparison: same time grid (to 1e-9 s), every reference column present, and per Real column
max |actual - reference| <= atol + rtol * max |reference|; Integer columns (contact, status) may
differ in at most ``int_mismatch`` of the rows; columns matching ``ignore`` (wall-clock
dependent: ``*.solve_time``) are skipped.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .recorder import Table, read_csv

#: Columns never compared: they measure wall time, not the model.
DEFAULT_IGNORE = ("*.solve_time",)
DEFAULT_DEST = Path("tests/system/reference")


@dataclass(frozen=True)
class Tolerance:
    """Comparison tolerances."""

    rtol: float = 1e-4
    """Relative to the reference column's peak magnitude."""
    atol: float = 1e-9
    """Absolute floor (a column that is zero throughout)."""
    int_mismatch: float = 0.0
    """Fraction of rows in which an Integer column may differ."""
    time_tol: float = 1e-9
    """Time grids must agree to this [s]."""


def compare_tables(actual: Table, reference: Table, tol: Tolerance = Tolerance(),
                   ignore: Sequence[str] = DEFAULT_IGNORE) -> list[str]:
    """Compare two result tables; returns readable mismatches (empty when they agree).

    Parameters
    ----------
    actual, reference : Table
        As read by :func:`orchestrator.recorder.read_csv`.
    tol : Tolerance
    ignore : sequence of str
        fnmatch patterns of column names to skip.
    """
    problems: list[str] = []
    if actual.time.shape != reference.time.shape:
        last = [float(x.time[-1]) if len(x.time) else None for x in (actual, reference)]
        problems.append(f"time grid: {len(actual.time)} rows, reference has "
                        f"{len(reference.time)} (last t {last[0]} vs {last[1]})")
        return problems
    if len(actual.time) and np.max(np.abs(actual.time - reference.time)) > tol.time_tol:
        problems.append("time grid differs from the reference")
        return problems
    for j, name in enumerate(reference.names):
        if any(fnmatch.fnmatchcase(name, pat) for pat in ignore):
            continue
        if name not in actual.names:
            problems.append(f"{name}: missing column")
            continue
        a, r = actual.column(name), reference.values[:, j]
        if len(r) == 0:
            continue
        if reference.integer and reference.integer[j]:
            bad = np.count_nonzero(a != r)
            if bad > tol.int_mismatch * len(r):
                i = int(np.flatnonzero(a != r)[0])
                problems.append(f"{name}: differs in {bad} of {len(r)} rows (first at t = "
                                f"{reference.time[i]:.6g} s: {a[i]:g} vs {r[i]:g})")
            continue
        if not (np.all(np.isfinite(a) == np.isfinite(r))):
            problems.append(f"{name}: non-finite values differ from the reference")
            continue
        finite = np.isfinite(r)
        err = np.where(finite, np.abs(a - r), 0.0)
        bound = tol.atol + tol.rtol * (float(np.max(np.abs(r[finite]))) if finite.any() else 0.0)
        i = int(np.argmax(err))
        if err[i] > bound:
            problems.append(f"{name}: max |error| {err[i]:.3g} at t = {reference.time[i]:.6g} s "
                            f"exceeds {bound:.3g} (value {a[i]:.6g}, reference {r[i]:.6g})")
    return problems


def compare_csv(actual: str | Path, reference: str | Path, tol: Tolerance = Tolerance(),
                ignore: Sequence[str] = DEFAULT_IGNORE) -> list[str]:
    """:func:`compare_tables` on two CSV files."""
    return compare_tables(read_csv(actual), read_csv(reference), tol, ignore)


def regenerate(scenario: Path, dest: Path, fmu_dir: Path | None = None) -> tuple[Path, Path]:
    """Run one scenario in a subprocess and store its result as the reference.

    Returns
    -------
    (Path, Path)
        The reference CSV and summary written.

    Raises
    ------
    RuntimeError
        The run failed before producing results (exit status other than 0 or 3).
    """
    with tempfile.TemporaryDirectory(prefix="orchestrator-ref-") as tmp:
        out = Path(tmp) / "out"
        cmd = [sys.executable, "-m", "orchestrator", str(scenario), "--out", str(out), "--quiet",
               "--no-plots"]
        if fmu_dir is not None:
            cmd += ["--fmu-dir", str(fmu_dir)]
        env = dict(os.environ)     # the child finds this package wherever it is run from
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(Path(__file__).resolve().parents[1]),
                                                          env.get("PYTHONPATH", "")]))
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False, env=env)
        if proc.returncode not in (0, 3) or not (out / "summary.json").is_file():
            raise RuntimeError(f"{scenario}: run failed (exit {proc.returncode}):\n"
                               f"{proc.stderr.strip()}")
        name = json.loads((out / "summary.json").read_text(encoding="utf-8"))["scenario"]
        dest.mkdir(parents=True, exist_ok=True)
        csv_path, summary_path = dest / f"{name}.csv", dest / f"{name}.summary.json"
        shutil.copyfile(out / "result.csv", csv_path)
        shutil.copyfile(out / "summary.json", summary_path)
        if proc.returncode == 3:
            print(f"note: {scenario} stopped early; stored as such: {proc.stderr.strip()}")
    return csv_path, summary_path


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: regenerate the reference results of the given scenarios."""
    p = argparse.ArgumentParser(prog="python -m orchestrator.reference",
                                description="Regenerate reference results (explicit only).")
    p.add_argument("scenarios", nargs="+", type=Path)
    p.add_argument("--fmu-dir", type=Path, help="FMU override folder (else $SCV_FMU_DIR)")
    p.add_argument("--dest", type=Path, default=DEFAULT_DEST,
                   help=f"where to write the references (default {DEFAULT_DEST})")
    args = p.parse_args(argv)
    status = 0
    for scenario in args.scenarios:
        try:
            written = regenerate(scenario, args.dest, args.fmu_dir)
        except RuntimeError as exc:
            print(f"error: {exc}", file=sys.stderr)
            status = 1
            continue
        print(f"{scenario}: wrote {written[0]} and {written[1]}")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
