"""A run's outcome as a JSON file (``orchestrate SCENARIO --outcome FILE``).

Campaigns run every scenario in a process of its own; instead of parsing that process's stderr
and log files, they read the file it writes at the end (:mod:`orchestrator.campaign.execute`).
Format ``orchestrate-outcome/1``::

    {"format": "orchestrate-outcome/1",
     "exit_code": 3,                    # as documented for orchestrate: 0, 1, 2, 3, 130
     "kind": "error",                   # ok, condition, discard, error, fatal, load, input,
                                        # interrupted, internal
     "message": "plant: fmi2ExitInitializationMode returned error (...)",  # one line, or null
     "phase": "initialisation",         # where an FMU stopped the run, or null
     "stopped": {...} | null,           # summary.json's "stopped"
     "problems": ["run.stop_time: ..."],   # bad input: every problem with its YAML path
     "fmu_errors": {"plant": ["[plant] R = 0.05 m: the vehicle does not fit its cavity"]},
     "summary": "summary.json" | null}  # written next to it, when the run got that far

``fmu_errors`` holds the first line of every message of status Error or Fatal an FMU logged
during the run (in order, each once), i.e. the FMU's own words for why it failed.
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Any

FORMAT = "orchestrate-outcome/1"


class FmuErrorCollector(logging.Handler):
    """Collects the FMUs' Error/Fatal messages (attached to ``orchestrator.fmu``)."""

    def __init__(self) -> None:
        super().__init__(logging.ERROR)
        self.errors: dict[str, list[str]] = {}

    def emit(self, record: logging.LogRecord) -> None:
        instance = record.name.rsplit(".", 1)[-1]
        if not record.name.startswith("orchestrator.fmu.") or instance == "stderr":
            return
        text = record.getMessage().strip()
        if text.startswith("[") and "] " in text:             # the FMI category
            text = text.split("] ", 1)[1]
        line = text.splitlines()[0] if text else ""
        found = self.errors.setdefault(instance, [])
        if line and line not in found:
            found.append(line)

    def __enter__(self) -> FmuErrorCollector:
        logging.getLogger("orchestrator.fmu").addHandler(self)
        return self

    def __exit__(self, *exc: object) -> None:
        logging.getLogger("orchestrator.fmu").removeHandler(self)


def write_outcome(path: Path, exit_code: int, kind: str, message: str | None = None, *,
                  stopped: dict[str, Any] | None = None, problems: list[str] | None = None,
                  fmu_errors: dict[str, list[str]] | None = None,
                  summary: str | None = None) -> None:
    """Write the outcome file atomically (a reader never sees half a file)."""
    data = {"format": FORMAT, "exit_code": exit_code, "kind": kind, "message": message,
            "phase": (stopped or {}).get("phase"), "stopped": stopped,
            "problems": problems or [], "fmu_errors": fmu_errors or {}, "summary": summary}
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def read_outcome(path: Path) -> dict[str, Any] | None:
    """The outcome file's content, or None when absent, unreadable or of another format."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("format") == FORMAT else None
