"""Certificates: every LMI rebuilt from the variables holds; LK decrease; the boundary."""
from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from scv_qmm import ControllerSettings, QMMController, from_settings, Status
from scv_qmm.certificate import Solution, certify, lk_decrease_matrix, normalised_min_eig
from scv_qmm.solver import SolveRequest
from scv_qmm.lmi import lmi17, lmi18, lmi19

TOL = 1e-6


@pytest.fixture(scope="module")
def ctl() -> QMMController:
    # the exact mode: these tests are about the online LMI problem and its solutions
    return from_settings(ControllerSettings(mode="exact"))


def _request(ctl: QMMController, x: np.ndarray, pi=(0.0, 0.0)) -> SolveRequest:
    cur = ctl.polytope.discrete(ctl.polytope.weights(np.asarray(pi, dtype=float)))
    ut, um = ctl.model.u_trim, ctl.u_max
    return SolveRequest([x] * (ctl.d + 1), cur, -um - ut, um - ut, um - np.abs(ut))


def _solve(ctl, req):
    out, cert = ctl.solve(req)
    assert out.kind == "solved", out.solver_status
    return out.solution, cert


SMALL_STATES = [
    np.array([-1e-3, 0.0, 0.0, 0.0]),
    np.array([2e-3, 0.0, 0.0, 0.0]),
    np.array([0.0, 0.02, 0.0, 0.0]),
    np.array([0.0, 0.0, 1e-3, 0.0]),
    np.array([0.0, 0.0, 0.0, 0.01]),
    np.array([-5e-4, 0.01, -2e-4, 0.005]),
]


def test_problem_is_dpp_and_built_once(ctl):
    prob = ctl.solver.sp.problem
    assert prob.is_dcp(dpp=True)
    ctl.reset()
    ctl.step(0.0, (0.0, 0.0, 0.0, 0.0), 0.0)
    ctl.step(0.008, (-1e-3, 0.0, 0.0, 0.0), 0.0)
    assert ctl.solver.sp.problem is prob
    assert all(isinstance(c, (cp.constraints.PSD, cp.constraints.Inequality))
               for c in prob.constraints)


@pytest.mark.parametrize("x", SMALL_STATES, ids=lambda x: np.array2string(x, precision=4))
def test_every_rebuilt_lmi_holds(ctl, x):
    req = _request(ctl, x)
    sol, cert = _solve(ctl, req)
    assert cert.ok, cert.reason
    st = ctl.solver
    # rebuilt here independently of certify(): original coordinates, symmetrised
    mats = [lmi17(sol.gamma, sol.u, sol.Q, sol.W, req.xs, *req.current, st.Q1h, st.Rh, st.Nb),
            lmi19(sol.X, sol.Y, sol.Q)]
    mats += [lmi18(sol.gamma, sol.Q, sol.W, sol.Y, *v, st.Q1h, st.Rh, st.Nb)
             for v in ctl.vertices]
    for M in mats:
        assert normalised_min_eig(M) >= -TOL
    assert np.linalg.eigvalsh(sol.Q)[0] > 0 and np.linalg.eigvalsh(sol.W)[0] > 0
    assert np.all(np.diag(sol.X) <= req.tail**2 * (1 + TOL))
    assert np.all(sol.u >= req.u_lo - 1e-9) and np.all(sol.u <= req.u_hi + 1e-9)


@pytest.mark.parametrize("x", SMALL_STATES[:3], ids=lambda x: np.array2string(x, precision=4))
def test_lyapunov_krasovskii_decrease_with_cost_terms(ctl, x):
    sol, cert = _solve(ctl, _request(ctl, x))
    assert cert.ok
    Q1, R = ctl.settings.Q1, ctl.settings.Rw
    for Phi, Gd, G in ctl.vertices:
        D = lk_decrease_matrix(sol, Phi, Gd, G, Q1, R, ctl.solver.Nb)
        # negative semidefinite (diagonally normalised, i.e. relative per coordinate)
        assert normalised_min_eig(-D) >= -1e-6


