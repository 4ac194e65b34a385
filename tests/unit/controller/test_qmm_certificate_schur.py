"""The real-time certificate of (17) by its Schur complement accepts and rejects exactly what
the eigenvalue test (``lambda_min`` of the normalised (17) ``>= -tol``) does (issue 15).

The reference below is the eigenvalue form the strategy used before (kept here only as the
reference): on random problem data with candidates on both sides of the boundary, and on
every sample of the paper's 1 m step with the default controller (the applied candidate at
every sample, every shape at every 25th). The batched contraction test of the augmented
sets is checked against its per-vertex form on the same loop.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from qmm_harness import TS, make_plant
from scv_qmm import ControllerSettings, QMMController, Status, from_settings
from scv_qmm.certificate import TOL_U
from scv_qmm.factory import make_controller
from scv_qmm.solver import SolveRequest


def reference_certificate(st, k: int, c: float, u: np.ndarray, req: SolveRequest) -> tuple:
    """The eigenvalue form: ``(ok, reason)`` (the strategy's test before the Schur form)."""
    if not (math.isfinite(c) and c > 0.0 and np.all(np.isfinite(u))):
        return False, "non-finite solution"
    xs, d = req.xs, st.d
    Phi, Gd, G = req.current
    blocks = [np.eye(4), np.eye(2), st._Q0[k]] + [st._W0[k]] * d
    dg = np.concatenate([np.diag(b) for b in blocks])
    s = 1.0 / np.sqrt(dg)
    n = dg.size + 1
    M = np.zeros((n, n))
    M[0, 0] = 1.0
    j = 1
    for b in blocks:
        nb = b.shape[0]
        M[j:j + nb, j:j + nb] = s[j - 1:j - 1 + nb, None] * b * s[None, j - 1:j - 1 + nb]
        j += nb
    m = Phi @ xs[0] + Gd @ xs[d] + G @ u
    col = np.concatenate([st.Q1h @ xs[0], st.Rh @ u, m,
                          (st.Nb.T @ np.column_stack(xs[:d])).T.ravel()])
    cn = col / (math.sqrt(c) * np.sqrt(dg))
    M[0, 1:] = cn
    M[1:, 0] = cn
    e17 = float(np.linalg.eigvalsh(M)[0])
    if not math.isfinite(e17) or e17 < -st.tol:
        return False, "LMI 17"
    if np.any(c * st._X0d[k] > req.tail**2 * (1.0 + st.tol) + 1e-300):
        return False, "(19)"
    if np.any(u < req.u_lo - TOL_U) or np.any(u > req.u_hi + TOL_U):
        return False, "(20)"
    return True, ""


def _same(st, k, c, u, req) -> tuple[bool, bool]:
    ok_ref, why = reference_certificate(st, k, c, u, req)
    cert = st.certificate(st.solution(k, c, u), req)
    assert cert.ok == ok_ref, (k, c, u, why, cert.reason)
    if not ok_ref:
        assert cert.reason.startswith(why) or why in cert.reason, (why, cert.reason)
    return ok_ref, cert.ok


def _random_request(ctl: QMMController, rng) -> SolveRequest:
    Dx = np.asarray(ctl.settings.scaling, dtype=float)
    size = 10 ** rng.uniform(-4.0, 1.0)
    xs = [rng.normal(size=4) / Dx * size for _ in range(ctl.d + 1)]
    if rng.random() < 0.5:
        xs = [xs[0] + 0.1 * i * x for i, x in enumerate(xs)]
    V = ctl.polytope.vertices
    cur = ctl.polytope.discrete(ctl.polytope.weights(ctl.polytope.clip(
        rng.dirichlet(np.ones(len(V))) @ V)))
    u_ff = ctl.model.u_trim + rng.uniform(-1, 1, 2) * np.deg2rad([6.0, 2.0])
    um = ctl.u_max
    return SolveRequest(xs, cur, -um - u_ff, um - u_ff, np.maximum(um - np.abs(u_ff), 0.0))


@pytest.mark.parametrize("polytope", ["box", "hull"])
def test_schur_certificate_matches_the_eigenvalue_test_on_random_cases(polytope):
    ctl = from_settings(ControllerSettings(mode="realtime", polytope=polytope))
    st = ctl.solver
    rng = np.random.default_rng(20261218)
    accepted = rejected = 0
    for _ in range(60):
        req = _random_request(ctl, rng)
        with np.errstate(all="ignore"):
            vals, U, _ = st.shape_values(req, full=True)
        for k in range(st.n_shapes):
            v = vals[k]
            base = v if np.isfinite(v) else 10 ** rng.uniform(-8, 2)
            for _ in range(2):
                c = base * (1.0 + rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(-4, 0))
                u = U[k] if rng.random() < 0.5 else U[k] + rng.normal(size=2) * 1e-3
                ok, _ = _same(st, k, c, u, req)
                accepted, rejected = accepted + ok, rejected + (not ok)
    assert accepted >= 200 and rejected >= 200, (accepted, rejected)


@pytest.mark.slow
def test_schur_certificate_matches_on_every_sample_of_the_paper_step():
    """Default controller (realtime_augmented, latency auto), paper 1 m step, 1250 samples.

    Every certificate decision is seen: the Python certificate's (the general path) and every
    accepted candidate (``_outcome``, also the compiled first candidate of ``scv_rt_first``,
    which decides without the Python certificate); likewise every contraction decision of
    ``select_contracts`` (compiled ``scv_sets_refine``) against the per-vertex reference."""
    ctl = make_controller(ControllerSettings())
    law0 = ctl.law0
    st, sets = law0.solver, law0.backup.sets
    seen, contracts, reqs = [], [], []
    certificate, contracts_fast = st.certificate, sets.select_contracts
    solve, outcome = st.solve, st._outcome

    def spy(sol, req):
        cert = certificate(sol, req)
        seen.append((sol.shape, sol.gamma, sol.u.copy(), req, cert.ok))
        return cert

    def spy_solve(req, prev, check):
        reqs.append(req)
        return solve(req, prev, check)

    def spy_outcome(k, sol, cert, tries, t0):
        seen.append((sol.shape, sol.gamma, sol.u.copy(), reqs[-1], cert.ok))
        return outcome(k, sol, cert, tries, t0)

    def spy_contracts(xi, a, du):
        sel, ok = contracts_fast(xi, a, du)
        if sel.certified:
            level = sel.level
            rho = sets.rho[min(int(np.floor(level)), sets.N - 1)]
            ref = all(sets.member_value(A @ xi + B @ du, level, a) <= rho * rho
                      for A, B in sets._models)
            contracts.append(ok == ref)
        return sel, ok

    st.certificate, sets.select_contracts = spy, spy_contracts
    st.solve, st._outcome = spy_solve, spy_outcome
    plant = make_plant()
    n_ok = 0
    for k in range(1250):
        r = ctl.step(k * TS, plant.x.copy(), 1.0)
        n_ok += r.status == Status.CERTIFIED
        plant.step(r.u, TS)
        if k % 25 == 0 and seen:                 # every shape at this sample, both sides
            req = seen[-1][3]
            with np.errstate(all="ignore"):
                vals, U, _ = st.shape_values(req, full=True)
            for j in np.nonzero(np.isfinite(vals))[0]:
                for f in (1.0 + 1e-8, 1.0 - 1e-3, 1.0 + 1e-3):
                    _same(st, int(j), float(vals[j]) * f, U[j], req)
    del st.certificate, sets.select_contracts, st.solve, st._outcome
    assert n_ok >= 1249 and len(seen) >= 1249
    for k, c, u, req, ok in seen:
        assert reference_certificate(st, k, c, u, req)[0] == ok
    assert contracts and all(contracts)
