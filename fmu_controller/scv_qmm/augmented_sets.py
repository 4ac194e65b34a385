"""Online law of the augmented-state sets: the smallest certified member containing ``xi``.

The nested ellipsoids, their certificate and the interpolation between neighbours are
described in :mod:`scv_qmm.augmented` ("Online law", "Guarantee", "Margin scale"); this module
holds the per-sample selection (:class:`NestedSets`) built from a stored
:class:`~scv_qmm.augmented.AugmentedDesign`.

References
----------
.. [1] Z. Wan, M. V. Kothare, "An efficient off-line formulation of robust model predictive
   control using linear matrix inequalities", Automatica 39 (2003).
"""
from __future__ import annotations

import math
import operator
from dataclasses import dataclass

import numpy as np

from .kernels import LIB, SetsContext, context, mv
from .records import quick_init

__all__ = ["NestedSets", "Selection"]


@quick_init
@dataclass(frozen=True)
class Selection:
    """Outcome of :meth:`NestedSets.select`.

    Attributes
    ----------
    certified : bool
        ``xi`` lies in the (margin-scaled) outermost set.
    level : float
        Certifying member ``j + 1 - mu`` in ``[0, N-1]`` (integer = a stored set); -1 outside.
    u : ndarray, shape (2,)
        Deviation command ``F(level) xi`` [rad]; outside: ``F_0 xi`` (unsaturated).
    value : float
        ``xi' P_0 xi / a^2`` (``<= 1`` inside the outermost set).
    """

    certified: bool
    level: float
    u: np.ndarray
    value: float


