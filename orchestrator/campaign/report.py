"""The aggregate report of a campaign: ``report.json`` and ``report.md`` (pure functions).

Statistics are over the runs with status ``ok`` (a failed run's partial metrics describe a run
cut short, so they are left out of the distributions; the failures are counted and listed
instead). Percentiles are numpy's linear interpolation. For each metric, ``n`` counts the ok runs
that have a value and ``missing`` those that have none (for the settling time: not settled
within the run); metrics whose values are not numbers (``completed``) are left out. The key
step-response metrics are always reported, from each run's full ``summary.json`` metrics,
whether or not they are collected as columns.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from .plan import CampaignPlan

#: Metrics the report always covers (keys of summary.json's ``metrics``).
KEY_METRICS = ("settling_time_s", "overshoot_percent", "peak_abs_delta_f_deg",
               "peak_abs_delta_c_deg", "last_contact_time_s", "fallback_count")
REPORT_JSON = "report.json"
REPORT_MD = "report.md"
#: Failed runs listed in report.md (all are in report.json).
MD_FAILURES = 20


def _number(x: Any) -> float | None:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    return float(x) if math.isfinite(x) else None


def metric_value(row: dict[str, Any], name: str) -> Any:
    """A metric of a row: its collected column, else its summary's metrics section."""
    if name in row.get("metrics", {}):
        return row["metrics"][name]
    return (row.get("summary_metrics") or {}).get(name)


def metric_names(plan: CampaignPlan) -> list[str]:
    """The reported metrics: the key ones, then the other collected ones."""
    return list(dict.fromkeys([*KEY_METRICS, *plan.metrics]))


def stats(values: list[float], run_ids: list[str], missing: int,
          percentiles: list[float]) -> dict[str, Any]:
    """Count, mean, std, min, percentiles, max and the run with the largest value."""
    out: dict[str, Any] = {"n": len(values), "missing": missing}
    if not values:
        return out
    a = np.asarray(values)
    out.update(mean=float(a.mean()), std=float(a.std(ddof=1)) if len(a) > 1 else 0.0,
               min=float(a.min()))
    for q in percentiles:
        out[f"p{q:g}"] = float(np.percentile(a, q))
    out["max"] = float(a.max())
    out["max_run"] = run_ids[int(np.argmax(a))]
    return out


def _factor_summary(plan: CampaignPlan, rows: list[dict[str, Any]]) -> dict[str, Any]:
    out = {}
    for name, factor in plan.campaign.vary.items():
        values = [p.values[name] for p in plan.runs]
        nums = [_number(v) for v in values]
        entry: dict[str, Any] = {"kind": factor.kind, "targets": list(factor.targets)}
        if all(n is not None for n in nums):
            entry.update(min=min(nums), max=max(nums))  # type: ignore[type-var]
        distinct = list(dict.fromkeys(values))
        if len(distinct) <= 20:
            entry["values"] = distinct
        out[name] = entry
    return out


def build_report(plan: CampaignPlan, rows: list[dict[str, Any]], wall_time_s: float | None
                 ) -> dict[str, Any]:
    """The content of ``report.json`` from the finished rows (sorted by run id)."""
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] != "ok"]
    pct = list(plan.campaign.report.percentiles)
    metrics = {}
    for name in metric_names(plan):
        raw = [metric_value(r, name) for r in ok]
        if any(v is not None for v in raw) and all(_number(v) is None for v in raw):
            continue                       # not a number (e.g. completed): no distribution
        pairs = [(_number(v), r["run_id"]) for v, r in zip(raw, ok)]
        vals = [(v, i) for v, i in pairs if v is not None]
        metrics[name] = stats([v for v, _ in vals], [i for _, i in vals],
                              len(pairs) - len(vals), pct)
    by_status: Counter[str] = Counter()
    with_fallbacks = 0
    for r in ok:
        sm = r.get("summary_metrics") or {}
        by_status.update({k: int(v) for k, v in (sm.get("fallbacks_by_status") or {}).items()})
        with_fallbacks += bool(sm.get("fallback_count"))
    contact = [r for r in ok if metric_value(r, "last_contact_time_s") is not None]
    walls = [r.get("wall_time_s") or 0.0 for r in rows]
    return {
        "campaign": plan.name, "description": plan.campaign.description,
        "campaign_file": plan.source, "base_scenario": str(plan.base_path),
        "digest": plan.digest, "complete": len(rows) == len(plan.runs),
        "runs": {"planned": len(plan.runs), "done": len(rows), "ok": len(ok),
                 "failed": len(failed),
                 "failure_rate": len(failed) / len(rows) if rows else None,
                 "failures_by_kind": dict(sorted(Counter(r["failure_kind"] for r in failed)
                                                 .items())),
                 "not_settled": metrics["settling_time_s"]["missing"],
                 "with_planing_contact": len(contact),
                 "with_fallbacks": with_fallbacks},
        "factors": _factor_summary(plan, rows),
        "metrics": metrics,
        "fallbacks_by_status": dict(sorted(by_status.items())),
        "failed_runs": [{"run_id": r["run_id"], "values": r["values"],
                         "failure_kind": r["failure_kind"], "failure": r["failure"]}
                        for r in failed],
        "timing": {"run_wall_time_s_mean": float(np.mean(walls)) if walls else None,
                   "run_wall_time_s_total": float(np.sum(walls)) if walls else None,
                   "session_wall_time_s": wall_time_s},
    }


