#!/usr/bin/env python3
"""Run a co-simulation scenario: ``python orchestrate.py SCENARIO.yaml [--out DIR] ...``.

Thin entry point; everything lives in :mod:`orchestrator.cli` (see docs/orchestrator.md).
"""

from orchestrator.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
