"""Each LMI's block layout is written once (scv_qmm.lmi): the cvxpy problem, the numpy
certificate and the real-time shapes assemble the same matrices (issue 11).

The cvxpy expressions of :class:`~scv_qmm.lmi.ScaledProblem` are evaluated with fixed values
(``.value``) in its scaled, normalised coordinates and mapped back by the congruence of the
scaling (exact for a diagonal ``Q1``); the real-time form is the strategy's normalised (17) of
a scaled shape and its closed-form ``phi_S(u)``.
"""
from __future__ import annotations

import numpy as np
import pytest

from scv_qmm import ControllerSettings, QMMController, from_settings
from scv_qmm.lmi import (ScaledProblem, arrow, delay_basis, lmi17, lmi17_parts, lmi17_value,
                         lmi18, lmi19, psd_sqrt)
from scv_qmm.solver import SolveRequest

REL = 1e-12


def _close(A, B) -> None:
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    assert A.shape == B.shape
    assert np.abs(A - B).max() <= REL * max(1.0, np.abs(B).max()), np.abs(A - B).max()


def _spd(rng, n, scale):
    M = rng.normal(size=(n, n))
    return scale * (M @ M.T + n * np.eye(n))


@pytest.fixture(scope="module")
def rt() -> QMMController:
    return from_settings(ControllerSettings(mode="realtime"))


def _case(rt, rng):
    """Random variables, history and scheduling point (original coordinates)."""
    Dx = np.asarray(rt.settings.scaling, dtype=float)
    d = rt.d
    xs = [rng.normal(size=4) / Dx * 10 ** rng.uniform(-4, 0) for _ in range(d + 1)]
    V = rt.polytope.vertices
    cur = rt.polytope.discrete(rt.polytope.weights(rt.polytope.clip(
        rng.dirichlet(np.ones(len(V))) @ V)))
    Di = 1.0 / Dx
    Q = Di[:, None] * _spd(rng, 4, 1.0) * Di[None, :]
    return xs, cur, Q


def test_cvxpy_and_numpy_forms_of_17_18_19_agree(rt):
    """``ScaledProblem``'s (17), (18') per vertex and (19) with fixed values are the
    congruence of ``lmi17``/``lmi18``/``lmi19`` with the same variables (random data)."""
    rng = np.random.default_rng(1111)
    Dx = np.asarray(rt.settings.scaling, dtype=float)
    Di = 1.0 / Dx
    Ns = delay_basis([Dx[:, None] * Gd * Di[None, :] for _, Gd, _ in rt.vertices])
    Nb = Dx[:, None] * Ns
    r, d = Ns.shape[1], rt.d
    for trial in range(6):
        Q1 = np.diag(rng.uniform(0.2, 3.0, 4))                 # diagonal: exact congruence
        R = _spd(rng, 2, 0.5)
        sp = ScaledProblem(rt.vertices, Dx, Ns, Q1, R, d, None, 0.0)
        Q1h, Rh = psd_sqrt(Q1), psd_sqrt(R)
        xs, cur, Q = _case(rt, rng)
        Phi, Gd, G = cur
        gamma, s = 10 ** rng.uniform(-3, 1), 10 ** rng.uniform(-1, 1)
        u, W = rng.normal(size=2) * 0.01, _spd(rng, r, 1.0)
        Y, X = rng.normal(size=(2, 4)) * Di[None, :], _spd(rng, 2, 0.1)
        s2 = s * s
        sp.g.value, sp.u.value = gamma / s2, u / s
        sp.Q.value, sp.W.value = Dx[:, None] * Q * Dx[None, :] / s2, W / s2
        sp.Y.value, sp.X.value = Y * Dx[None, :] / s2, X / s2
        xsc = [Dx * x / s for x in xs]                         # as ExactStrategy._solve_at
        for i in range(d):
            sp.p_r[i].value = Ns.T @ xsc[i]
        sp.p_qx.value = sp.Q1h @ xsc[0]
        sp.p_free.value = (Dx[:, None] * Phi * Di[None, :]) @ xsc[0] \
            + (Dx[:, None] * Gd * Di[None, :]) @ xsc[d]
        sp.p_G.value = Dx[:, None] * G
        T17 = np.concatenate([[1.0], np.ones(6), Dx, np.ones(r * d)]) / np.r_[1.0, [s] * (10 + r * d)]
        M17 = lmi17(gamma, u, Q, W, xs, Phi, Gd, G, Q1h, Rh, Nb)
        _close(sp.M17.value, T17[:, None] * M17 * T17[None, :])
        T18 = np.concatenate([Dx, np.ones(r), Dx, np.ones(r), np.ones(6)]) / s
        for (Phi_i, Gd_i, G_i), M18s in zip(rt.vertices, sp.M18):
            M18 = lmi18(gamma, Q, W, Y, Phi_i, Gd_i, G_i, Q1h, Rh, Nb)
            _close(M18s.value, T18[:, None] * M18 * T18[None, :])
        T19 = np.concatenate([np.ones(2), Dx]) / s
        _close(sp.M19.value, T19[:, None] * lmi19(X, Y, Q) * T19[None, :])


