"""The real-time mode's shapes: the scaled-shape solution, its construction-time certificate,
the Schur matrices of (17) and the closed-form 2-D box QP (used by :mod:`scv_qmm.realtime`).

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
.. [2] M. V. Kothare, V. Balakrishnan, M. Morari, "Robust constrained model predictive
   control using linear matrix inequalities", Automatica 32 (1996).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .certificate import TOL_PD, Solution, normalised_min_eig, normalised_min_eigs
from .lmi import lmi17_diag, lmi18, lmi19
from .memo import pure

__all__ = ["RealtimeSolution", "shape_certificate", "schur17", "box_qp"]


@dataclass(frozen=True)
class RealtimeSolution(Solution):
    """A scaled shape: the variables of :class:`Solution`, plus the shape index and its gain.

    Built per sample by :meth:`scaled`: ``Q, W, Y, X`` (``gamma`` times the shape's) are
    computed on first access, so a sample whose solution is only applied allocates none.
    """

    shape: int = -1
    gain: np.ndarray | None = None

    @classmethod
    def scaled(cls, c: float, u: np.ndarray, k: int, shapes: tuple, gain: np.ndarray
               ) -> "RealtimeSolution":
        """Shape ``k`` of ``shapes = (Q0, W0, Y0, X0)`` (stacked) scaled by ``c``, move ``u``."""
        self = object.__new__(cls)
        self.__dict__.update(gamma=c, u=u, shape=k, gain=gain, _shapes=shapes)
        return self

    def __getattr__(self, name: str):
        """``Q, W, Y, X`` of a :meth:`scaled` solution: ``c`` times the shape's (C order)."""
        i = ("Q", "W", "Y", "X").index(name) if name in ("Q", "W", "Y", "X") else -1
        shapes = self.__dict__.get("_shapes")
        if i < 0 or shapes is None:
            raise AttributeError(name)
        a = self.__dict__["gamma"] * shapes[i][self.__dict__["shape"]]
        self.__dict__[name] = a
        return a

    @property
    def F(self) -> np.ndarray:
        """State feedback ``F = Y Q^-1 = Y0 Q0^-1`` (precomputed per shape), shape (2, 4)."""
        return self.gain if self.gain is not None else super().F


@pure(lambda r: (dict(r[0]), r[1]))   # the same answer per process: scv_qmm.memo
def shape_certificate(Q, W, Y, X, vertices: list, Q1h, Rh, Nb, tol: float) -> tuple[dict, str]:
    """State-independent part of the certificate of one shape (``gamma = 1``): (18') at every
    vertex (one batched eigenvalue call), (19), ``Q, W > 0``, ``diag X > 0``.

    Returns the normalised smallest eigenvalues and a reason ("" when certified).
    """
    if not all(np.all(np.isfinite(a)) for a in (Q, W, Y, X)):
        return {}, "non-finite shape"
    eig = {"Q": normalised_min_eig(Q), "W": normalised_min_eig(W)}
    if vertices:
        M18 = np.stack([lmi18(1.0, Q, W, Y, Phi, Gd, G, Q1h, Rh, Nb) for Phi, Gd, G in vertices])
        for i, e in enumerate(normalised_min_eigs(M18).tolist()):
            eig[f"18.{i}"] = e
    eig["19"] = normalised_min_eig(lmi19(X, Y, Q))
    if eig["Q"] <= TOL_PD or eig["W"] <= TOL_PD:
        return eig, "Q or W not positive definite"
    bad = [k for k, v in eig.items() if k not in ("Q", "W") and v < -tol]
    if bad:
        return eig, f"LMI {bad[0]} violated ({eig[bad[0]]:.3g})"
    if np.any(np.diag(X) <= 0.0):
        return eig, "X has a non-positive diagonal"
    return eig, ""


def schur17(Q0: np.ndarray, W0: np.ndarray, d: int, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Per shape, ``D^-1/2 (Dn + tol I)^-1 D^-1/2`` of the ``Q`` and ``W`` blocks of (17).

    ``Dn`` is the diagonally normalised block (``D`` its diagonal). With them the certificate's
    test ``lambda_min(normalised (17)) >= -tol`` is the Schur complement
    ``c (1 + tol) >= (x'Q1x + u'Ru) / (1 + tol) + m'Kq m + sum_i r_i'Kw r_i`` (the first two
    diagonal blocks are ``c I``): exact, because every ``Dn + tol I`` is positive definite.

    Parameters
    ----------
    Q0, W0 : ndarray, shapes (N, 4, 4), (N, r, r)
        The shapes' ``Q`` and ``W``.

    Returns
    -------
    Kq, Kw : ndarray, shapes (N, 4, 4), (N, r, r)
    """
    n, r = Q0.shape[0], W0.shape[1]
    Kq, Kw = np.zeros((n, 4, 4)), np.zeros((n, r, r))
    for k in range(n):
        blocks = lmi17_diag(1.0, Q0[k], W0[k], d)
        for out, B in ((Kq, blocks[2]), (Kw, blocks[3])):
            s = 1.0 / np.sqrt(np.diag(B))
            Bn = s[:, None] * B * s[None, :]
            K = s[:, None] * np.linalg.inv(Bn + tol * np.eye(B.shape[0])) * s[None, :]
            out[k] = 0.5 * (K + K.T)
    return Kq, Kw


def box_qp(H: tuple, g: tuple, c0: np.ndarray, lo: np.ndarray, hi: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """``min u'Hu + 2 g'u + c0`` over the box ``lo <= u <= hi`` for stacked 2-D problems.

    The unconstrained minimiser lies outside the box (caller's case), so the minimum is on
    the boundary: the best of the four edges, each a clipped 1-D minimisation.
    """
    h00, h01, h11 = H
    g0, g1 = g
    best = np.full(c0.shape, np.inf)
    U = np.zeros(c0.shape + (2,))
    for j in (0, 1):
        for b in (lo[j], hi[j]):
            if j == 0:
                u0 = np.full(c0.shape, b)
                u1 = np.clip(-(g1 + h01 * b) / h11, lo[1], hi[1])
            else:
                u1 = np.full(c0.shape, b)
                u0 = np.clip(-(g0 + h01 * b) / h00, lo[0], hi[0])
            v = h00 * u0 * u0 + 2.0 * h01 * u0 * u1 + h11 * u1 * u1 \
                + 2.0 * (g0 * u0 + g1 * u1) + c0
            better = v < best
            best = np.where(better, v, best)
            U[better] = np.column_stack([u0, u1])[better]
    return best, U
