"""What the command lines share: exit codes, the console log handler, number formatting.

Used by :mod:`orchestrator.cli` (one scenario) and :mod:`orchestrator.campaign.cli` (a
campaign); neither imports the other's module for these, so the two command lines do not
import each other (the scenario CLI loads the campaign CLI only for ``orchestrate sweep``).
"""

from __future__ import annotations

import logging
import sys

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_SIMULATION, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
EXIT_TERMINATED = 143


class _ShortNames(logging.Formatter):
    """``WARNING plant: message`` for FMU messages, ``WARNING orchestrator: ...`` otherwise."""

    def format(self, record: logging.LogRecord) -> str:
        name = record.name
        short = name.rsplit(".", 1)[-1] if name.startswith("orchestrator.fmu.") else "orchestrator"
        text = record.getMessage()
        if short != "orchestrator" and "\n" in text.strip():
            # an FMU's multi-line message (e.g. a traceback) belongs in its log file
            text = text.strip().splitlines()[0] + f" (more in {short}.log)"
        return f"{record.levelname.lower()}: {short}: {text}"


def _console(level: str, logger_name: str = "orchestrator",
             formatter: logging.Formatter | None = None) -> logging.Handler:
    """A stderr handler at ``level`` on ``logger_name`` (remove it when done)."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setLevel(getattr(logging, level.upper()))
    handler.setFormatter(_ShortNames() if formatter is None else formatter)
    logger = logging.getLogger(logger_name)
    logger.setLevel(logging.DEBUG)
    logger.addHandler(handler)
    return handler


def _fmt(x: object, unit: str = "", digits: int = 3) -> str:
    return "n/a" if x is None else f"{x:.{digits}g}{unit}"
