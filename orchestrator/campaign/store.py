"""A campaign's output folder: manifest, finished rows, traces, the results table.

Layout (``docs/campaigns.md``)::

    campaign.json      manifest: digest (what the campaign computes), runs, factors, metrics
    rows.jsonl         one JSON line per finished run, appended (and fsync'ed) as runs finish:
                       the record a resumed campaign continues from
    traces/<id>.csv    decimated time series of each run (FMI cross-check style CSV)
    runs/<id>/         each run's folder, with keep_runs: true
    results.csv        the table, one row per finished run sorted by run id (+ results.parquet)

A run is *done* when its line is in ``rows.jsonl`` (its trace is written before the line). A
line cut short by an interruption is ignored, so the run is redone.
"""

from __future__ import annotations

import csv
import json
import math
import os
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..recorder import Table, read_csv, write_csv
from .errors import CampaignStateError
from .execute import RunResult, Trace
from .design import RunPoint
from .plan import CampaignPlan
from .schema import FIXED_COLUMNS

MANIFEST = "campaign.json"
ROWS = "rows.jsonl"
TRACES = "traces"
RUNS = "runs"
RESULTS_CSV = "results.csv"
RESULTS_PARQUET = "results.parquet"
FORMAT = "scv-campaign/1"


def _json_safe(x: Any) -> Any:
    """JSON-ready copy: NaN/inf become None, numpy scalars Python ones."""
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def row_of(point: RunPoint, result: RunResult) -> dict[str, Any]:
    """The ``rows.jsonl`` record of a finished run."""
    return _json_safe({"run_id": result.run_id, "values": point.values,
                       "metrics": result.metrics, "status": result.status,
                       "failure_kind": result.failure_kind, "failure": result.failure,
                       "summary_metrics": result.summary_metrics,
                       "wall_time_s": result.wall_time_s})


