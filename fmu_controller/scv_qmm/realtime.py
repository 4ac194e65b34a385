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
feasible when ``<= c_max``. Every shape is evaluated at every sample (``[G | f]' Q0^-1
[G | f]`` per shape, one compiled call, :mod:`scv_qmm.kernels`); the smallest feasible one is
taken, ``c`` backed off by ``1e-8`` relative,
and (17) is checked for that sample (its Schur complement, the same acceptance as the
eigenvalue test). Candidates failing are skipped (up to :data:`MAX_TRIES`, then the previous
certified shape, the candidate of the recursive-feasibility argument); when none is certified
the controller's documented fallback applies (status 2). See ``docs/realtime.md``.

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

import numpy as np

from .certificate import TOL_U, Certificate, Solution
from .kernels import LIB, RtContext, context, dot, mv
from .lmi import arrow, lmi17_parts, np_bmat, psd_sqrt
from .realtime_shapes import RealtimeSolution, box_qp, schur17, shape_certificate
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
            eig, reason = shape_certificate(table.Q[i], table.W[i], table.Y[i], table.X[i],
                                            self.vertices, self.Q1h, self.Rh, self.Nb, self.tol)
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
        self._worst_f = [float(w) for w in self._worst]
        self._X0t = [(float(a), float(b)) for a, b in self._X0d]
        self._details = [f"realtime: shape {k} ({self.origins[k]})" for k in range(n)]
        self._Kq, self._Kw = schur17(self._Q0, self._W0, self.d, self.tol)
        for a in (self._Q0, self._W0, self._Y0, self._X0, self._Qi16, self._Wi, self._X0d,
                  self._F0, self._Kq, self._Kw, self._worst):
            a.flags.writeable = False
        self._shapes = (self._Q0, self._W0, self._Y0, self._X0)
        R = 0.5 * (self.R + self.R.T)
        self._Rd = np.array([self.R[0, 0], self.R[1, 1]])
        self._r01 = 0.5 * (self.R[0, 1] + self.R[1, 0])
        self._Rf = (float(R[0, 0]), float(R[0, 1]), float(R[1, 1]))
        self._NbT = np.ascontiguousarray(self.Nb.T)
        self._Q1c = np.ascontiguousarray(self.Q1)
        self._Kq16, self._Kwf = self._Kq.reshape(n, 16), self._Kw.reshape(n, r * r)
        self._Qi = self._Qi16.reshape(n, 4, 4)
        self._wreq, self._tkey, self._loaded = None, None, None
        self._cmaxb = np.zeros(n)                 # c_max per shape for the tail _tkey
        self._cmax = self._cmaxb.view()           # what callers get: read-only
        self._cmax.flags.writeable = False
        # the sample's data and terms, shared by both forms (scv_qmm.kernels)
        self._xsb, self._box = np.zeros((self.d + 1, 4)), np.zeros(4)   # box: lo0 lo1 hi0 hi1
        self._tail, self._first = np.zeros(2), np.zeros(3)   # scv_rt_first: in, out
        self._Phib, self._Gdb, self._Gb = np.zeros((4, 4)), np.zeros((4, 4)), np.zeros((4, 2))
        self._f, self._S, self._q = np.zeros(4), np.zeros(r * r), np.zeros(1)
        self._P, self._wis = np.zeros((n, 9)), np.zeros(n)
        self._vals, self._U = np.zeros(n), np.zeros((n, 2))
        self._ctx, self._ctxp, self._lib = None, None, LIB   # the library at construction
        if LIB is not None and n and self.d <= 64 and r <= 16:
            self._ctx, self._ctxp = context(
                RtContext, n=n, d=self.d, r=r, Qi16=self._Qi16, Wi=self._Wi, Kq=self._Kq16,
                Kw=self._Kwf, NbT=self._NbT, Q1=self._Q1c, R00=float(self._Rd[0]),
                R11=float(self._Rd[1]),
                r01=float(self._r01), xs=self._xsb, Phi=self._Phib, Gd=self._Gdb, G=self._Gb,
                box=self._box, cmax=self._cmaxb, f=self._f, S=self._S, q=self._q, P=self._P,
                wis=self._wis, vals=self._vals, U=self._U, X0d=self._X0d, backoff=BACKOFF,
                gfloor=GAMMA_FLOOR, tol=self.tol, tol_u=TOL_U, C00=self._Rf[0],
                C01=self._Rf[1], C11=self._Rf[2], tail=self._tail, first=self._first)

    # -- online ---------------------------------------------------------------------------
    def _load(self, req: SolveRequest) -> None:
        """Copy the sample's data into the work arrays both forms read."""
        self._xsb[...] = req.xs
        if req.current is not self._loaded:          # else the same read-only model as before
            Phi, Gd, G = req.current
            self._Phib[...] = Phi
            self._Gdb[...] = Gd
            self._Gb[...] = G
            self._loaded = None if any(a.flags.writeable for a in req.current) else req.current
        box = self._box
        box[:2] = req.u_lo
        box[2:] = req.u_hi
        self._wreq = req

    def _terms(self, req: SolveRequest) -> None:
        """The sample's terms shared by :meth:`shape_values` and :meth:`certificate` (numpy
        form): ``f = Phi x(k) + Gd x(k-d)``, ``S = sum_i r_i r_i'`` (``r_i = Nb' x(k-i)``,
        ``i < d``) and ``q = x'Q1x``, in the work arrays."""
        self._load(req)
        X, d = self._xsb, self.d
        x0 = X[0]
        self._f[:] = mv(self._Phib, x0) + mv(self._Gdb, X[d])
        R = mv(self._NbT[None], X[:d, None, :])             # (d, r): r_i
        RT = np.ascontiguousarray(R.T)
        self._S[:] = mv(RT[:, None, :], RT[None]).ravel()    # (r, r): sum_i r_i r_i'
        self._q[0] = dot(x0, mv(self._Q1c, x0))

    def _cmax_of(self, tail: np.ndarray) -> np.ndarray:
        """``min_j tail_j^2 / X0_jj`` per shape (kept while the tail does not change)."""
        key = tail.tolist()
        if key != self._tkey:
            C = (tail * tail) / self._X0d
            np.minimum(C[:, 0], C[:, 1], out=self._cmaxb)
            self._tkey = key
        return self._cmax

    def shape_values(self, req: SolveRequest, full: bool = True
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Best ``gamma`` of every shape for one sample (the 2-D box QP in closed form).

        ``phi_S(u) = u'Hu + 2 g'u + c0`` per shape, from ``[G | f]' Q0^-1 [G | f]`` (``f = Phi
        x(k) + Gd x(k-d)``) and ``W0^-1 . S``, then the closed form of every shape
        (:func:`closed_form_values`). The compiled twin
        (``scv_rt_values`` of :mod:`scv_qmm.kernels`) gives the same numbers, bit for bit.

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
            ``min_j tail_j^2 / X0_jj`` (read-only).
        """
        cmax = self._cmax_of(req.tail)
        if self._ctx is not None:
            self._load(req)
            self._lib.scv_rt_values(self._ctxp, int(full))
            return self._vals.copy(), self._U.copy(), cmax
        with np.errstate(all="ignore"):     # a non-finite request gives inf/NaN values, quietly
            self._terms(req)
            MT = np.concatenate([self._Gb.T, self._f[None]])  # [G | f]', (3, 4)
            Z = mv(self._Qi[:, None], MT[None, :, None, :])   # (N, 3, 4): Qi_k MT[s]
            P = mv(MT[None, :, None, :], Z[:, None]).reshape(-1, 9)  # [G | f]' Qi_k [G | f]
            wis = mv(self._Wi, self._S)
            vals, U = closed_form_values(P, wis, float(self._q[0]), self._Rd, self._r01,
                                         req.u_lo, req.u_hi, cmax, full)
        return vals, U, cmax

    def solve(self, req: SolveRequest, prev: Solution | None,
              check: Callable[[Solution], Certificate]) -> tuple[SolveOutcome, Certificate | None]:
        """Best certified scaled shape for this sample; never raises for numerical trouble.

        The :data:`MAX_TRIES` shapes of smallest gamma are certified in turn; if none passes,
        the shape of ``prev`` (the last certified solution) is tried as well, evaluated
        exactly: it is the candidate of the recursive-feasibility argument
        (docs/realtime.md). ``check`` (the full :func:`~scv_qmm.certificate.certify`) is part
        of the strategy interface; the certificate used here (:meth:`certificate`) rebuilds
        the sample-dependent LMI (17) and is identical to it in value up to roundoff. With the
        compiled kernels the first candidate (values, choice, scale, certificate) is one call,
        ``scv_rt_first``, the same numbers as the numpy path below it.
        """
        t0 = time.perf_counter()
        if self._ctx is not None:
            cmax = self._cmax_of(req.tail)
            self._load(req)
            self._tail[:] = req.tail
            if self._lib.scv_rt_first(self._ctxp) == 1:   # the first candidate, certified
                kf, c, e17 = self._first.tolist()
                k = int(kf)
                return self._outcome(k, self.solution(k, c, self._U[k]),
                                     self._cert(k, e17, ""), 1, t0)
            vals, U = self._vals.copy(), self._U.copy()    # as shape_values(req, False)
        else:
            vals, U, cmax = self.shape_values(req, full=False)
        k = int(vals.argmin())              # the first candidate (unless all are infeasible)
        cert = None
        if math.isfinite(float(vals[k])):
            sol, cert = self._candidate(k, vals, U, cmax, req)
            if cert.ok:
                return self._outcome(k, sol, cert, 1, t0)
        return self._solve_rest(req, prev, (vals, U, cmax), k, cert, t0)

    def _outcome(self, k: int, sol: RealtimeSolution, cert: Certificate, tries: int, t0: float
                 ) -> tuple[SolveOutcome, Certificate]:
        """The outcome of the certified candidate ``sol`` of shape ``k``, the ``tries``-th."""
        self.last_tries = tries
        return SolveOutcome("solved", sol, self._details[k], tries, time.perf_counter() - t0), cert

    def _candidate(self, k: int, vals: np.ndarray, U: np.ndarray, cmax: np.ndarray,
                   req: SolveRequest) -> tuple[RealtimeSolution, Certificate]:
        v = float(vals[k])
        c = min(max(v * (1.0 + BACKOFF), GAMMA_FLOOR), float(cmax[k]))
        if c < v:
            c = v
        sol = self.solution(k, c, U[k])
        return sol, self.certificate(sol, req)

    def _solve_rest(self, req: SolveRequest, prev: Solution | None, values: tuple,
                    first: int, cert: Certificate | None, t0: float
                    ) -> tuple[SolveOutcome, Certificate | None]:
        """The candidates after the best one (``first``, certificate ``cert``, None if it
        was infeasible): the next in order of gamma, then ``prev``'s shape."""
        vals, U, cmax = values
        tried = 0 if cert is None else 1
        order = [int(k) for k in np.argsort(vals)[:MAX_TRIES]]
        kp = self.shape_index(prev)
        if kp >= 0 and kp not in order:
            order.append(kp)
        for k in order:
            if k == first and tried:
                continue
            if k == kp and not math.isfinite(float(vals[k])):
                vals, U, cmax = self.shape_values(req, full=True)  # skipped by full=False
            if not math.isfinite(float(vals[k])):
                continue
            tried += 1
            sol, cert = self._candidate(k, vals, U, cmax, req)
            if cert.ok:
                return self._outcome(k, sol, cert, tried, t0)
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
        return RealtimeSolution.scaled(c, np.array(u, dtype=float), int(k), self._shapes,
                                       self._F0[k])

    def lmi17_normalised(self, k: int, c: float, u: np.ndarray, req: SolveRequest
                         ) -> np.ndarray:
        """(17) of shape ``k`` scaled by ``c`` at first move ``u``, diagonally normalised
        (assembled from :func:`~scv_qmm.lmi.lmi17_parts`; used for the eigenvalue of a
        rejected candidate and by the tests)."""
        xs, d = req.xs, self.d
        Phi, Gd, G = req.current
        m = Phi @ xs[0] + Gd @ xs[d] + G @ u
        border, diag = lmi17_parts(c, c * self._Q0[k], c * self._W0[k], self.Q1h @ xs[0],
                                   self.Rh @ u, m, [self.Nb.T @ x for x in xs[:d]])
        M = arrow(border, diag, np_bmat, lambda v: v.reshape(-1, 1))
        s = 1.0 / np.sqrt(np.diag(M))
        return s[:, None] * M * s[None, :]

    def certificate(self, sol: RealtimeSolution, req: SolveRequest) -> Certificate:
        """Certificate of a scaled shape for this sample (same tests as ``certify``).

        (17): its normalised matrix is ``[[1, cn'], [cn, Dn]]`` (``Dn``: the shape's normalised
        diagonal blocks), so ``lambda_min >= -tol`` iff the Schur complement ``1 + tol -
        cn' (Dn + tol I)^-1 cn >= 0`` (``Dn + tol I > 0`` for a certified shape): a few
        products with :func:`~scv_qmm.realtime_shapes.schur17`'s matrices, the same acceptance
        as the eigenvalue test (tests/unit/controller/test_qmm_certificate_schur.py).
        ``min_eigs["17"]`` is that margin (``>= -tol`` exactly when the eigenvalue is); a
        rejected candidate reports the eigenvalue. (18'), (19), Q, W: the shape's stored values
        (independent of ``c`` and the sample); then (19)'s bound on ``X`` and (20).
        """
        k, c = sol.shape, sol.gamma
        u0, u1 = sol.u.tolist()
        if not (math.isfinite(c) and c > 0.0 and math.isfinite(u0) and math.isfinite(u1)):
            return Certificate(False, -np.inf, {}, "non-finite solution")
        if self._wreq is not req:
            with np.errstate(all="ignore"):   # a non-finite request: inf/NaN terms, quietly
                self._terms(req)
        tol = self.tol
        R00, R01, R11 = self._Rf
        if self._ctx is not None:
            quad = self._lib.scv_rt_quad(self._ctxp, k, u0, u1, R00, R01, R11, tol)
        else:
            with np.errstate(all="ignore"):
                m = self._f + mv(self._Gb, sol.u)
                quad = (float(self._q[0]) + R00 * u0 * u0 + 2.0 * R01 * u0 * u1
                        + R11 * u1 * u1) / (1.0 + tol) + dot(m, mv(self._Kq[k], m)) \
                    + dot(self._Kwf[k], self._S)
        margin = c * (1.0 + tol) - quad
        e17 = margin / c - tol
        if not margin >= 0.0:
            with np.errstate(all="ignore"):
                M = self.lmi17_normalised(k, c, sol.u, req)
                e17 = float(np.linalg.eigvalsh(M)[0]) if np.all(np.isfinite(M)) else -np.inf
        if not margin >= 0.0:
            return self._cert(k, e17, f"LMI 17 violated ({e17:.3g})")
        t0, t1 = req.tail.tolist()
        X0, X1 = self._X0t[k]
        if c * X0 > t0 * t0 * (1.0 + tol) + 1e-300 or c * X1 > t1 * t1 * (1.0 + tol) + 1e-300:
            return self._cert(k, e17, "(19) X_jj exceeds the tail bound")
        lo0, lo1 = req.u_lo.tolist()
        hi0, hi1 = req.u_hi.tolist()
        if u0 < lo0 - TOL_U or u1 < lo1 - TOL_U or u0 > hi0 + TOL_U or u1 > hi1 + TOL_U:
            return self._cert(k, e17, "(20) first move outside the bounds")
        return self._cert(k, e17, "")

    def _cert(self, k: int, e17: float, reason: str) -> Certificate:
        """Shape ``k``'s certificate with (17)'s margin ``e17`` (ok when no ``reason``)."""
        return Certificate(not reason, min(e17, self._worst_f[k]),
                           {**self.shape_eigs[k], "17": e17}, reason)


