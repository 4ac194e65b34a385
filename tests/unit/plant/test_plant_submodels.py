"""Each sub-model alone: cavity, planing (3 cases, signs), LPV identity, RHS and kernels."""

from __future__ import annotations

import numpy as np
import pytest

from scv_plant import (
    BOTTOM, INSIDE, TOP, VehicleParams, cavity, gamma1, logvinovich, lpv_matrices, planing,
    planing_force, rhs, rk4_step, scheduling,
)
from scv_plant.kernels import LinearChunk, contact_loop
from scv_plant.planing import delayed_angles


# ---------------------------------------------------------------------------- cavity
def test_logvinovich_intermediates(nominal):
    s = logvinovich(nominal.Rn, nominal.sigma, nominal.Cx0, nominal.V, nominal.L)
    assert s.Lc == pytest.approx(0.0191 * (1.92 / 0.03 - 3))
    assert s.a == pytest.approx(1 - 4.5 * 0.03 / 1.03)
    assert s.X == pytest.approx(1 - 1.8 / s.Lc)
    assert s.Rk == pytest.approx(0.0191 * np.sqrt(0.82 * 1.03 / 0.03))
    assert s.dRc < 0.0  # contracting at the transom


@pytest.mark.parametrize("k_Rc", [0.8, 1.2])
def test_k_Rc_scales_radius_and_rate(nominal, k_Rc):
    Rc0, dRc0 = cavity(nominal)
    Rc, dRc = cavity(VehicleParams(k_Rc=k_Rc))
    assert Rc == k_Rc * Rc0 and dRc == k_Rc * dRc0


# ---------------------------------------------------------------------------- planing
def _at(p, delta, theta=0.0, zd=0.0, wd=0.0, thd=0.0):
    """Planing at a state whose offset Delta = z + L theta - zd equals ``delta``."""
    z = delta - p.L * theta + zd
    return planing((z, 0.0, theta, 0.0), (zd, wd, thd), p)


def test_inside_cavity_no_force(nominal):
    gap = nominal.constants.gap
    for d in (0.0, 0.99 * gap, -0.99 * gap, gap, -gap):
        pl = _at(nominal, d, theta=0.01, wd=3.0)
        assert (pl.F_p, pl.contact, pl.h_imm, pl.alpha) == (0.0, INSIDE, 0.0, 0.0)
        assert pl.Delta == pytest.approx(d, abs=1e-15)


def test_bottom_contact_formulas_and_sign(nominal):
    k = nominal.constants
    d, th, thd, wd = k.gap + 0.01, 0.004, 0.001, 2.0
    pl = _at(nominal, d, theta=th, zd=0.3, wd=wd, thd=thd)
    assert pl.contact == BOTTOM
    assert pl.h_imm == pytest.approx(0.01 / nominal.R)
    alpha = th - thd + (wd - k.dRc) / nominal.V
    assert pl.alpha == pytest.approx(alpha)
    assert pl.F_p == pytest.approx(-k.K * gamma1(pl.h_imm, k.R_rel) * alpha)
    # transom below the cavity, moving down into the wall: the force pushes it up (F_p < 0)
    assert pl.alpha > 0 and pl.F_p < 0


def test_top_contact_formulas_and_sign(nominal):
    k = nominal.constants
    d, wd = -(k.gap + 0.02), -2.0
    pl = _at(nominal, d, wd=wd)
    assert pl.contact == TOP
    assert pl.h_imm == pytest.approx(0.02 / nominal.R)
    assert pl.alpha == pytest.approx((wd + k.dRc) / nominal.V)
    # transom above the cavity, moving up into the wall: the force pushes it down (F_p > 0)
    assert pl.alpha < 0 and pl.F_p > 0


def test_force_continuous_at_contact_onset(nominal):
    gap = nominal.constants.gap
    for sign in (1, -1):
        pl = _at(nominal, sign * (gap + 1e-12), wd=sign * 2.0)
        assert abs(pl.F_p) < 1e-6 and pl.contact == sign


