"""The report plug-in base class (:class:`Report`, the ``generic`` report) and its options.

:mod:`orchestrator.reports` holds the registry (``report:`` name -> class); a report of
one's own subclasses :class:`Report` (also importable as ``orchestrator.reports.Report``).
"""

from __future__ import annotations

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