def closed_form_values(P: np.ndarray, wis: np.ndarray, wq: float, Rd: np.ndarray, r01: float,
                       lo: np.ndarray, hi: np.ndarray, cmax: np.ndarray, full: bool
                       ) -> tuple[np.ndarray, np.ndarray]:
    """``min phi`` over the box and its minimiser per shape, from the sample's products.

    ``P`` (N, 9): ``[G | f]' Q0^-1 [G | f]`` per shape, row-major 3x3 (entry ``3a + b``);
    ``wis``: ``W0^-1 . S`` per shape; ``phi_S(u) = u'Hu + 2 g'u + c0`` with ``H = [[P0 + R00,
    P1 + r01], [., P4 + R11]]``, ``g = (P2, P5)``, ``c0 = P8 + wis + wq``. The numpy form of
    ``scv_shape_values`` in ``_kernels.c`` (the reference it is tested against, bit for bit;
    used when the library is not built). See :meth:`RealtimeStrategy.shape_values`.
    """
    Hd = P[:, 0:5:4] + Rd               # h00, h11
    h01 = P[:, 1] + r01
    gp = P[:, 2:6:3]                    # g0, g1
    c0 = P[:, 8] + wis + wq
    det = Hd[:, 0] * Hd[:, 1] - h01 * h01
    U = (h01[:, None] * P[:, 5::-3] - Hd[:, ::-1] * gp) / det[:, None]
    GU = gp * U
    phi = c0 + GU[:, 0] + GU[:, 1]
    ok = (U >= lo) & (U <= hi)
    inbox = ok[:, 0] & ok[:, 1]
    feas = phi <= cmax
    vals = np.where(inbox & feas, phi, np.inf)
    todo = feas > inbox                 # feasible, minimiser outside the box
    if not full and np.count_nonzero(todo):
        todo &= phi < vals[vals.argmin()]
    if np.count_nonzero(todo):
        k = np.nonzero(todo)[0]
        H = (Hd[k, 0], h01[k], Hd[k, 1])
        vk, uk = box_qp(H, (gp[k, 0], gp[k, 1]), c0[k], lo, hi)
        vals[k] = np.where(vk <= cmax[k], vk, np.inf)
        U[k] = uk
    return vals, U
