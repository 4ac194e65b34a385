"""Campaign figures (matplotlib ``Figure``, no pyplot): z(t) envelope, metric histograms, failure map.

- ``envelope_z.png``: the first trace signal (the depth z by default) over the ok runs on the
  first ok run's time grid: min-max band, 5-95 % band, median, the reference (dashed; its band
  when it varies) and the failed runs' partial traces in red.
- ``histograms.png``: one histogram per reported metric that has values (ok runs).
- ``failure_map.png``: the runs over one or two factors (``report.failure_map``, default the
  first two): ok and settled, ok but not settled, failed. Text-valued factors get one tick per
  value.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..recorder import Table
from .plan import CampaignPlan
from .report import _number, metric_names, metric_value

ENVELOPE = "envelope_z.png"
HISTOGRAMS = "histograms.png"
FAILURE_MAP = "failure_map.png"


def _figure(**kw: Any) -> Any:
    """A matplotlib Figure: no GUI backend, no global figure state (as orchestrator.plots)."""
    from matplotlib.figure import Figure
    return Figure(**kw)


def _save(fig: Any, path: Path, ax: Any = None) -> bool:
    """Grid and legend on ``ax`` (if given), tight layout, write the PNG."""
    if ax is not None:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return True


def plot_envelope(path: Path, name: str, traces: dict[str, tuple[str, Table]]) -> bool:
    """Envelope of z(t); ``traces``: run id -> (status, trace). False when nothing to draw."""
    ok = [t for s, t in traces.values() if s == "ok" and len(t.time)]
    if not ok:
        return False
    grid = max(ok, key=lambda t: len(t.time)).time
    z = np.array([np.interp(grid, t.time, t.values[:, 0]) for t in ok])
    fig = _figure(figsize=(9, 5))
    ax = fig.subplots()
    ax.fill_between(grid, z.min(0), z.max(0), color="C0", alpha=0.18, label="min-max")
    if len(ok) >= 3:
        ax.fill_between(grid, np.percentile(z, 5, 0), np.percentile(z, 95, 0), color="C0",
                        alpha=0.35, label="5-95 %")
    ax.plot(grid, np.median(z, 0), color="C0", linewidth=1.5, label=f"median of {len(ok)} ok")
    refs = [t for t in ok if t.values.shape[1] > 1]
    if refs:
        r = np.array([np.interp(grid, t.time, t.values[:, 1]) for t in refs])
        ax.step(grid, r.max(0), where="post", color="k", linestyle="--", linewidth=1.0,
                label=refs[0].names[1])
        if np.ptp(r, axis=0).max() > 0:
            ax.step(grid, r.min(0), where="post", color="k", linestyle="--", linewidth=1.0)
    failed = [t for s, t in traces.values() if s != "ok" and len(t.time)]
    for i, t in enumerate(failed):
        ax.plot(t.time, t.values[:, 0], color="red", linewidth=0.8,
                label=f"{len(failed)} failed" if i == 0 else None)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ok[0].names[0])
    ax.set_title(f"{name}: {ok[0].names[0]} over {len(ok)} runs")
    return _save(fig, path, ax)


def plot_histograms(path: Path, plan: CampaignPlan, rows: list[dict[str, Any]]) -> bool:
    """One histogram per metric with values over the ok runs."""
    ok = [r for r in rows if r["status"] == "ok"]
    data = {}
    for m in metric_names(plan):
        vals = [v for v in (_number(metric_value(r, m)) for r in ok) if v is not None]
        if vals:
            data[m] = vals
    if not data:
        return False
    cols = min(3, len(data))
    nrows = math.ceil(len(data) / cols)
    fig = _figure(figsize=(4 * cols, 3 * nrows))
    axes = fig.subplots(nrows, cols, squeeze=False)
    for ax, (m, vals) in zip(axes.flat, data.items()):
        ax.hist(vals, bins=min(30, max(5, int(math.sqrt(len(vals))) * 2)), color="C0",
                edgecolor="white")
        ax.set_title(f"{m} (n={len(vals)})", fontsize=9)
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(data):]:
        ax.set_visible(False)
    fig.suptitle(f"{plan.name}: metrics over {len(ok)} ok runs")
    return _save(fig, path)


def _axis(values: list[Any]) -> tuple[np.ndarray, list[str] | None]:
    """Positions of factor values on an axis; text values get categories."""
    nums = [_number(v) for v in values]
    if all(n is not None for n in nums):
        return np.array(nums, dtype=float), None
    cats = list(dict.fromkeys(str(v) for v in values))
    return np.array([cats.index(str(v)) for v in values], dtype=float), cats


def plot_failure_map(path: Path, plan: CampaignPlan, rows: list[dict[str, Any]]) -> bool:
    """The runs over one or two factors, marked by outcome."""
    factors = list(plan.campaign.report.failure_map or list(plan.factors)[:2])
    if not rows or not factors:
        return False
    x, xcats = _axis([r["values"][factors[0]] for r in rows])
    if len(factors) > 1:
        y, ycats = _axis([r["values"][factors[1]] for r in rows])
    else:
        y, ycats = np.zeros(len(rows)), None
    kinds = np.array(["failed" if r["status"] != "ok" else
                      ("not settled" if metric_value(r, "settling_time_s") is None else "ok")
                      for r in rows])
    fig = _figure(figsize=(7, 5 if len(factors) > 1 else 2.5))
    ax = fig.subplots()
    styles = {"ok": ("o", "tab:green"), "not settled": ("^", "tab:orange"),
              "failed": ("x", "tab:red")}
    for kind, (marker, color) in styles.items():
        sel = kinds == kind
        if sel.any():
            ax.scatter(x[sel], y[sel], marker=marker, color=color, s=40,
                       label=f"{kind} ({int(sel.sum())})")
    ax.set_xlabel(factors[0])
    if xcats:
        ax.set_xticks(range(len(xcats)), xcats)
    if len(factors) > 1:
        ax.set_ylabel(factors[1])
        if ycats:
            ax.set_yticks(range(len(ycats)), ycats)
    else:
        ax.set_yticks([])
    ax.set_title(f"{plan.name}: outcome of {len(rows)} runs")
    return _save(fig, path, ax)