def test_realtime_shape_form_of_17_agrees_with_the_certificate_form(rt):
    """The strategy's normalised (17) of a scaled shape, un-normalised, is ``lmi17`` of the
    same variables; its closed-form ``phi_S(u)`` is ``lmi17_value`` (the Schur complement of
    the same layout), which is ``b' D^-1 b`` of ``lmi17``'s border and diagonal."""
    st = rt.solver
    rng = np.random.default_rng(2222)
    ut, um = rt.model.u_trim, rt.u_max
    checked = 0
    for trial in range(40):
        xs, cur, _ = _case(rt, rng)
        req = SolveRequest(xs, cur, -um - ut, um - ut, um - np.abs(ut))
        vals, U, _ = st.shape_values(req, full=True)
        k = int(rng.integers(st.n_shapes))
        c, u = 10 ** rng.uniform(-6, 2), U[k]
        M = lmi17(c, u, c * st._Q0[k], c * st._W0[k], xs, *cur, st.Q1h, st.Rh, st.Nb)
        Mn = st.lmi17_normalised(k, c, u, req)
        sq = np.sqrt(np.diag(M))
        _close(sq[:, None] * Mn * sq[None, :], M)
        rho = lmi17_value(1.0, u, st._Q0[k], st._W0[k], xs, cur, st.Q1h, st.Rh, st.Nb)
        if np.isfinite(vals[k]):
            assert vals[k] == pytest.approx(rho, rel=REL)
            checked += 1
        b, D = M[1:, 0], M[1:, 1:]
        assert float(b @ np.linalg.solve(D, b)) == pytest.approx(rho / c, rel=1e-10)
    assert checked >= 10


def test_lmi17_value_at_zero_move_is_the_zero_deviation_formula(rt):
    """``lmi17_value(gamma, 0, ...)`` is bit for bit the controller's zero-deviation
    ``rho = x'Q1h Q1h x / gamma + m'Q^-1 m + sum r'W^-1 r`` (m = Phi x(k) + Gd x(k-d))."""
    st = rt.solver
    rng = np.random.default_rng(3333)
    for _ in range(20):
        xs, cur, Q = _case(rt, rng)
        W, gamma = _spd(rng, st.Nb.shape[1], 1.0), 10 ** rng.uniform(-3, 2)
        Phi, Gd, _ = cur
        m = Phi @ xs[0] + Gd @ xs[rt.d]
        rho = float(xs[0] @ (st.Q1h @ st.Q1h) @ xs[0]) / gamma + float(m @ np.linalg.solve(Q, m))
        for x in xs[:rt.d]:
            r = st.Nb.T @ x
            rho += float(r @ np.linalg.solve(W, r))
        assert lmi17_value(gamma, np.zeros(2), Q, W, xs, cur, st.Q1h, st.Rh, st.Nb) == rho


def test_arrow_layout_is_the_one_of_17():
    """``arrow`` with (17)'s parts: first row/column the border, block diagonal otherwise."""
    b = [np.arange(4.0), np.arange(2.0), np.ones(4), np.ones(2)]
    border, diag = lmi17_parts(2.0, 3.0 * np.eye(4), 5.0 * np.eye(2), *b[:3], [b[3]])
    M = arrow(border, diag, np.block, lambda v: v.reshape(-1, 1))
    assert M.shape == (13, 13) and M[0, 0] == 1.0
    np.testing.assert_array_equal(M[0, 1:], np.concatenate(b))
    np.testing.assert_array_equal(M[1:, 1:], np.diag([2.0] * 6 + [3.0] * 4 + [5.0] * 2))
