"""Errors of the campaign runner (each is an :class:`~orchestrator.errors.OrchestratorError`).

    OrchestratorError
    +-- CampaignError (a ProblemsError)  the campaign file, or its fit to the base scenario and
    |                                    the FMUs, is wrong (every problem, with its YAML path)
    +-- CampaignStateError               the output folder holds something else (another
    |                                    campaign, or results without a campaign manifest)
    +-- ExecutorError                    the executor cannot start (dask missing, no scheduler)
"""

from __future__ import annotations

from ..errors import OrchestratorError, ProblemsError


class CampaignError(ProblemsError):
    """A campaign is invalid (the file, or its fit to the base scenario and the FMUs); carries
    every problem found, each with its YAML path in the campaign file."""

    kind = "campaign"


class CampaignStateError(OrchestratorError):
    """The output folder cannot take this campaign (occupied, or a different campaign)."""


class ExecutorError(OrchestratorError):
    """The executor cannot be started (Dask not installed, scheduler unreachable)."""
