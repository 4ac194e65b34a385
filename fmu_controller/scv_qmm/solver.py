"""What a solver part is: the :class:`Solver` protocol and the data it exchanges.

A solver turns one sample's :class:`SolveRequest` (deviation history, current model, bounds)
into a :class:`SolveOutcome` (variables in original coordinates, or why there are none) and
its :class:`~scv_qmm.certificate.Certificate`. The exact mode (:mod:`scv_qmm.exact`, cvxpy +
Clarabel) and the real-time mode (:mod:`scv_qmm.realtime`, stored shapes) implement it; the
controller pipeline (:mod:`scv_qmm.controller`) only talks to this protocol.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .certificate import Certificate, Solution
from .records import quick_init

__all__ = ["SolveRequest", "SolveOutcome", "Solver"]


@quick_init
@dataclass(frozen=True)
class SolveRequest:
    """One sample's problem data (original coordinates, deviations from the reference).

    Attributes
    ----------
    xs : sequence of ndarray, shape (4,)
        ``[x(k), ..., x(k-d)]`` [SI]: a list, or the rows of a ``(d + 1, 4)`` array (what the
        pipeline passes, read-only).
    current : tuple of ndarray
        Current discrete model ``(Phi, Gd, G)``.
    u_lo, u_hi : ndarray, shape (2,)
        Bounds of the first move (deviation) [rad].
    tail : ndarray, shape (2,)
        Symmetric bound of the feedback tail [rad].
    """

    xs: list
    current: tuple
    u_lo: np.ndarray
    u_hi: np.ndarray
    tail: np.ndarray


@quick_init
@dataclass(frozen=True)
class SolveOutcome:
    """Result of a strategy: ``kind`` is ``"solved"``, ``"infeasible"`` or ``"failure"``."""

    kind: str
    solution: Solution | None
    solver_status: str
    iterations: int
    solver_time: float


class Solver(Protocol):
    """A solver part of the controller pipeline.

    Attributes
    ----------
    name : str
        ``"exact"`` or ``"realtime"``.
    Q1h, Rh : ndarray
        Symmetric square roots of the weights (used by the certificate).
    Nb : ndarray, shape (4, r)
        Delay-subspace basis (``W`` acts on ``Nb' x``).
    Dx : ndarray, shape (4,)
        Diagonal state scaling.
    handles_zero_deviation : bool
        False: a deviation below ``norm_floor`` is left to the pipeline's zero-deviation path.
    """

    name: str
    Q1h: np.ndarray
    Rh: np.ndarray
    Nb: np.ndarray
    Dx: np.ndarray
    handles_zero_deviation: bool

    def solve(self, req: SolveRequest, prev: Solution | None, check
              ) -> tuple[SolveOutcome, Certificate | None]:
        """Solve one sample; ``prev`` is the last certified solution (a hint), ``check`` the
        pipeline's certificate of a candidate solution."""
        ...