def test_gamma1_shape(nominal):
    Rp = nominal.constants.R_rel
    assert gamma1(0.0, Rp) == 0.0
    assert gamma1(1e6, Rp) == pytest.approx(0.5, abs=1e-5)


# ---------------------------------------------------------------------------- LPV
def _random_contact_states(p, rng, n=200):
    gap = p.constants.gap
    out = []
    while len(out) < n:
        x = rng.normal(0, [0.05, 2.0, 0.02, 0.5])
        xd = rng.normal(0, [0.05, 2.0, 0.02])
        if abs(x[0] + p.L * x[2] - xd[0]) > gap:
            out.append((x, xd))
    return out


@pytest.mark.parametrize("k_Rc", [1.0, 0.8, 1.2])
def test_lpv_identity_of_planing_force(k_Rc):
    p = VehicleParams(k_Rc=k_Rc)
    rng = np.random.default_rng(1)
    for x, xd in _random_contact_states(p, rng):
        pl = planing(x, xd, p)
        pi1, pi3 = scheduling(x, xd, p)
        assert pi1 >= 0.0 and pi3 >= 0.0
        lpv = -pi1 * (x[2] - xd[2] + xd[1] / p.V) - pi3 * (x[0] + p.L * x[2] - xd[0])
        assert lpv == pytest.approx(pl.F_p, rel=1e-11, abs=1e-11)


@pytest.mark.parametrize("k_Rc", [1.0, 0.8])
def test_one_planing_force_for_outputs_scheduling_and_stages(k_Rc):
    """planing(), scheduling() and the RK4 kernels evaluate the one function, bit for bit."""
    p = VehicleParams(k_Rc=k_Rc)
    k, rng = p.constants, np.random.default_rng(3)
    force = planing_force(k)
    for x, xd in _random_contact_states(p, rng, 50):
        pl = planing(x, xd, p)
        a_bottom, a_top = delayed_angles(xd[1], xd[2], k)
        assert (pl.F_p, pl.contact) == force(pl.Delta, x[2], a_bottom, a_top)
        pi1, _ = scheduling(x, xd, p)
        assert pi1 == -force(pl.Delta, 1.0, 0.0, 0.0)[0]
        assert pl.F_p == -pi1 * pl.alpha       # F_p is linear in the planing angle, exactly
        # the spec's form in h' (gamma1) agrees to rounding
        assert pl.F_p == pytest.approx(-k.K * gamma1(pl.h_imm, k.R_rel) * pl.alpha, rel=1e-12)
    # the kernel: its first knot derivative carries the same force
    x, xd = next(iter(_random_contact_states(p, rng, 1)))
    delayed = np.array([xd] * 3)
    _, D = contact_loop(k, x, 1e-4, 0.0, 0.0, delayed)
    f = planing(x, xd, p).F_p
    a11, a12, _, _ = k.a
    assert D[0][1] == a11 * x[1] + a12 * x[3] + 0.0 + k.e1 * f


def test_lpv_matrices_reproduce_rhs_in_contact(nominal):
    rng = np.random.default_rng(2)
    g_term = np.array([0.0, nominal.g, 0.0, 0.0])
    for x, xd in _random_contact_states(nominal, rng, 50):
        u = rng.normal(0, 0.05, 2)
        A, Ad, B = lpv_matrices(nominal, *scheduling(x, xd, nominal))
        lhs = A @ x + Ad @ np.append(xd, 0.0) + B @ u + g_term
        np.testing.assert_allclose(lhs, rhs(0.0, x, xd, u, nominal), rtol=1e-10, atol=1e-9)


def test_scheduling_zero_inside(nominal):
    assert scheduling((0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 0.0), nominal) == (0.0, 0.0)


