"""Report plug-ins: what a run's summary and plots say beyond the generic co-simulation numbers.

The core (schema, checks, master, recorder, metrics) knows FMI variables and four generic
signal roles: the tracked ``output`` and its ``reference`` (settling time, overshoot, one
segment per reference change), the controller ``status`` (samples per status code) and
``solve_time``. Everything domain-specific -- which variable is the depth, which are the
deflections and their limits, the paper-style figures -- is a *report* named in the scenario::

    report: supercav            # the supercavitating vehicle's report (the default)
    report: generic             # only the generic numbers, one figure of output and reference
    report: mypkg.reports:Mine  # a Report subclass of your own (module:attribute)

A report declares its signal roles (with the YAML key of each under ``metrics:``, and a
default lookup by variable name), its own options (extra keys of ``metrics:``, a pydantic
model), its additions to the run-level and per-segment metrics, its figures and its part of
the console's closing line.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict

#: The core's roles: they drive the generic metrics (see :mod:`orchestrator.metrics`).
CORE_ROLES = ("output", "reference", "status", "solve_time")


class ReportOptions(BaseModel):
    """A report's own options (keys of ``metrics:`` that are not signal roles)."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class Report:
    """Base class of a report plug-in (the ``generic`` report is this class).

    Class attributes
    ----------------
    name : str
        Name used in ``report:``.
    roles : tuple of str
        Signal roles, as written under ``metrics:`` and as keys of ``summary.json``'s
        ``signals``, in plot order.
    core : dict of str to str
        Core role -> this report's role name for it (e.g. ``{"output": "depth"}``); a core role
        not listed keeps its own name.
    defaults : dict of str to (str, str)
        Role -> (variable name, causality) looked up in the instances, in order, when the
        scenario does not name the role's signal.
    options : type of ReportOptions
        Validates the report's own keys of ``metrics:``.
    files : tuple of str
        Files the report writes into the output folder (for ``--force``).
    """

    name: ClassVar[str] = "generic"
    roles: ClassVar[tuple[str, ...]] = CORE_ROLES
    core: ClassVar[dict[str, str]] = {}
    defaults: ClassVar[dict[str, tuple[str, str]]] = {}
    options: ClassVar[type[ReportOptions]] = ReportOptions
    files: ClassVar[tuple[str, ...]] = ("fig_output.png",)

    def __init__(self, options: dict[str, Any] | None = None) -> None:
        self.settings = self.options.model_validate(options or {})

    def role(self, core_role: str) -> str:
        """This report's name for a core role."""
        return self.core.get(core_role, core_role)

    def core_signals(self, signals: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The signals by core role (``output``, ``reference``, ``status``, ``solve_time``)."""
        return {c: signals[self.role(c)] for c in CORE_ROLES if self.role(c) in signals}

    def run_metrics(self, t: np.ndarray, signals: dict[str, np.ndarray],
                    base: dict[str, Any]) -> tuple[dict[str, Any], dict[str, str]]:
        """The run-level ``metrics`` section from the core's ``base`` numbers.

        Returns the section (in the order it is written) and, per key whose signal is
        missing, why it is null.
        """
        missing = {}
        for key, role in (("settling_time_s", "output"), ("overshoot_percent", "output"),
                          ("solve_time_median_s", "solve_time"),
                          ("solve_time_p99_s", "solve_time"), ("fallback_count", "status")):
            if self.role(role) not in signals:
                missing[key] = f"no {self.role(role)} signal"
        return dict(base), missing

    def segment_metrics(self, t: np.ndarray, signals: dict[str, np.ndarray],
                        segment: dict[str, Any], i0: int, i_end: int) -> None:
        """Add the report's numbers to one segment (rows [i0, i_end]) in place."""

    def closing_text(self, metrics: dict[str, Any]) -> str:
        """The metrics part of the console's closing line."""
        return (f"settling {_fmt(metrics.get('settling_time_s'), ' s')}, overshoot "
                f"{_fmt(metrics.get('overshoot_percent'), ' %')}, steps with status != 0 "
                f"{metrics.get('fallback_count')}")

    def plots(self, t: np.ndarray, signals: dict[str, np.ndarray], out: Path,
              context: dict[str, Any]) -> list[Path]:
        """Write the report's figures; ``context`` has ``title``, ``subtitle``, ``stop_time``
        and ``segment_times`` (start time of each segment) and ``applied`` (role -> the
        values as the receiving input saw them, when they differ from the source)."""
        from ..plots import generic_figure
        return [generic_figure(t, self.core_signals(signals), out / self.files[0], context)]


def _fmt(x: object, unit: str = "", digits: int = 3) -> str:
    return "n/a" if x is None else f"{x:.{digits}g}{unit}"


def builtin_reports() -> dict[str, type[Report]]:
    """The reports shipped with the project, by name."""
    from .supercav import SupercavReport
    return {"generic": Report, "supercav": SupercavReport}


#: Report used when a scenario names none (the project's vehicle, so that every scenario
#: written before reports existed keeps its summary and figures).
DEFAULT_REPORT = "supercav"


def report_class(name: str) -> type[Report]:
    """The report class for ``report:`` (a shipped name or ``module:attribute``).

    Raises
    ------
    ValueError
        With a message that names what is available.
    """
    shipped = builtin_reports()
    if name in shipped:
        return shipped[name]
    module, sep, attr = name.partition(":")
    if not sep:
        raise ValueError(f"unknown report '{name}'; shipped: {', '.join(shipped)}, or "
                         "'module:ClassName' for a Report subclass of your own")
    try:
        cls = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"cannot load report '{name}': {exc}") from None
    if not (isinstance(cls, type) and issubclass(cls, Report)):
        raise ValueError(f"report '{name}' is not a subclass of orchestrator.reports.Report")
    return cls


def load_report(name: str, options: dict[str, Any] | None = None) -> Report:
    """An instance of the named report with its options (already validated by the schema)."""
    return report_class(name)(options)