class NestedSets:
    """Online selection of the smallest certified member containing ``xi`` (see module doc).

    Parameters
    ----------
    des : AugmentedDesign
        The stored design.
    """

    def __init__(self, des: "AugmentedDesign") -> None:  # noqa: F821 (scv_qmm.augmented
        # imports this module; the annotation is not evaluated, so no import back)
        self.N = N = des.Q.shape[0]
        self.n = des.Q.shape[1]
        self.F = np.ascontiguousarray(des.F, dtype=float)
        self.rho = des.rho
        self.margins = des.margins
        self._models = des.vertex_models()
        nv, n = len(self._models), self.n
        # the vertex successors A_a,i xi + B_a,i u of every vertex in two products
        self._A = np.concatenate([A for A, _ in self._models]) if nv else np.zeros((0, n))
        self._B = np.concatenate([B for _, B in self._models]) if nv else np.zeros((0, 2))
        self._nv = nv
        self._Pflat = np.ascontiguousarray(des.P.reshape(N, -1), dtype=float)
        self._margins = [float(m) for m in des.margins]
        self._scale_key, self._scale = None, 1.0   # scale(): the last tail and its scale
        self._pairs = []
        for j in range(N - 1):
            Li = np.linalg.inv(np.linalg.cholesky(des.Q[j + 1]))
            lam, U = np.linalg.eigh(Li @ (des.Q[j] - des.Q[j + 1]) @ Li.T)
            S = Li.T @ U                         # Q(mu)^-1 = S diag(1/(1 + mu lam)) S'
            self._pairs.append((S.T.copy(), np.maximum(lam, 0.0), des.Y[j + 1] @ S,
                                (des.Y[j] - des.Y[j + 1]) @ S))
        # the sample's data, and the stacked constants of the compiled forms (scv_qmm.kernels)
        self._PlastT = np.ascontiguousarray(des.P[-1].T)
        self._ctx, self._ctxp, self._lib = None, None, LIB   # the library at construction
        if LIB is not None and N > 1 and self.n <= 32 and nv * self.n <= 1024:
            c = np.ascontiguousarray
            self._ctx, self._ctxp = context(
                SetsContext, N=N, n=self.n, nv=nv, Pflat=self._Pflat, F=self.F, T=c(np.stack([q[0] for q in self._pairs])),
                lam=c(np.stack([q[1] for q in self._pairs])),
                Z0=c(np.stack([q[2] for q in self._pairs])),
                Z1=c(np.stack([q[3] for q in self._pairs])), PlastT=self._PlastT,
                A=c(self._A, dtype=float), B=c(self._B, dtype=float),
                rho=c(self.rho, dtype=float), xi=np.zeros(self.n), u=np.zeros(2),
                g=np.zeros(N), out=np.zeros(4))
            self._xib, self._ub = self._ctx._arrays["xi"], self._ctx._arrays["u"]
            self._out = self._ctx._arrays["out"]

    def scale(self, tail: np.ndarray) -> float:
        """Margin scale ``a = min(1, min_c tail_c / m_c)`` for the available margin ``tail``
        (kept while the tail's values do not change: the planner's tail is constant between
        and after its transitions)."""
        tail = np.asarray(tail, dtype=float)
        key = tail.tobytes()                # bit for bit: -0.0 and NaN payloads included
        if key == self._scale_key:
            return self._scale
        r = list(map(operator.truediv, tail.tolist(), self._margins))
        if any(map(math.isnan, r)):
            a = 1.0                         # as min(1.0, nan) of the numpy form
        else:
            a = float(min(1.0, min(r)))
        self._scale_key, self._scale = key, a
        return a

    def select(self, xi: np.ndarray, a: float = 1.0) -> Selection:
        """Smallest certified member containing ``xi`` in the sets scaled by ``a`` (0 < a <= 1).

        Parameters
        ----------
        xi : ndarray, shape (n,)
            Augmented deviation ``[x(k); ...; x(k-d)]`` [SI].
        a : float
            Margin scale (see :meth:`scale`).
        """
        if self._ctx is not None and xi.shape == self._xib.shape:
            self._xib[:] = xi
            where = self._lib.scv_sets_select(self._ctxp, a)   # 0 outside, 1 and 2 inside
            if where >= 0:
                return self._compiled(where)
        g = mv(self._Pflat, np.multiply.outer(xi, xi).ravel()).tolist()
        a2 = a * a
        if not a > 0.0 or not g[0] <= a2:
            return Selection(False, -1.0, mv(self.F[0], xi), g[0] / a2 if a > 0 else np.inf)
        over = next((j for j, v in enumerate(g) if v > a2), -1)
        if over < 0:
            return Selection(True, float(self.N - 1), mv(self.F[-1], xi), g[0] / a2)
        j = over - 1
        T, lam, Z0, Z1 = self._pairs[j]
        y = mv(T, xi)
        mu = _root(y * y / a2, lam)
        u = mv(Z0 + mu * Z1, y / (1.0 + mu * lam))
        return Selection(True, j + 1.0 - mu, u, g[0] / a2)

    def select_contracts(self, xi: np.ndarray, a: float, du: np.ndarray
                         ) -> tuple[Selection, bool]:
        """:meth:`select`, and whether ``du`` maps ``xi`` into the selected member (scaled
        by ``a``; :meth:`contracts`, False outside every member): one compiled call."""
        if self._ctx is not None and xi.shape == self._xib.shape:
            self._xib[:] = xi
            self._ub[:] = du
            where = self._lib.scv_sets_refine(self._ctxp, a)   # select's code, + 4: contracts
            if where >= 0:
                return self._compiled(where & 3), where >= 4
        sel = self.select(xi, a)
        return sel, sel.certified and self.contracts(xi, du, sel.level, a)

    def _compiled(self, where: int) -> Selection:
        """The selection ``scv_sets_select`` left in ``out`` (``where``: its code)."""
        level, u0, u1, value = self._out.tolist()
        return Selection(where > 0, level, np.array([u0, u1]), value)

    def member_value(self, xi: np.ndarray, level: float, a: float = 1.0) -> float:
        """``xi' Q(level)^-1 xi / a^2`` of the member ``level`` (``<= 1``: ``xi`` inside it)."""
        if level >= self.N - 1:
            return float(xi @ self._Pflat[-1].reshape(self.n, self.n) @ xi) / (a * a)
        j = int(np.floor(level))
        T, lam, _, _ = self._pairs[j]
        y = T @ xi
        return float(np.sum(y * y / (1.0 + (j + 1.0 - level) * lam))) / (a * a)

    def contracts(self, xi: np.ndarray, u: np.ndarray, level: float, a: float = 1.0) -> bool:
        """True when ``u`` maps ``xi`` into ``rho E(level)`` (scaled by ``a``) at every vertex.

        ``rho`` is the guaranteed contraction of the member (``rho_j`` of the segment's outer
        set ``j = floor(level)``). The successors of the polytope are convex combinations of
        the vertex successors ``A_a,i xi + B_a,i u`` and the member is convex, so this holds
        for every model of the polytope (``pi`` held over the sample). All vertices at once
        (:meth:`member_value` per vertex is the reference form).
        """
        if self._ctx is not None and math.isfinite(level) and xi.shape == self._xib.shape:
            self._xib[:] = xi
            self._ub[:] = u
            ok = self._lib.scv_sets_contracts(self._ctxp, level, a)
            if ok >= 0:
                return ok == 1
        j = math.floor(level)
        rho = self.rho[min(j, self.N - 1)]
        S = (mv(self._A, xi) + mv(self._B, u)).reshape(self._nv, self.n)
        if level >= self.N - 1:
            Y = mv(S[:, None, :], self._PlastT[None])      # rows S_i' P_last
            v = (Y * S).sum(axis=1)
        else:
            T, lam, _, _ = self._pairs[j]
            Y = mv(S[:, None, :], T[None])
            v = (Y * Y / (1.0 + (j + 1.0 - level) * lam)).sum(axis=1)
        aa, rr = a * a, rho * rho
        return all(x / aa <= rr for x in v.tolist())    # = np.all(v / aa <= rr)


def _root(y2: np.ndarray, lam: np.ndarray) -> float:
    """Smallest ``mu in [0, 1]`` with ``h(mu) = sum y2 / (1 + mu lam) <= 1``.

    ``h`` is convex and decreasing, ``h(0) > 1 >= h(1)``: Newton from ``mu = 0`` increases
    monotonically toward the root from below; the returned ``mu`` is checked (``h(mu) <= 1``) and
    falls back to the outer set (``mu = 1``) if roundoff leaves it outside.
    """
    mu = 0.0
    for _ in range(30):
        den = 1.0 + mu * lam
        t = y2 / den
        h = float(t.sum()) - 1.0
        dh = -float((t * lam / den).sum())
        if dh >= 0.0:
            break
        step = -h / dh
        mu += step
        if step <= 1e-13 * max(mu, 1e-3) or mu >= 1.0:
            break
    mu = min(1.0, mu * (1.0 + 1e-9) + 1e-12)
    if float((y2 / (1.0 + mu * lam)).sum()) > 1.0:
        mu = 1.0
    return mu
