"""Exact online mode: solve (17)-(20) every sample with cvxpy (DPP, built once) + Clarabel.

A *strategy* turns a :class:`SolveRequest` (deviation history, current model, bounds) into a
:class:`SolveOutcome` (variables in original coordinates, or why there are none). The
controller certifies every outcome itself, so a second mode (e.g. a real-time mode with
precomputed shapes) only has to implement ``solve(request) -> SolveOutcome``.

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
.. [2] A. Agrawal et al., "Differentiating through a cone program" / cvxpy DPP (2019).
.. [3] P. Goulart, Y. Chen, "Clarabel: an interior-point solver for conic programs with
   quadratic objectives" (2024).
"""
from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable

import numpy as np

from .certificate import Certificate, Solution
from .lmi import ScaledProblem, delay_basis, psd_sqrt
from .solver import SolveOutcome, SolveRequest

__all__ = ["ExactStrategy", "BOUND_CAP"]

CLARABEL_OPTIONS = {"chordal_decomposition_merge_method": "none",
                    "iterative_refinement_enable": False}
"""Clarabel options of the exact mode (measured on closed-loop problems: median solve
40 -> 29 ms, 27 instead of 31 iterations, no loss of certified samples; every solution is
certified independently anyway)."""

BOUND_CAP = 1e3
"""Cap of the normalised input bounds: ``|u/s| <= 1e3``, ``X/s^2 <= 1e6`` (a restriction
only, so solutions stay certified; it keeps Clarabel's data well scaled at tiny errors)."""


