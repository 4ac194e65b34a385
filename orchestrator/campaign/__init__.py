"""Robustness campaigns: many runs of a base scenario with varied parameters.

``python orchestrate.py sweep CAMPAIGN.yaml`` (:mod:`orchestrator.campaign.cli`). A campaign run
is a scenario run with overrides: each run's scenario is the base scenario plus the run's values,
run by the orchestrator's own command line in a fresh process, locally or on Dask. Pieces:
:mod:`~.schema` (campaign file), :mod:`~.design` (the runs), :mod:`~.plan` (checks every run),
:mod:`~.execute` (one run), :mod:`~.executors` (local pool, Dask), :mod:`~.store` (output
folder, resume), :mod:`~.report` and :mod:`~.plots` (aggregate), :mod:`~.runner` (all of it).
Documentation: ``docs/campaigns.md``.
"""

from __future__ import annotations

from .errors import CampaignError, CampaignStateError, ExecutorError
from .plan import CampaignPlan, prepare_campaign
from .runner import SweepOptions, SweepReport, run_campaign

__all__ = ["CampaignError", "CampaignPlan", "CampaignStateError", "ExecutorError",
           "SweepOptions", "SweepReport", "prepare_campaign", "run_campaign"]
