"""``python -m orchestrator SCENARIO.yaml ...``: same as ``python orchestrate.py``."""

from .cli import main

raise SystemExit(main())