class ExactStrategy:
    """The exact online QMM step: (17), (18') at every vertex, (19), (20).

    Parameters
    ----------
    vertices : list of tuple of ndarray
        Discrete vertex models ``(Phi_i, Gd_i, G_i)``.
    Q1, R : ndarray
        Weights, shapes (4, 4), (2, 2).
    d : int
        Delay in samples.
    scaling : ndarray, shape (4,)
        Diagonal state scaling ``Dx``.
    norm_floor : float
        Floor of the normalisation ``s``.
    delay_weight : {"subspace", "bounded"}
        Form of W (see ``ControllerSettings.delay_weight``).
    w_max, eps : float
        Regularisation of W and margins (scaled, normalised coordinates).
    solver_tol : float
        Clarabel feasibility and gap tolerances.
    max_iter : int
        Clarabel iteration limit.

    Attributes
    ----------
    Nb : ndarray, shape (4, r)
        Delay-subspace basis in original coordinates (``W`` acts on ``Nb' x``).
    build_time : float
        Wall time of building the cvxpy problem [s].
    """

    name = "exact"
    handles_zero_deviation = False  # a zero deviation is degenerate: the controller's own path

    def __init__(self, vertices: list[tuple], Q1: np.ndarray, R: np.ndarray, d: int,
                 scaling: np.ndarray, norm_floor: float, delay_weight: str, w_max: float,
                 eps: float, solver_tol: float, max_iter: int) -> None:
        t0 = time.perf_counter()
        self.vertices, self.d, self.floor = vertices, d, norm_floor
        self.Dx = Dx = np.asarray(scaling, dtype=float)
        self.Di = 1.0 / Dx
        if delay_weight == "subspace":
            Ns = delay_basis([Dx[:, None] * Gd * self.Di[None, :] for _, Gd, _ in vertices])
            self.Nb, self._full_w = Dx[:, None] * Ns, False
            wm = None
        else:
            Ns = np.eye(4)
            self.Nb, self._full_w = np.eye(4), True
            wm = w_max
        self.Ns = Ns
        self.Q1h, self.Rh = psd_sqrt(Q1), psd_sqrt(R)
        self.sp = ScaledProblem(vertices, Dx, Ns, Q1, R, d, wm, eps)
        self.settings = {**CLARABEL_OPTIONS, "tol_feas": solver_tol, "tol_gap_abs": solver_tol,
                         "tol_gap_rel": solver_tol, "max_iter": int(max_iter)}
        self._compile()
        self.last_tries = 0
        self.build_time = time.perf_counter() - t0

    @classmethod
    def from_settings(cls, s, vertices: list[tuple]) -> "ExactStrategy":
        """Build from a :class:`~scv_qmm.settings.ControllerSettings` and the vertex models."""
        return cls(vertices, s.Q1, s.Rw, s.delay, np.asarray(s.scaling, dtype=float),
                   s.norm_floor, s.delay_weight, s.w_max, s.eps, s.solver_tol, s.max_iter)

    def _compile(self) -> None:
        """Canonicalise the DPP problem once (cvxpy caches the parametrised cone program)."""
        import cvxpy as cp  # lazily: only the exact mode solves online
        for p in self.sp.problem.parameters():
            p.value = np.zeros(p.shape)
        self.sp.p_lo.value, self.sp.p_hi.value = -np.ones(2), np.ones(2)
        self.sp.p_tail.value = np.ones(2)
        self.sp.problem.get_problem_data(cp.CLARABEL)

    def solve(self, req: SolveRequest, prev: Solution | None,
              check: Callable[[Solution], Certificate]) -> tuple[SolveOutcome, Certificate | None]:
        """Solve and certify one sample's problem; never raises for solver trouble.

        Normalisation (exact, for conditioning only): ``s = sqrt(V_prev)``, the previous
        certified solution's Lyapunov-Krasovskii value at the current history (so the
        normalised gamma is about 1), else the scaled error norm. When the returned solution
        fails the certificate, the problem is solved once more with ``s = sqrt(gamma)``.

        Parameters
        ----------
        req : SolveRequest
            The sample's data.
        prev : Solution or None
            Last certified solution (normalisation hint only).
        check : callable
            Certificate of a solution for ``req``.

        Returns
        -------
        tuple
            ``(outcome, certificate)``; the certificate is None when nothing was solved.
        """
        xs = np.concatenate([self.Dx * x for x in req.xs])
        s_norm = max(float(np.linalg.norm(xs)), self.floor)
        s = self._value_scale(req, prev, s_norm)
        out = self._solve_at(req, s)
        tries, iters, dt = 1, out.iterations, out.solver_time
        cert = check(out.solution) if out.kind == "solved" else None
        if cert is not None and not cert.ok and out.solution.gamma > 0:
            s2 = math.sqrt(out.solution.gamma)
            if not 0.5 < s2 / s < 2.0:
                out2 = self._solve_at(req, s2)
                tries, iters, dt = 2, iters + out2.iterations, dt + out2.solver_time
                if out2.kind == "solved":
                    cert2 = check(out2.solution)
                    if cert2.ok or cert2.worst > cert.worst:
                        out, cert = out2, cert2
        self.last_tries = tries
        return SolveOutcome(out.kind, out.solution, out.solver_status, iters, dt), cert

    def _value_scale(self, req: SolveRequest, prev: Solution | None, s_norm: float) -> float:
        """``sqrt`` of the previous LK functional at the current history, clipped."""
        if prev is None or prev.gamma <= 0.0:
            return s_norm
        try:
            x0 = req.xs[0]
            v = float(x0 @ np.linalg.solve(prev.Q, x0))
            for x in req.xs[1:self.d + 1]:
                r = self.Nb.T @ x if not self._full_w else x
                v += float(r @ np.linalg.solve(prev.W, r))
            v *= prev.gamma
        except np.linalg.LinAlgError:
            return s_norm
        if not math.isfinite(v) or v <= 0.0:
            return s_norm
        return float(np.clip(math.sqrt(v), 1e-4 * s_norm, 1e4 * s_norm))

    def _solve_at(self, req: SolveRequest, s: float) -> SolveOutcome:
        """One Clarabel solve of the problem normalised by ``s``."""
        import cvxpy as cp  # lazily: only the exact mode solves online
        sp, Dx, Di, d, cap = self.sp, self.Dx, self.Di, self.d, BOUND_CAP
        xs = [Dx * x / s for x in req.xs]
        Phi, Gd, G = req.current
        for i in range(d):
            sp.p_r[i].value = self.Ns.T @ xs[i]
        sp.p_qx.value = sp.Q1h @ xs[0]
        sp.p_free.value = (Dx[:, None] * Phi * Di[None, :]) @ xs[0] \
            + (Dx[:, None] * Gd * Di[None, :]) @ xs[d]
        sp.p_G.value = Dx[:, None] * G
        sp.p_lo.value = np.maximum(req.u_lo / s, -cap)
        sp.p_hi.value = np.minimum(req.u_hi / s, cap)
        sp.p_tail.value = np.minimum(req.tail / s, cap) ** 2
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():  # inaccurate solutions are judged by the certificate
                warnings.simplefilter("ignore", UserWarning)
                sp.problem.solve(solver=cp.CLARABEL, **self.settings)
        except (cp.SolverError, ArithmeticError, ValueError) as exc:
            return SolveOutcome("failure", None, f"solver error: {exc}", 0,
                                time.perf_counter() - t0)
        dt = time.perf_counter() - t0
        status = str(sp.problem.status)
        stats = sp.problem.solver_stats
        iters = int(stats.num_iters) if stats is not None and stats.num_iters else 0
        if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return SolveOutcome("infeasible", None, status, iters, dt)
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or sp.g.value is None:
            return SolveOutcome("failure", None, status, iters, dt)
        return SolveOutcome("solved", self._unscale(s), status, iters, dt)

    def _unscale(self, s: float) -> Solution:
        """Variables of the scaled, normalised problem back in original coordinates."""
        sp, Di = self.sp, self.Di
        s2 = s * s
        Ws = sp.W.value
        W = s2 * (Di[:, None] * Ws * Di[None, :]) if self._full_w else s2 * Ws
        return Solution(gamma=float(s2 * sp.g.value), u=s * np.asarray(sp.u.value),
                        Q=s2 * (Di[:, None] * sp.Q.value * Di[None, :]), W=W,
                        Y=s2 * (sp.Y.value * Di[None, :]), X=s2 * np.asarray(sp.X.value))