def _fmt(x: Any) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def render_markdown(report: dict[str, Any], figures: list[str]) -> str:
    """``report.md``: runs and failures, a percentile table per metric, the figures."""
    r = report["runs"]
    lines = [f"# Campaign {report['campaign']}", ""]
    if report["description"]:
        lines += [report["description"], ""]
    rate = "-" if r["failure_rate"] is None else f"{100 * r['failure_rate']:.1f} %"
    lines += [f"Base scenario `{report['base_scenario']}`; campaign `{report['campaign_file']}`.",
              "",
              f"**Runs**: {r['done']} of {r['planned']} done"
              f"{'' if report['complete'] else ' (incomplete: continue with --resume)'}; "
              f"{r['ok']} ok, {r['failed']} failed (failure rate {rate}"
              + (", by kind: " + ", ".join(f"{k} {n}" for k, n in r["failures_by_kind"].items())
                 if r["failures_by_kind"] else "") + "). "
              f"Of the ok runs: {r['not_settled']} not settled, {r['with_planing_contact']} with "
              f"planing contact, {r['with_fallbacks']} with controller fallbacks"
              + (" (steps by status: " + ", ".join(f"{k}: {n}" for k, n in
                                                  report["fallbacks_by_status"].items()) + ")"
                 if report["fallbacks_by_status"] else "") + ".", ""]
    lines += ["## Factors", "", "| factor | kind | targets | range |", "|---|---|---|---|"]
    for name, f in report["factors"].items():
        rng = (f"{_fmt(f['min'])} .. {_fmt(f['max'])}" if "min" in f
               else ", ".join(map(str, f.get("values", []))))
        lines.append(f"| {name} | {f['kind']} | {', '.join(f['targets'])} | {rng} |")
    some = next((m for m in report["metrics"].values() if m["n"]), None)
    pkeys = [k for k in (some or {}) if k.startswith("p")]
    lines += ["", "## Metrics (ok runs)", "",
              "| metric | n | missing | min | " + " | ".join(pkeys) + " | max | max in |",
              "|---|" + "---|" * (5 + len(pkeys))]
    for name, m in report["metrics"].items():
        cells = [m["n"], m["missing"], m.get("min"), *(m.get(k) for k in pkeys), m.get("max"),
                 m.get("max_run")]
        lines.append(f"| {name} | " + " | ".join(_fmt(c) for c in cells) + " |")
    if report["failed_runs"]:
        lines += ["", "## Failed runs", "", "| run | values | kind | reason |", "|---|---|---|---|"]
        for f in report["failed_runs"][:MD_FAILURES]:
            values = ", ".join(f"{k}={_fmt(v)}" for k, v in f["values"].items())
            reason = (f["failure"] or "").replace("|", "\\|")
            lines.append(f"| {f['run_id']} | {values} | {f['failure_kind']} | {reason} |")
        if len(report["failed_runs"]) > MD_FAILURES:
            lines.append(f"\n... {len(report['failed_runs']) - MD_FAILURES} more in report.json")
    if figures:
        lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
    return "\n".join(lines) + "\n"


def write_report(out: Path, report: dict[str, Any], figures: list[str]) -> None:
    """Write ``report.json`` and ``report.md`` into ``out``."""
    (out / REPORT_JSON).write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    (out / REPORT_MD).write_text(render_markdown(report, figures), encoding="utf-8")