def test_lpv_matrix_structure(nominal):
    A, Ad, B = lpv_matrices(nominal, 500.0, 700.0)
    k = nominal.constants
    np.testing.assert_array_equal(Ad[[0, 2]], 0.0)
    np.testing.assert_array_equal(B[[0, 2]], 0.0)
    np.testing.assert_allclose(B[[1, 3]], k.MiB)
    np.testing.assert_allclose(Ad[1], k.e[0] * np.array([700.0, -500.0 / 75.0, 500.0, 0.0]))
    np.testing.assert_allclose(A[3, 2], -k.e[1] * (500.0 + 1.8 * 700.0))


# ---------------------------------------------------------------------------- RHS/kernels
def test_rhs_gravity_only(nominal):
    d = rhs(0.0, np.zeros(4), np.zeros(3), np.zeros(2), nominal)
    np.testing.assert_allclose(d, [0.0, nominal.g, 0.0, 0.0], atol=1e-12)


def test_rhs_kinematics(nominal):
    d = rhs(0.0, [0.0, 1.0, 0.01, 0.3], [0.0, 1.0, 0.01], [0.0, 0.0], nominal)
    assert d[0] == pytest.approx(1.0 - 75.0 * 0.01) and d[2] == 0.3


def _rk4_reference(p, x, dt, cw_u, delayed_fn, m):
    f = lambda t, xs: rhs(t, xs, delayed_fn(t), cw_u, p)  # noqa: E731
    X = []
    for i in range(m):
        x = rk4_step(f, i * dt, x, dt)
        X.append(x)
    return np.array(X)


def test_contact_loop_equals_numpy_rk4(nominal):
    """The inlined float kernel is the RK4 of :func:`rhs` (delayed values given at stages)."""
    p, dt, m = nominal, 0.0005, 8
    k = p.constants
    u = np.array([0.1, 0.05])
    cw, cq = (k.MiB @ u + k.MiF).tolist()
    # delayed history: a smooth function of time, sampled at the stage times j dt/2
    fn = lambda t: np.array([0.02 + 0.3 * t, -1.0 + 40 * t, 0.002 - 0.5 * t])  # noqa: E731
    delayed = np.array([fn(0.5 * j * dt) for j in range(2 * m + 1)])
    x0 = np.array([0.06, 2.5, 0.003, 0.2])  # starts in bottom contact
    assert planing(x0, fn(0.0), p).contact == BOTTOM
    X, D = contact_loop(k, x0.tolist(), dt, cw, cq, delayed)
    ref = _rk4_reference(p, x0, dt, u, fn, m)
    np.testing.assert_allclose(np.array(X), ref, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(D[0], rhs(0, x0, fn(0.0), u, p)[:3], rtol=1e-13)


def test_linear_chunk_equals_numpy_rk4_without_contact(nominal):
    p, dt, m = nominal, 0.0005, 16
    k = p.constants
    u = np.array([0.1, 0.03])
    v = np.array([0.01, 0.1, 0.001, 0.02, *(k.MiB @ u + k.MiF)])
    lc = LinearChunk(k, m, dt, p.tau)
    X, D, S = lc.split(lc.run(v))
    fn = lambda t: np.array([v[0], v[1], v[2]])  # noqa: E731  (no contact: unused by F_p)
    ref = _rk4_reference(p, v[:4], dt, u, fn, m)
    np.testing.assert_allclose(X, ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(D[1:], [rhs(0, r, fn(0), u, p)[:3] for r in ref], rtol=1e-12,
                               atol=1e-13)
    np.testing.assert_allclose(S[-1], ref[-1, 0] + p.L * ref[-1, 2], rtol=1e-12)


def test_a_cavity_scale_whose_cavity_overflows_is_a_named_problem():
    from scv_plant import VehicleParams
    probs = VehicleParams(k_Rc=1e308).problems()
    assert len(probs) == 1 and probs[0].startswith("k_Rc = 1e+308") and "not a finite" in probs[0]
    assert VehicleParams(k_Rc=1.2).problems() == []