def test_normalisation_is_exact(ctl):
    """The same sample solved with different normalisations s gives the same solution, to the
    solver's accuracy: Clarabel's tolerances (1e-8) act on the scaled problem, and the gammas
    differ by up to 1.0e-6 relative with the vertex holds of scipy's expm and 2.7e-6 with those
    of scv_qmm.matrix_exp (the models differing by 4e-14), i.e. the bound is the solver's
    noise, not the normalisation's."""
    req = _request(ctl, np.array([-1e-3, 0.0, 0.0, 0.0]))
    sols = [ctl.solver._solve_at(req, s).solution for s in (0.45, 0.2, 1.0, 3.0)]
    for sol in sols[1:]:
        assert sol.gamma == pytest.approx(sols[0].gamma, rel=1e-5)
        np.testing.assert_allclose(sol.u, sols[0].u, rtol=1e-4)


def test_solution_is_homogeneous_while_bounds_are_inactive(ctl):
    """Solving at x and x/2 gives gamma/4 and u/2 (no input bound active at 10 um)."""
    x = np.array([-1e-5, 0.0, 0.0, 0.0])
    s1, _ = _solve(ctl, _request(ctl, x))
    s2, _ = _solve(ctl, _request(ctl, 0.5 * x))
    assert s2.gamma == pytest.approx(s1.gamma / 4, rel=1e-4)
    np.testing.assert_allclose(s2.u, s1.u / 2, rtol=1e-3)


def test_boundary_both_ways(ctl):
    """Just inside the certified set solves; 1 m depth error is infeasible and falls back."""
    inside = _request(ctl, np.array([-3e-3, 0.0, 0.0, 0.0]))
    sol, cert = _solve(ctl, inside)
    assert cert.ok
    out, cert = ctl.solve(_request(ctl, np.array([-1.0, 0.0, 0.0, 0.0])))
    assert cert is None or not cert.ok
    raw = from_settings(ControllerSettings(reference="raw", mode="exact"))
    r = raw.step(0.0, (0.0, 0.0, 0.0, 0.0), 1.0)
    assert r.status in (Status.FALLBACK_INFEASIBLE, Status.FALLBACK_UNCERTIFIED, Status.NO_GAIN)
    assert r.status != Status.CERTIFIED
    assert np.all(np.isfinite(r.u)) and np.all(np.abs(r.u) <= raw.u_max)
    assert r.gamma == 0.0


def test_certificate_rejects_a_perturbed_solution(ctl):
    req = _request(ctl, np.array([-1e-3, 0.0, 0.0, 0.0]))
    sol, cert = _solve(ctl, req)
    st = ctl.solver
    args = (req.xs, req.current, ctl.vertices, st.Q1h, st.Rh, st.Nb, req.u_lo, req.u_hi,
            req.tail, TOL)
    assert certify(sol, *args).ok
    bad_gamma = Solution(0.5 * sol.gamma, sol.u, sol.Q, sol.W, sol.Y, sol.X)
    assert not certify(bad_gamma, *args).ok
    bad_u = Solution(sol.gamma, req.u_hi + 0.01, sol.Q, sol.W, sol.Y, sol.X)
    assert not certify(bad_u, *args).ok
    nan = Solution(float("nan"), sol.u, sol.Q, sol.W, sol.Y, sol.X)
    assert certify(nan, *args).reason == "non-finite solution"


def test_bounded_w_variant_step_follows_its_solve_outcome():
    """The paper's 4x4 W with ``W <= w_max I`` is numerically fragile (docs/controller.md):
    with Clarabel 0.11 it ends in NumericalError at small errors. The controller's step on the
    same data (raw reference: a real 1 mm error, no zero-deviation shortcut) is certified
    exactly when the solve is, else it is the documented bounded fallback."""
    ctl = from_settings(ControllerSettings(delay_weight="bounded", mode="exact",
                                           reference="raw"))
    out, cert = ctl.solve(_request(ctl, np.array([-1e-3, 0.0, 0.0, 0.0])))
    r = ctl.step(0.0, (-1e-3, 0.0, 0.0, 0.0), 0.0)
    if out.kind == "solved":
        assert cert is not None and cert.ok, cert and cert.reason
        assert out.solution.W.shape == (4, 4)
        assert r.status == Status.CERTIFIED
    else:
        assert out.kind in ("infeasible", "failure") and cert is None
        assert r.status in (Status.FALLBACK_INFEASIBLE, Status.FALLBACK_UNCERTIFIED,
                            Status.NO_GAIN), r
    assert np.all(np.isfinite(r.u)) and np.all(np.abs(r.u) <= ctl.u_max + 1e-12)
