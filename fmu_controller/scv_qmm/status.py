"""Status codes and the per-sample result of the controller.

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .records import quick_init

__all__ = ["Status", "StepResult", "STATUS_NAMES"]


class Status(IntEnum):
    """What produced the command of a sample.

    ``CERTIFIED`` (0)
        The QMM solution passed the certificate; the command is ``u_ff + u(k|k)``.
    ``FALLBACK_INFEASIBLE`` (1)
        The solver proved (17)-(20) infeasible for this sample (for the governor: even at the
        last applied reference). Command: the fallback law (``fallback`` setting): the last
        certified feedback ``sat(u_ff + F x_dev(k))`` or ``u_ff``. Augmented modes: no stored
        augmented set contains the state; command ``sat(u_ff + F_0 xi)`` (outermost set's gain)
        or ``u_ff``.
    ``FALLBACK_UNCERTIFIED`` (2)
        Solver failure, iteration limit, numerical error, or a returned solution that fails
        the certificate. Command: the fallback law as for 1.
    ``BAD_INPUT`` (3)
        Non-finite or malformed measurement, reference, time or scheduling input. Command:
        the previous command (trim/feed-forward before the first one); the history is
        extended with the last valid measurement.
    ``NO_GAIN`` (4)
        A fallback was needed but no certified gain exists yet. Command: ``sat(u_ff)``
        (trim, plus the quintic feed-forward when that reference is used).
    ``NOT_STARTED`` (5)
        No sample computed yet (the FMU's outputs between initialisation and the first
        doStep). Command: the trim, saturated.
    ``LATENCY_MISMATCH`` (6)
        The measured command latency is not the one the applied design is certified for (a
        fixed ``command_latency`` the measurements contradict, a latency between 0 and 1
        sample, readings inconsistent between 0 and 1, or a mode that certifies latency 0
        only in a one-sample loop). Command: the configured design's (its fallback law where
        it cannot certify the sample), uncertified for this loop; a warning names the
        latencies once per change (docs/latency.md).
    ``LATENCY_UNKNOWN`` (7)
        ``command_latency="auto"`` before the first sample that tells the latencies apart
        (normally only the first): the latency-0 design's command, certified for neither
        latency; from the second such sample on moved at most ``PROBE_MAX`` per sample.
    """

    CERTIFIED = 0
    FALLBACK_INFEASIBLE = 1
    FALLBACK_UNCERTIFIED = 2
    BAD_INPUT = 3
    NO_GAIN = 4
    NOT_STARTED = 5
    LATENCY_MISMATCH = 6
    LATENCY_UNKNOWN = 7


STATUS_NAMES = {int(s): s.name for s in Status}
"""Status name per code (counters are kept by name)."""


@quick_init
@dataclass(frozen=True)
class StepResult:
    """Outcome of one controller sample (SI units, angles in rad).

    Attributes
    ----------
    u : ndarray, shape (2,)
        Absolute command ``[delta_f, delta_c]`` [rad] (trim and feed-forward included), to be
        held over ``[t_k, t_k + Ts)``; always finite and within ``+-u_max``.
    status : int
        A :class:`Status` value.
    gamma : float
        QMM performance bound of this sample; 0.0 when the sample is not certified.
    solve_time : float
        Wall time of the whole step [s].
    z_ref_applied : float
        Depth reference actually used at this sample [m].
    governed : bool
        True when the applied reference differs from the commanded one (shaped or governed).
    solves : int
        Number of QMM problems solved in this sample (governor: up to ``governor_iters + 2``).
    iterations : int
        Total solver iterations of this sample.
    pi : tuple of float
        Scheduling parameters ``(pi1, pi3)`` used (after clipping to the polytope).
    detail : str
        Solver status / certificate reason of the last solve (for logs).
    aug_level : float
        Augmented modes: the certifying member of the nested augmented-state sets, in
        ``[0, N-1]`` (integer: stored set ``j``, 0 = outermost; fractional: interpolated between
        ``floor`` and ``ceil``); -1.0 when no augmented set certified the sample (other modes).
    """

    u: np.ndarray
    status: int
    gamma: float
    solve_time: float
    z_ref_applied: float
    governed: bool
    solves: int
    iterations: int
    pi: tuple
    detail: str = ""
    aug_level: float = -1.0

    @property
    def used_fallback(self) -> bool:
        """True when the command did not come from a certified solution."""
        return self.status != Status.CERTIFIED
