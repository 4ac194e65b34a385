"""Real-time mode: precomputed (Q, W, Y, X) shapes, closed-form gamma and first move.

Why it is exact where it matters
--------------------------------
With a shape ``S = (Q0, W0, Y0, X0)`` (a certified exact solution divided by its gamma) and a
scale ``c > 0``, take ``gamma = c``, ``(Q, W, Y, X) = c S``:

* (18') at every vertex and (19) are linear and homogeneous in ``(gamma, Q, W, Y, X)`` and
  independent of the state, so ``M(c S) = c M(S)``; the certificate's diagonal normalisation
  ``D^-1/2 M D^-1/2`` removes ``c`` exactly. Their certificate (and ``Q > 0``, ``W > 0``) is
  therefore evaluated once per shape, at construction, with the controller's own vertex models.
* (17) is, by the Schur complement (``gamma I``, ``Q``, ``W`` > 0), equivalent to
  ``c >= phi(u) = x'Q1x + u'Ru + m(u)' Q0^-1 m(u) + sum_i r_i' W0^-1 r_i`` with
  ``m(u) = Phi x(k) + Gd x(k-d) + G u``, ``r_i = Nb' x(k-i)``: a convex quadratic in ``u``.
* (19)'s bound gives ``c <= c_max = min_j tail_j^2 / X0_jj``; (20) is the box on ``u``.

So the best ``gamma`` of a shape is ``min phi(u)`` over the box (a 2-D box QP, closed form),
feasible when ``<= c_max``. Every shape of the table is evaluated at every sample (vectorised,
``N`` shapes in a few matrix products); the smallest feasible one is taken, ``c`` backed off by
``1e-8`` relative, and (17) is rebuilt and eigen-checked for that sample. Candidates failing
are skipped (up to :data:`MAX_TRIES`, then the previous certified shape, the candidate of the
recursive-feasibility argument); when none is certified the controller's documented fallback
applies (status 2). Recursive feasibility: see ``docs/realtime.md``.

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
.. [2] Y. Lu, Y. Arkun, "Quasi-Min-Max MPC algorithms for LPV systems", Automatica 36 (2000).
.. [3] M. V. Kothare, V. Balakrishnan, M. Morari, "Robust constrained model predictive
   control using linear matrix inequalities", Automatica 32 (1996).
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .certificate import TOL_PD, TOL_U, Certificate, Solution, normalised_min_eig
from .lmi import lmi18, lmi19, psd_sqrt
from .realtime_table import REGENERATE, RealtimeTableError, ShapeTable
from .solver import SolveOutcome, SolveRequest

__all__ = ["RealtimeStrategy", "RealtimeSolution", "RealtimeTableWarning", "MAX_TRIES",
           "BACKOFF", "GAMMA_FLOOR"]

MAX_TRIES = 3
"""Candidates (in order of gamma) whose certificate is evaluated before giving up."""
BACKOFF = 1e-8
"""Relative back-off of ``c`` above ``min phi`` (keeps (17) strictly feasible)."""
GAMMA_FLOOR = 1e-30
"""Smallest ``gamma`` used (at an exactly zero deviation ``min phi = 0``)."""


class RealtimeTableWarning(UserWarning):
    """The shipped table does not fit the settings; a smaller one was computed."""


@dataclass(frozen=True)
class RealtimeSolution(Solution):
    """A scaled shape: the variables of :class:`Solution`, plus the shape index and its gain."""

    shape: int = -1
    gain: np.ndarray | None = None

    @property
    def F(self) -> np.ndarray:
        """State feedback ``F = Y Q^-1 = Y0 Q0^-1`` (precomputed per shape), shape (2, 4)."""
        return self.gain if self.gain is not None else super().F


class RealtimeStrategy:
    """Real-time QMM step from a table of certified shapes (see module docstring).

    Parameters
    ----------
    table : ShapeTable
        Shapes in original coordinates (``gamma = 1``).
    vertices : list of tuple of ndarray
        The controller's discrete vertex models ``(Phi_i, Gd_i, G_i)``.
    Q1, R : ndarray
        Weights, shapes (4, 4), (2, 2).
    d : int
        Delay in samples.
    tol : float
        Certificate tolerance (``ControllerSettings.cert_tol``).
    scaling : ndarray, shape (4,)
        State scaling ``Dx`` (only for the controller's zero-deviation test).

    Attributes
    ----------
    n_shapes : int
        Shapes kept after their construction-time certificate.
    rejected : list of tuple
        ``(index, origin, reason)`` of table shapes that failed it (dropped).
    shape_eigs : list of dict
        Normalised smallest eigenvalues of (18') per vertex, (19), Q, W per kept shape.
    table : ShapeTable
        The table in use (``table.source`` says where it came from).
    """

    name = "realtime"
    handles_zero_deviation = True  # the closed form is exact at a zero deviation

    def __init__(self, table: ShapeTable, vertices: list[tuple], Q1: np.ndarray,
                 R: np.ndarray, d: int, tol: float, scaling: np.ndarray) -> None:
        t0 = time.perf_counter()
        self.vertices, self.d, self.tol = vertices, d, float(tol)
        self.Dx = np.asarray(scaling, dtype=float)
        self.Q1, self.R = np.asarray(Q1, dtype=float), np.asarray(R, dtype=float)
        self.Q1h, self.Rh = psd_sqrt(self.Q1), psd_sqrt(self.R)
        self.Nb = np.array(table.Nb, dtype=float)
        self._check_basis()
        keep, self.rejected, self.shape_eigs = [], [], []
        for i in range(len(table)):
            eig, reason = self._shape_certificate(table.Q[i], table.W[i], table.Y[i],
                                                  table.X[i])
            if reason:
                self.rejected.append((i, table.origins[i], reason))
            else:
                keep.append(i)
                self.shape_eigs.append(eig)
        self.table = table
        self._prepare(table, keep)
        self.last_tries = 0
        self.build_time = time.perf_counter() - t0

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_table(cls, s, vertices: list[tuple], table: ShapeTable) -> "RealtimeStrategy":
        """Build from a :class:`~scv_qmm.settings.ControllerSettings`, the vertex models and a
        shape table (:func:`scv_qmm.factory.solver_for` picks the table: the shipped one, or
        one designed at construction when it does not fit the settings).

        Raises
        ------
        RealtimeTableError
            No shape of the table passes its certificate.
        """
        st = cls(table, vertices, s.Q1, s.Rw, s.delay, s.cert_tol, s.scaling)
        if st.n_shapes == 0:
            raise RealtimeTableError(f"realtime: no shape of {table.source} passes its "
                                     f"certificate ({st.rejected[:3]}...); regenerate it with "
                                     f"`{REGENERATE}` or use mode='exact'")
        return st

    def _check_basis(self) -> None:
        """``Nb`` must carry every vertex ``Gd_i`` (``Gd_i = H_i Nb'``)."""
        P = self.Nb @ np.linalg.pinv(self.Nb)
        for _, Gd, _ in self.vertices:
            if np.abs(Gd - Gd @ P).max() > 1e-9 * max(1.0, float(np.abs(Gd).max())):
                raise RealtimeTableError("realtime: the table's delay basis Nb does not span "
                                         "the rows of the vertex A_d models; regenerate it "
                                         f"with `{REGENERATE}`")

    def _shape_certificate(self, Q, W, Y, X) -> tuple[dict, str]:
        """State-independent part of the certificate of one shape (``gamma = 1``)."""
        if not all(np.all(np.isfinite(a)) for a in (Q, W, Y, X)):
            return {}, "non-finite shape"
        eig = {"Q": normalised_min_eig(Q), "W": normalised_min_eig(W)}
        for i, (Phi, Gd, G) in enumerate(self.vertices):
            eig[f"18.{i}"] = normalised_min_eig(lmi18(1.0, Q, W, Y, Phi, Gd, G, self.Q1h,
                                                      self.Rh, self.Nb))
        eig["19"] = normalised_min_eig(lmi19(X, Y, Q))
        if eig["Q"] <= TOL_PD or eig["W"] <= TOL_PD:
            return eig, "Q or W not positive definite"
        bad = [k for k, v in eig.items() if k not in ("Q", "W") and v < -self.tol]
        if bad:
            return eig, f"LMI {bad[0]} violated ({eig[bad[0]]:.3g})"
        if np.any(np.diag(X) <= 0.0):
            return eig, "X has a non-positive diagonal"
        return eig, ""

    def _prepare(self, table: ShapeTable, keep: list[int]) -> None:
        """Per-shape constants of the online step (read-only arrays)."""
        idx = np.asarray(keep, dtype=int)
        self.n_shapes = n = idx.size
        self.origins = [table.origins[i] for i in keep]
        r = self.Nb.shape[1]
        self._Q0, self._W0 = table.Q[idx].copy(), table.W[idx].copy()
        self._Y0, self._X0 = table.Y[idx].copy(), table.X[idx].copy()
        Qi = np.linalg.inv(self._Q0) if n else np.zeros((0, 4, 4))
        Wi = np.linalg.inv(self._W0) if n else np.zeros((0, r, r))
        self._Qi16 = 0.5 * (Qi + Qi.transpose(0, 2, 1)).reshape(n, 16)
        self._Wi = 0.5 * (Wi + Wi.transpose(0, 2, 1)).reshape(n, r * r)
        self._X0d = np.einsum("nii->ni", self._X0).copy()
        self._F0 = np.einsum("nij,njk->nik", self._Y0, Qi)
        self._worst = np.array([min(v for k, v in e.items() if k not in ("Q", "W"))
                                for e in self.shape_eigs])
        # normalised diagonal blocks of (17) per shape (independent of c, see _check17)
        d = self.d
        m = 11 + r * d
        self._sq0 = np.ones((n, m - 1))
        self._T17 = np.zeros((n, m, m))
        self._T17[:, 0, 0] = 1.0
        for k in range(n):
            blocks = [np.eye(4), np.eye(2), self._Q0[k]] + [self._W0[k]] * d
            dg = np.concatenate([np.diag(b) for b in blocks])
            s = 1.0 / np.sqrt(dg)
            j = 1
            for b in blocks:
                nb = b.shape[0]
                self._T17[k, j:j + nb, j:j + nb] = s[j - 1:j - 1 + nb, None] * b \
                    * s[None, j - 1:j - 1 + nb]
                j += nb
            self._sq0[k] = np.sqrt(dg)
        for a in (self._Q0, self._W0, self._Y0, self._X0, self._Qi16, self._Wi, self._X0d,
                  self._F0, self._T17, self._sq0, self._worst):
            a.flags.writeable = False
        self._R = self.R

    # -- online ---------------------------------------------------------------------------
    def shape_values(self, req: SolveRequest, full: bool = True
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Best ``gamma`` of every shape for one sample (the 2-D box QP in closed form).

        Parameters
        ----------
        req : SolveRequest
            The sample's data.
        full : bool
            Solve the box-constrained QP of every shape; with False only of the shapes that
            can still beat the best unconstrained-feasible one (the others get ``inf``).

        Returns
        -------
        vals : ndarray, shape (N,)
            ``min phi`` over the box, ``inf`` where it exceeds ``c_max``.
        U : ndarray, shape (N, 2)
            Minimising first move per shape [rad].
        cmax : ndarray, shape (N,)
            ``min_j tail_j^2 / X0_jj``.
        """
        xs, d = req.xs, self.d
        Phi, Gd, G = req.current
        x0 = xs[0]
        f = Phi @ x0 + Gd @ xs[d]
        Rs = self.Nb.T @ np.column_stack(xs[:d])
        B = np.empty((16, 7))
        B[:, :4] = (G[:, None, :, None] * G[None, :, None, :]).reshape(16, 4)
        B[:, 4:6] = (G[:, None, :] * f[None, :, None]).reshape(16, 2)
        B[:, 6] = np.outer(f, f).ravel()
        P = self._Qi16 @ B
        R = self._R
        h00, h01, h11 = P[:, 0] + R[0, 0], P[:, 1] + 0.5 * (R[0, 1] + R[1, 0]), P[:, 3] + R[1, 1]
        g0, g1 = P[:, 4], P[:, 5]
        c0 = P[:, 6] + self._Wi @ (Rs @ Rs.T).ravel() + float(x0 @ self.Q1 @ x0)
        det = h00 * h11 - h01 * h01
        u0 = (h01 * g1 - h11 * g0) / det
        u1 = (h01 * g0 - h00 * g1) / det
        phi = c0 + g0 * u0 + g1 * u1
        lo, hi = req.u_lo, req.u_hi
        inbox = (u0 >= lo[0]) & (u0 <= hi[0]) & (u1 >= lo[1]) & (u1 <= hi[1])
        t2 = req.tail * req.tail
        cmax = np.minimum(t2[0] / self._X0d[:, 0], t2[1] / self._X0d[:, 1])
        vals = np.where(inbox & (phi <= cmax), phi, np.inf)
        U = np.column_stack([u0, u1])
        todo = ~inbox & (phi <= cmax)
        if not full and todo.any():
            todo &= phi < vals.min()
        if todo.any():
            k = np.nonzero(todo)[0]
            H = (h00[k], h01[k], h11[k])
            vk, uk = _box_qp(H, (g0[k], g1[k]), c0[k], lo, hi)
            vals[k] = np.where(vk <= cmax[k], vk, np.inf)
            U[k] = uk
        return vals, U, cmax

    def solve(self, req: SolveRequest, prev: Solution | None,
              check: Callable[[Solution], Certificate]) -> tuple[SolveOutcome, Certificate | None]:
        """Best certified scaled shape for this sample; never raises for numerical trouble.

        The :data:`MAX_TRIES` shapes of smallest gamma are certified in turn; if none passes,
        the shape of ``prev`` (the last certified solution) is tried as well, evaluated
        exactly: it is the candidate of the recursive-feasibility argument
        (docs/realtime.md). ``check`` (the full :func:`~scv_qmm.certificate.certify`) is part
        of the strategy interface; the certificate used here (:meth:`certificate`) rebuilds
        the sample-dependent LMI (17) and is identical to it in value up to roundoff.
        """
        t0 = time.perf_counter()
        with np.errstate(all="ignore"):
            vals, U, cmax = self.shape_values(req, full=False)
        order = [int(k) for k in np.argsort(vals)[:MAX_TRIES]]
        kp = self.shape_index(prev)
        if kp >= 0 and kp not in order:
            order.append(kp)
        cert, tried = None, 0
        for k in order:
            if k == kp and not math.isfinite(float(vals[k])):
                with np.errstate(all="ignore"):   # skipped by full=False: evaluate it exactly
                    vals, U, cmax = self.shape_values(req, full=True)
            v = float(vals[k])
            if not math.isfinite(v):
                continue
            tried += 1
            c = min(max(v * (1.0 + BACKOFF), GAMMA_FLOOR), float(cmax[k]))
            if c < v:
                c = v
            sol = self.solution(int(k), c, U[k])
            cert = self.certificate(sol, req)
            if cert.ok:
                self.last_tries = tried
                return (SolveOutcome("solved", sol, f"realtime: shape {int(k)} "
                                     f"({self.origins[k]})", tried,
                                     time.perf_counter() - t0), cert)
        self.last_tries = tried
        why = ("no table shape satisfies (17) with (19)/(20) at this sample" if tried == 0
               else f"no candidate certified ({cert.reason})")
        return SolveOutcome("failure", None, f"realtime: {why}", tried,
                            time.perf_counter() - t0), None

    def shape_index(self, sol: Solution | None) -> int:
        """Index of the kept shape ``sol`` is a scaling of, -1 if none (or ``sol`` is None).

        A :class:`RealtimeSolution` carries it; a plain :class:`Solution` (e.g. restored
        from a saved state) is matched by ``Q / gamma`` (relative difference <= 1e-12).
        """
        if sol is None:
            return -1
        k = getattr(sol, "shape", -1)
        if isinstance(sol, RealtimeSolution):
            return k if 0 <= k < self.n_shapes else -1
        g = float(sol.gamma)
        if not (math.isfinite(g) and g > 0.0) or self.n_shapes == 0:
            return -1
        err = np.abs(self._Q0 - np.asarray(sol.Q) / g).reshape(self.n_shapes, -1).max(axis=1)
        k = int(np.argmin(err))
        return k if err[k] <= 1e-12 * float(np.abs(self._Q0[k]).max()) else -1

    def solution(self, k: int, c: float, u: np.ndarray) -> RealtimeSolution:
        """Shape ``k`` scaled by ``c`` with first move ``u`` (original coordinates)."""
        return RealtimeSolution(c, np.array(u, dtype=float), c * self._Q0[k], c * self._W0[k],
                                c * self._Y0[k], c * self._X0[k], int(k), self._F0[k])

    def certificate(self, sol: RealtimeSolution, req: SolveRequest) -> Certificate:
        """Certificate of a scaled shape for this sample (same tests as ``certify``).

        (17) is rebuilt from the sample data and eigen-checked: its diagonal normalisation is
        ``1`` for the first row and ``sqrt(c) sqrt(diag(S-blocks))`` for the others, so the
        normalised matrix is the shape's normalised block diagonal (stored) bordered by
        ``col / sqrt(c diag)``. (18'), (19), Q, W: the shape's stored values (they do not
        change with ``c`` or the sample). Then (19)'s bound on ``X`` and (20).
        """
        k, c, u = sol.shape, sol.gamma, sol.u
        if not (math.isfinite(c) and c > 0.0 and np.all(np.isfinite(u))):
            return Certificate(False, -np.inf, {}, "non-finite solution")
        xs, d = req.xs, self.d
        Phi, Gd, G = req.current
        m = Phi @ xs[0] + Gd @ xs[d] + G @ u
        col = np.concatenate([self.Q1h @ xs[0], self.Rh @ u, m,
                              (self.Nb.T @ np.column_stack(xs[:d])).T.ravel()])
        M = self._T17[k].copy()
        cn = col / (math.sqrt(c) * self._sq0[k])
        M[0, 1:] = cn
        M[1:, 0] = cn
        e17 = float(np.linalg.eigvalsh(M)[0])
        eig = {**self.shape_eigs[k], "17": e17}
        worst = min(e17, float(self._worst[k]))
        if not math.isfinite(e17) or e17 < -self.tol:
            return Certificate(False, worst, eig, f"LMI 17 violated ({e17:.3g})")
        if np.any(c * self._X0d[k] > req.tail**2 * (1.0 + self.tol) + 1e-300):
            return Certificate(False, worst, eig, "(19) X_jj exceeds the tail bound")
        if np.any(u < req.u_lo - TOL_U) or np.any(u > req.u_hi + TOL_U):
            return Certificate(False, worst, eig, "(20) first move outside the bounds")
        return Certificate(True, worst, eig, "")


def _box_qp(H: tuple, g: tuple, c0: np.ndarray, lo: np.ndarray, hi: np.ndarray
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
