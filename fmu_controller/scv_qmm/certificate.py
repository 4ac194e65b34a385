"""Certificate of a QMM solution: every LMI rebuilt numerically in original coordinates.

A solution ``(gamma, u, Q, W, Y, X)`` is accepted only if

* every LMI matrix of (17), (18') at each vertex and (19), rebuilt with numpy from the
  variables and the data in the original (unscaled, un-normalised) coordinates and
  symmetrised, has ``lambda_min(D^-1/2 M D^-1/2) >= -tol`` with ``D = diag(M)``
  (a relative test: the diagonal normalisation is a congruence, so it does not change the
  sign of any eigenvalue, but makes the threshold independent of units and scaling);
* ``Q > 0`` and ``W > 0`` (normalised smallest eigenvalue ``> tol_pd``);
* ``X_jj <= tail_j^2 (1 + tol)`` and the first move keeps the absolute command within the
  bounds: ``u_lo - tol_u <= u <= u_hi + tol_u``;
* every entry is finite.

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
.. [2] M. V. Kothare, V. Balakrishnan, M. Morari, "Robust constrained model predictive
   control using linear matrix inequalities", Automatica 32 (1996).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lmi import delay_gain, lmi17, lmi18, lmi19
from .records import quick_init

__all__ = ["Solution", "Certificate", "certify", "normalised_min_eig", "normalised_min_eigs",
           "lk_decrease_matrix"]

TOL_PD = 1e-12
TOL_U = 1e-9  # rad


@dataclass(frozen=True)
class Solution:
    """Variables of one QMM solve in original coordinates (deviation input ``u`` [rad]).

    ``W`` acts on the delay subspace ``Nb' x`` (``Nb = I`` for the paper's 4x4 W).
    """

    gamma: float
    u: np.ndarray
    Q: np.ndarray
    W: np.ndarray
    Y: np.ndarray
    X: np.ndarray

    def __post_init__(self) -> None:
        # One memory layout for every array, whether it came from the solver or from a saved
        # state: BLAS picks its kernel (and so the rounding) by layout, and a restored FMU
        # state must replay bit-exactly.
        for name in ("u", "Q", "W", "Y", "X"):
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), dtype=float))

    @property
    def F(self) -> np.ndarray:
        """State feedback ``F = Y Q^-1``, shape (2, 4) [rad per SI state unit] (C order)."""
        return np.ascontiguousarray(np.linalg.solve(self.Q.T, self.Y.T).T)


@quick_init
@dataclass(frozen=True)
class Certificate:
    """Outcome of :func:`certify`: ``ok`` and the worst normalised eigenvalue per LMI."""

    ok: bool
    worst: float
    min_eigs: dict
    reason: str


def normalised_min_eig(M: np.ndarray) -> float:
    """Smallest eigenvalue of the symmetrised, diagonally normalised matrix.

    Returns ``-inf`` when a diagonal entry is negative (the matrix is then not PSD).
    """
    M = 0.5 * (M + M.T)
    dg = np.diag(M)
    if np.any(dg < 0.0):
        return -np.inf
    s = 1.0 / np.sqrt(np.maximum(dg, 1e-300))
    return float(np.linalg.eigvalsh(s[:, None] * M * s[None, :])[0])


def normalised_min_eigs(Ms: np.ndarray) -> np.ndarray:
    """:func:`normalised_min_eig` of a stack of same-size matrices in one ``eigvalsh`` call.

    Parameters
    ----------
    Ms : ndarray, shape (k, n, n)

    Returns
    -------
    ndarray, shape (k,)
        The same values as :func:`normalised_min_eig` of each matrix (``-inf`` where a
        diagonal entry is negative).
    """
    Ms = 0.5 * (Ms + Ms.transpose(0, 2, 1))
    dg = np.einsum("kii->ki", Ms)
    s = 1.0 / np.sqrt(np.maximum(dg, 1e-300))
    out = np.linalg.eigvalsh(s[:, :, None] * Ms * s[:, None, :])[:, 0]
    out[np.any(dg < 0.0, axis=1)] = -np.inf
    return out


def certify(sol: Solution, xs: list[np.ndarray], current: tuple, vertices: list[tuple],
            Q1h: np.ndarray, Rh: np.ndarray, Nb: np.ndarray, u_lo: np.ndarray,
            u_hi: np.ndarray, tail: np.ndarray, tol: float) -> Certificate:
    """Check a solution against (17), (18') at every vertex, (19), (20).

    Parameters
    ----------
    sol : Solution
        Variables in original coordinates.
    xs : list of ndarray, shape (4,)
        Deviation history ``[x(k), ..., x(k-d)]`` [SI].
    current : tuple of ndarray
        Current discrete model ``(Phi, Gd, G)``.
    vertices : list of tuple of ndarray
        Discrete vertex models ``(Phi_i, Gd_i, G_i)``.
    Q1h, Rh : ndarray
        Symmetric square roots of the weights.
    Nb : ndarray, shape (4, r)
        Delay-subspace basis (identity for the paper's W).
    u_lo, u_hi : ndarray, shape (2,)
        Bounds on the deviation first move [rad].
    tail : ndarray, shape (2,)
        Bound on the feedback tail ``|F x|_j <= tail_j`` [rad].
    tol : float
        Relative eigenvalue tolerance.

    Returns
    -------
    Certificate
    """
    parts = (np.atleast_1d(sol.gamma), sol.u, sol.Q, sol.W, sol.Y, sol.X)
    if not all(np.all(np.isfinite(p)) for p in parts):
        return Certificate(False, -np.inf, {}, "non-finite solution")
    eig = {"Q": normalised_min_eig(sol.Q), "W": normalised_min_eig(sol.W)}
    eig["17"] = normalised_min_eig(lmi17(sol.gamma, sol.u, sol.Q, sol.W, xs, *current,
                                         Q1h, Rh, Nb))
    if vertices:                        # (18') of every vertex in one eigenvalue call
        M18 = np.stack([lmi18(sol.gamma, sol.Q, sol.W, sol.Y, Phi, Gd, G, Q1h, Rh, Nb)
                        for Phi, Gd, G in vertices])
        for i, e in enumerate(normalised_min_eigs(M18).tolist()):
            eig[f"18.{i}"] = e
    eig["19"] = normalised_min_eig(lmi19(sol.X, sol.Y, sol.Q))
    worst = min(v for k, v in eig.items() if k not in ("Q", "W"))
    if eig["Q"] <= TOL_PD or eig["W"] <= TOL_PD:
        return Certificate(False, worst, eig, "Q or W not positive definite")
    if worst < -tol:
        bad = min((v, k) for k, v in eig.items())[1]
        return Certificate(False, worst, eig, f"LMI {bad} violated ({eig[bad]:.3g})")
    if np.any(np.diag(sol.X) > tail**2 * (1.0 + tol) + 1e-300):
        return Certificate(False, worst, eig, "(19) X_jj exceeds the tail bound")
    if np.any(sol.u < u_lo - TOL_U) or np.any(sol.u > u_hi + TOL_U):
        return Certificate(False, worst, eig, "(20) first move outside the bounds")
    return Certificate(True, worst, eig, "")


def lk_decrease_matrix(sol: Solution, Phi: np.ndarray, Gd: np.ndarray, G: np.ndarray,
                       Q1: np.ndarray, R: np.ndarray, Nb: np.ndarray) -> np.ndarray:
    """Lyapunov-Krasovskii decrease matrix with the cost terms at one vertex.

    With ``P = gamma Q^-1``, ``S = gamma W^-1`` (on ``Nb' x``), ``F = Y Q^-1``,
    ``V = x'Px + sum_{i=1..d} (Nb' x(k-i))' S (Nb' x(k-i))`` and ``x+ = (Phi + G F) x + Gd xd``::

        Delta = [Phi + G F, H]' P [Phi + G F, H]
                - [[P - Nb S Nb' - Q1 - F' R F, 0], [0, S]]

    so that ``V(k+1) - V(k) + x'Q1x + u'Ru = [x; Nb'xd]' Delta [x; Nb'xd]``; the LMI (18')
    is equivalent to ``Delta <= 0``.

    Returns
    -------
    ndarray, shape (4 + r, 4 + r)
    """
    P = sol.gamma * np.linalg.inv(sol.Q)
    S = sol.gamma * np.linalg.inv(sol.W)
    F = sol.F
    H = delay_gain(Gd, Nb)
    Acl = np.hstack([Phi + G @ F, H])
    r = Nb.shape[1]
    Base = np.zeros((4 + r, 4 + r))
    Base[:4, :4] = P - Nb @ S @ Nb.T - Q1 - F.T @ R @ F
    Base[4:, 4:] = S
    D = Acl.T @ P @ Acl - Base
    return 0.5 * (D + D.T)
