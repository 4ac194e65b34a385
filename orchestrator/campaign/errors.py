"""Errors of the campaign runner (each is an :class:`~orchestrator.errors.OrchestratorError`).

    OrchestratorError
    +-- CampaignError(ValueError)        the campaign file, or its fit to the base scenario and
    |                                    the FMUs, is wrong (every problem, with its YAML path)
    +-- CampaignStateError               the output folder holds something else (another
    |                                    campaign, or results without a campaign manifest)
    +-- ExecutorError                    the executor cannot start (dask missing, no scheduler)
"""

from __future__ import annotations

from ..errors import OrchestratorError, Problem


class CampaignError(OrchestratorError, ValueError):
    """A campaign is invalid; carries every problem found.

    Parameters
    ----------
    source : str
        The campaign file.
    problems : list of Problem
        All problems, each with its YAML path in the campaign file.
    """

    def __init__(self, source: str, problems: list[Problem]) -> None:
        self.source = source
        self.problems = list(problems)
        n = len(self.problems)
        head = f"campaign {source} has {n} problem{'s' if n != 1 else ''}:"
        super().__init__("\n".join([head, *(f"  - {p}" for p in self.problems)]))


class CampaignStateError(OrchestratorError):
    """The output folder cannot take this campaign (occupied, or a different campaign)."""


class ExecutorError(OrchestratorError):
    """The executor cannot be started (Dask not installed, scheduler unreachable)."""
