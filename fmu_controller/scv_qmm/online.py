"""The online-solve part of the pipeline: a :class:`~scv_qmm.solver.Solver` with its certificate.

:class:`OnlineSolve` wraps either solver (exact or real-time) with what every online solve
needs around it, written once:

* the certificate of a candidate (:func:`~scv_qmm.certificate.certify` against (17), (18') at
  every vertex, (19), (20) of the sample);
* the zero-deviation path (an error below ``norm_floor`` is degenerate for the scaled exact
  problem: a re-used solution scaled into this sample, re-certified);
* the probe at rest with a 1 mm depth error that gives the initial fallback gain.

The pipeline (:class:`~scv_qmm.controller.QMMController`) passes the last certified solution
in (``prev``); this part keeps no sample state of its own.
"""
from __future__ import annotations

import numpy as np

from .certificate import Certificate, Solution, certify
from .lmi import lmi17_value
from .reference import RefPoint
from .solver import SolveOutcome, SolveRequest, Solver

__all__ = ["OnlineSolve"]

PROBE_ERROR = 1e-3
"""Depth error of the initial-gain probe [m]."""


class OnlineSolve:
    """Solve and certify one sample's QMM problem with ``solver``.

    Parameters
    ----------
    solver : Solver
        The exact or real-time solver part.
    vertices : list of tuple of ndarray
        Discrete vertex models ``(Phi_i, Gd_i, G_i)``.
    d : int
        Delay in samples.
    cert_tol, norm_floor : float
        Certificate tolerance and the zero-deviation threshold (``ControllerSettings``).
    rest : RefPoint
        The trim point (depth 0) whose bounds the probes use.
    u_max : ndarray, shape (2,)
        Absolute deflection bounds [rad].
    """

    def __init__(self, solver: Solver, vertices: list[tuple], d: int, cert_tol: float,
                 norm_floor: float, rest: RefPoint, u_max: np.ndarray) -> None:
        self.solver, self.vertices, self.d = solver, vertices, d
        self._rest, self._u_max = rest, u_max
        self.cert_tol, self.norm_floor = cert_tol, norm_floor
        self._Dx_hist = np.tile(solver.Dx, d + 1)

    def check(self, sol: Solution, req: SolveRequest) -> Certificate:
        """The certificate of ``sol`` for the sample of ``req``."""
        st = self.solver
        return certify(sol, req.xs, req.current, self.vertices, st.Q1h, st.Rh, st.Nb,
                       req.u_lo, req.u_hi, req.tail, self.cert_tol)

    def solve(self, req: SolveRequest, prev: Solution | None
              ) -> tuple[SolveOutcome, Certificate | None]:
        """Outcome and certificate (None: nothing to certify) of one sample."""
        st = self.solver

        def check(sol: Solution) -> Certificate:
            return self.check(sol, req)

        if not st.handles_zero_deviation and \
                float(np.linalg.norm(np.concatenate(req.xs) * self._Dx_hist)) <= self.norm_floor:
            return self._solve_zero(req, prev, check)
        return st.solve(req, prev, check)

    def probe(self, current: tuple) -> tuple[SolveOutcome, Certificate | None]:
        """Solve (17)-(20) at rest (trim bounds) with a 1 mm depth error, for a gain."""
        rest, u_max = self._rest, self._u_max
        xs = [np.array([-PROBE_ERROR, 0.0, 0.0, 0.0])] * (self.d + 1)
        req = SolveRequest(xs, current, -u_max - rest.u_ff, u_max - rest.u_ff, rest.tail)
        return self.solve(req, None)

    def _solve_zero(self, req: SolveRequest, prev: Solution | None, check):
        """Deviation below ``norm_floor``: ``u(k|k) = 0`` with a re-used (Q, W, Y, X).

        (18') and (19) do not depend on the state and are homogeneous, so the last
        certified solution (or a probe solved at a 1 mm depth error) scaled by ``c`` with
        ``rho <= c <= min_j tail_j^2 / X_jj`` (``rho`` = the (17) quadratic form at ``u = 0``)
        satisfies (17)-(20) for this sample; it is re-certified like any solution. When no
        such ``c`` exists the problem is solved normally.
        """
        cand, iters, st = prev, 0, self.solver
        if cand is None:
            out, cert = self.probe(req.current)
            if cert is None or not cert.ok:
                return st.solve(req, None, check)
            cand, iters = out.solution, out.iterations
        rho = lmi17_value(cand.gamma, np.zeros(2), cand.Q, cand.W, req.xs, req.current, st.Q1h,
                          st.Rh, st.Nb)
        c_max = 1.0 / max(float(np.max(np.diag(cand.X) / np.maximum(req.tail**2, 1e-300))),
                          1e-300)
        c = min(max(2.0 * rho, 1e-6), c_max)
        sol = Solution(c * cand.gamma, np.zeros(2), c * cand.Q, c * cand.W, c * cand.Y,
                       c * cand.X)
        cert = check(sol)
        if not cert.ok or c <= rho:
            return st.solve(req, prev, check)
        return SolveOutcome("solved", sol, "below norm_floor: u(k|k) = 0", iters, 0.0), cert
