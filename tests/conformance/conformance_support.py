"""Helpers of the conformance tests that run in pytest's own process (no FMU is loaded here)."""
from __future__ import annotations

from pathlib import Path

from support import run_json

HERE = Path(__file__).resolve().parent


def harness_code(body: str) -> str:
    """A subprocess script: the harness imported, then ``body``."""
    return f"import sys\nsys.path.insert(0, {str(HERE)!r})\nfrom harness import *\n" + body


def run_harness(body: str, *args: str, timeout: float = 600):
    """Run ``body`` with the harness in a fresh interpreter; return its JSON result."""
    return run_json(harness_code(body), *args, timeout=timeout)
