"""The supercavitating vehicle's report: the paper's numbers and figures (``report: supercav``).

Roles (YAML keys under ``metrics:``; default: the variable of that name, outputs except for
the reference, an input): ``depth`` (``z``, the core's tracked output), ``reference``
(``z_ref``), ``reference_applied`` (``z_ref_applied``), ``w``, ``theta``, ``q``, ``delta_f``,
``delta_c``, ``planing_force`` (``F_p``), ``contact``, ``solve_time``, ``status``. Option:
``deflection_limit_deg`` (20), drawn on the deflection plots.

Run-level metrics added to the core's: ``peak_abs_delta_f_deg``, ``peak_abs_delta_c_deg``
(max |deflection| [deg]) and ``last_contact_time_s`` (last t with contact != 0); per segment
the same peaks over the segment's steps, ``contact_samples`` and ``last_contact_time_s``.

References
----------
.. [1] "Predictive control of supercavitating vehicles based on time-delay LPV model" (the
   QMM robust MPC paper; the scenario and Figs. 1-2 these numbers and figures summarise).
.. [2] Dzielski, J. and Kurdila, A., "A benchmark control problem for supercavitating vehicles
   and an initial investigation of solutions", Journal of Vibration and Control, 2003.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, ClassVar

import numpy as np
from pydantic import Field

from ..response import core_metrics, last_nonzero_time, peak_abs_deg
from .base import Report, ReportOptions, _fmt

#: Keys of the run-level metrics section of this report, in order (the summary.json format
#: of every scenario written before reports existed).
METRIC_KEYS = ("settling_time_s", "settling_band", "overshoot_percent", "peak_abs_delta_f_deg",
               "peak_abs_delta_c_deg", "last_contact_time_s", "solve_time_median_s",
               "solve_time_p99_s", "fallback_count", "fallbacks_by_status")


class SupercavOptions(ReportOptions):
    """Options of the vehicle report."""

    deflection_limit_deg: Annotated[float, Field(strict=True, gt=0.0)] = 20.0
    """Drawn as +-limit lines on the deflection plots [deg]."""


class SupercavReport(Report):
    """Depth step response, deflections, planing; the paper's Figs. 1 and 2."""

    name: ClassVar[str] = "supercav"
    roles: ClassVar[tuple[str, ...]] = (
        "depth", "reference", "reference_applied", "w", "theta", "q", "delta_f", "delta_c",
        "planing_force", "contact", "solve_time", "status")
    core: ClassVar[dict[str, str]] = {"output": "depth"}
    defaults: ClassVar[dict[str, tuple[str, str]]] = {
        "depth": ("z", "output"), "reference": ("z_ref", "input"),
        "reference_applied": ("z_ref_applied", "output"), "w": ("w", "output"),
        "theta": ("theta", "output"), "q": ("q", "output"), "delta_f": ("delta_f", "output"),
        "delta_c": ("delta_c", "output"), "planing_force": ("F_p", "output"),
        "contact": ("contact", "output"), "solve_time": ("solve_time", "output"),
        "status": ("status", "output"),
    }
    options: ClassVar[type[ReportOptions]] = SupercavOptions
    files: ClassVar[tuple[str, ...]] = ("fig1_states.png", "fig2_controls.png")

    def run_metrics(self, t: np.ndarray, signals: dict[str, np.ndarray],
                    base: dict[str, Any]) -> tuple[dict[str, Any], dict[str, str]]:
        section, missing = super().run_metrics(t, signals, base)
        contact = signals.get("contact")
        vehicle = {
            "peak_abs_delta_f_deg": _finite(peak_abs_deg(signals.get("delta_f"))),
            "peak_abs_delta_c_deg": _finite(peak_abs_deg(signals.get("delta_c"))),
            "last_contact_time_s": last_nonzero_time(t, contact),
        }
        for key, role in (("peak_abs_delta_f_deg", "delta_f"), ("peak_abs_delta_c_deg", "delta_c"),
                          ("last_contact_time_s", "contact")):
            if role not in signals:
                missing[key] = f"no {role} signal"
        if contact is not None and vehicle["last_contact_time_s"] is None:
            missing["last_contact_time_s"] = "never in contact"
        merged = {**section, **vehicle}
        return {k: merged[k] for k in METRIC_KEYS if k in merged} | {
            k: v for k, v in merged.items() if k not in METRIC_KEYS}, missing

    def segment_metrics(self, t: np.ndarray, signals: dict[str, np.ndarray],
                        segment: dict[str, Any], i0: int, i_end: int) -> None:
        reasons = segment["null_reasons"]
        for role in ("delta_f", "delta_c"):       # the commands of the segment's steps
            x = signals.get(role)
            key = f"peak_abs_{role}_deg"
            segment[key] = _finite(peak_abs_deg(None if x is None else x[i0 + 1:i_end + 1]))
            if x is None:
                reasons[key] = f"no {role} signal"
        c = signals.get("contact")
        if c is None:
            segment["contact_samples"] = segment["last_contact_time_s"] = None
            reasons["contact_samples"] = reasons["last_contact_time_s"] = "no contact signal"
            return
        hits = np.flatnonzero(c[i0:i_end + 1] != 0)
        segment["contact_samples"] = int(hits.size)
        segment["last_contact_time_s"] = float(t[i0 + hits[-1]]) if hits.size else None
        if not hits.size:
            reasons["last_contact_time_s"] = "never in contact"

    def closing_text(self, metrics: dict[str, Any]) -> str:
        return (f"settling {_fmt(metrics.get('settling_time_s'), ' s')}, overshoot "
                f"{_fmt(metrics.get('overshoot_percent'), ' %')}, peak |delta_f| "
                f"{_fmt(metrics.get('peak_abs_delta_f_deg'), ' deg')}, |delta_c| "
                f"{_fmt(metrics.get('peak_abs_delta_c_deg'), ' deg')}, fallbacks "
                f"{metrics.get('fallback_count')}")

    def plots(self, t: np.ndarray, signals: dict[str, np.ndarray], out: Path,
              context: dict[str, Any]) -> list[Path]:
        from .supercav_plots import make_plots
        keys = context.get("signal_keys", {})
        controller = next((keys[r].split(".")[0] for r in ("status", "delta_f") if r in keys), None)
        parameters = context.get("parameters", {})
        mode = parameters.get(f"{controller}.mode") if controller else None
        latency = parameters.get(f"{controller}.command_latency") if controller else None
        if mode is not None and latency is not None:      # controllers that declare it
            mode = f"{mode}, command_latency {latency}"
        context = {**context, "controller_mode": mode}
        return make_plots(t, signals, out, context,
                          getattr(self.settings, "deflection_limit_deg", 20.0))


def _finite(x: float | None) -> float | None:
    return x if x is None or np.isfinite(x) else None


def vehicle_metrics(t: np.ndarray, signals: dict[str, np.ndarray],
                    band: float = 0.02) -> dict[str, Any]:
    """The run-level metrics of this report from full-rate signals by role (``depth``,
    ``reference``, ``delta_f``, ``delta_c``, ``contact``, ``solve_time``, ``status``); missing
    roles give None. Keys :data:`METRIC_KEYS`."""
    report = SupercavReport()
    base = core_metrics(t, report.core_signals(signals), band)
    return report.run_metrics(t, signals, base)[0]
