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
from typing import Any

from .base import CORE_ROLES, Report, ReportOptions, _fmt
from .supercav import SupercavReport

__all__ = ["CORE_ROLES", "DEFAULT_REPORT", "Report", "ReportOptions", "SupercavReport",
           "builtin_reports", "load_report", "report_class"]


def builtin_reports() -> dict[str, type[Report]]:
    """The reports shipped with the project, by name."""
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
