"""Co-simulation master for FMI 2.0 Co-Simulation FMUs (fmpy), with scenario files.

The orchestrator only talks FMI: it never imports the plant or controller cores, so it runs any
FMUs a scenario names. Entry points: ``python orchestrate.py SCENARIO.yaml`` (see
:mod:`orchestrator.cli`), :func:`orchestrator.runner.run`, and the pieces behind them
(:mod:`~orchestrator.schema`, :mod:`~orchestrator.checks`, :mod:`~orchestrator.master`,
:mod:`~orchestrator.recorder`, :mod:`~orchestrator.metrics`, :mod:`~orchestrator.probe`) and
the report plug-ins (:mod:`~orchestrator.reports`: ``generic``, the vehicle's ``supercav``).
Documentation: ``docs/orchestrator.md``.
"""

from __future__ import annotations

__version__ = "0.1.0"

from .errors import (FmuCallError, FmuLoadError, OrchestratorError, OutputExistsError,
                     Problem, ScenarioError, SimulationError)

__all__ = ["FmuCallError", "FmuLoadError", "OrchestratorError", "OutputExistsError", "Problem",
           "ScenarioError", "SimulationError", "__version__"]