class CampaignStore:
    """The output folder of one campaign (see the module docstring).

    Parameters
    ----------
    out : Path
        The folder.
    plan : CampaignPlan
    resume : bool
        Continue the campaign already in ``out`` (same digest required).

    Raises
    ------
    CampaignStateError
        ``out`` holds other results, or another campaign (or this one without ``resume``).

    The constructor only checks and reads; :meth:`open` creates the folder and the manifest.
    """

    def __init__(self, out: Path, plan: CampaignPlan, resume: bool) -> None:
        self.out = out
        self.plan = plan
        self.rows: dict[str, dict[str, Any]] = {}
        self._points = {p.run_id: p for p in plan.runs}
        manifest = out / MANIFEST
        if out.exists() and not out.is_dir():
            raise CampaignStateError(f"output {out} exists and is not a folder")
        if manifest.is_file():
            self._check_manifest(manifest, resume)
            self.rows = self._read_rows()
        elif out.is_dir() and any(out.iterdir()):
            raise CampaignStateError(f"output folder {out} is not empty and holds no campaign "
                                     f"({MANIFEST}); choose another --out")

    def open(self) -> None:
        """Create the folder and the manifest if new; rewrite ``rows.jsonl`` cleanly (without
        a line cut short by an interruption, and without the rows dropped by
        :meth:`forget_failed`). Nothing is written before this call."""
        (self.out / TRACES).mkdir(parents=True, exist_ok=True)
        if not (self.out / MANIFEST).is_file():
            self._write_manifest(self.out / MANIFEST)
        self._rewrite_rows()

    # ---- manifest -------------------------------------------------------------------------
    def _write_manifest(self, path: Path) -> None:
        p = self.plan
        doc = {"format": FORMAT, "name": p.name, "campaign_file": p.source,
               "base_scenario": str(p.base_path), "digest": p.digest, "parts": p.parts,
               "runs": len(p.runs), "factors": list(p.factors), "metrics": list(p.metrics),
               "fmus": p.fmu_sha256, "orchestrator_version": __version__,
               "created": datetime.now(timezone.utc).isoformat(timespec="seconds")}
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        tmp.replace(path)

    def _check_manifest(self, path: Path, resume: bool) -> None:
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise CampaignStateError(f"{path} is unreadable ({exc}); choose another --out") \
                from None
        if not resume:
            raise CampaignStateError(
                f"output folder {self.out} already holds campaign '{old.get('name')}'; pass "
                "--resume to continue it, or --out DIR for a new one")
        if old.get("format") != FORMAT or old.get("digest") != self.plan.digest:
            what = {"scenario": "the base scenario, its overrides or the FMUs",
                    "runs": "the runs (factors, targets, values, seed)",
                    "outputs": "the collected outputs (metrics, trace, keep_runs)"}
            differ = [what[k] for k, v in self.plan.parts.items()
                      if (old.get("parts") or {}).get(k) != v] or ["the format"]
            raise CampaignStateError(
                f"cannot resume: {self.out} holds a different campaign ('{old.get('name')}'; "
                f"differs in {', '.join(differ)}); use another --out for this one")

    # ---- rows -------------------------------------------------------------------------------
    def _read_rows(self) -> dict[str, dict[str, Any]]:
        path = self.out / ROWS
        rows: dict[str, dict[str, Any]] = {}
        if not path.is_file():
            return rows
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                row = json.loads(line)
            except ValueError:
                continue                   # cut short by an interruption: the run is redone
            if isinstance(row, dict) and row.get("run_id") in self._points:
                rows[row["run_id"]] = row
        return rows

    def _rewrite_rows(self) -> None:
        path = self.out / ROWS
        tmp = path.with_suffix(".tmp")
        with open(tmp, "w", encoding="utf-8") as fh:
            for run_id in sorted(self.rows):
                fh.write(json.dumps(self.rows[run_id], allow_nan=False) + "\n")
        tmp.replace(path)

    def forget_failed(self) -> int:
        """Drop the failed rows (``--retry-failed``; on disk at :meth:`open`); how many."""
        failed = [k for k, r in self.rows.items() if r["status"] != "ok"]
        for k in failed:
            del self.rows[k]
        return len(failed)

    def record(self, result: RunResult) -> dict[str, Any] | None:
        """Write the run's trace, then append its row (flushed to disk); returns the row.

        An interrupted run is not a property of the run: nothing is written (None), so it is
        redone on resume.
        """
        if result.failure_kind == "interrupted":
            return None
        if result.trace is not None:
            self._write_trace(result.run_id, result.trace)
        row = row_of(self._points[result.run_id], result)
        with open(self.out / ROWS, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(row, allow_nan=False) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        self.rows[result.run_id] = row
        return row

    # ---- traces -----------------------------------------------------------------------------
    def trace_path(self, run_id: str) -> Path:
        return self.out / TRACES / f"{run_id}.csv"

    def _write_trace(self, run_id: str, trace: Trace) -> None:
        path = self.trace_path(run_id)
        tmp = path.with_suffix(".tmp")
        write_csv(Table(trace.names, trace.time, trace.values), tmp)
        tmp.replace(path)

    def read_trace(self, run_id: str) -> Table | None:
        path = self.trace_path(run_id)
        return read_csv(path) if path.is_file() else None

    def run_dir(self, run_id: str) -> Path:
        return self.out / RUNS / run_id

    # ---- results table ----------------------------------------------------------------------
    def columns(self) -> list[str]:
        return ["run_id", *self.plan.factors, *self.plan.metrics, *FIXED_COLUMNS[1:]]

    def table_rows(self) -> list[dict[str, Any]]:
        """The finished runs as flat records (column -> value), sorted by run id."""
        out = []
        for run_id in sorted(self.rows):
            r = self.rows[run_id]
            out.append({"run_id": run_id, **r["values"], **r["metrics"], "status": r["status"],
                        "failure_kind": r["failure_kind"], "failure": r["failure"]})
        return out

    def write_table(self) -> list[Path]:
        """Write ``results.csv`` (and ``results.parquet`` when pyarrow is installed)."""
        rows, cols = self.table_rows(), self.columns()
        written = [self.out / RESULTS_CSV]
        with open(written[0], "w", encoding="utf-8", newline="") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(cols)
            for row in rows:
                w.writerow([_cell(row.get(c)) for c in cols])
        parquet = write_parquet(rows, cols, self.out / RESULTS_PARQUET)
        return written + ([parquet] if parquet else [])


def _cell(x: Any) -> str:
    """CSV cell: empty for None, true/false, 17-digit floats (repr), JSON for containers."""
    if x is None:
        return ""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return repr(x)
    if isinstance(x, (dict, list)):
        return json.dumps(x, sort_keys=True)
    return str(x)


def _arrow_type(values: list[Any]) -> Any:
    import pyarrow as pa
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.bool_()
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.int64()
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return pa.float64()
    return pa.string()


def write_parquet(rows: list[dict[str, Any]], cols: list[str], path: Path) -> Path | None:
    """Write the table as Parquet; None (nothing written) when pyarrow is missing."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    arrays, fields = [], []
    for c in cols:
        values = [r.get(c) for r in rows]
        kind = _arrow_type(values)
        if kind == pa.string():
            values = [None if v is None else (v if isinstance(v, str) else _cell(v))
                      for v in values]
        elif kind == pa.float64():
            values = [None if v is None else float(v) for v in values]
        arrays.append(pa.array(values, type=kind))
        fields.append(pa.field(c, kind))
    pq.write_table(pa.Table.from_arrays(arrays, schema=pa.schema(fields)), path)
    return path
