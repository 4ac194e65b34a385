"""Design model of the controller: reference numbers, LPV structure, trim, polytope, ZOH."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from scv_qmm.model import DesignModel, scheduling_parameters
from scv_qmm.polytope import BOX_VERTICES, HULL_VERTICES, Polytope, zoh_delay

TS = 0.008


@pytest.fixture(scope="module")
def model() -> DesignModel:
    return DesignModel()


def test_reference_numbers(model):
    assert model.C == pytest.approx(0.0596981, rel=1e-6)
    assert model.cav.Rc == pytest.approx(0.090175, rel=1e-5)
    assert model.cav.dRc == pytest.approx(-3.2965, rel=1e-4)
    np.testing.assert_allclose(model.M, [[0.77778, 0.85], [0.85, 1.06447]], rtol=1e-5)
    np.testing.assert_allclose(model.a, [[-9.8119, 79.943], [6.7834, -5.8397]], rtol=1e-4)
    np.testing.assert_allclose(model.b, [[205.95, -941.84], [-243.32, 752.08]], rtol=1e-4)
    np.testing.assert_allclose(model.e, [-4.41578, 5.21705], rtol=1e-5)
    np.testing.assert_allclose(np.rad2deg(model.u_trim), [5.691, 1.841], atol=1e-3)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(model.A(0, 0)).real),
                               [-31.197, 0.0, 0.0, 15.546], atol=1e-3)


def test_trim_residual_is_zero(model):
    np.testing.assert_allclose(model.B2 @ model.u_trim + model.F_grav, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.solve(model.M, model.F_grav), [model.g, 0.0],
                               atol=1e-12)


@pytest.mark.parametrize("pi", [(0.0, 0.0), (865.625, 0.0), (0.0, 1416.35), (400.0, 700.0),
                                (865.625, 1416.35)])
def test_z_column_of_A_plus_Ad_is_zero(model, pi):
    S = model.A(*pi) + model.A_d(*pi)
    np.testing.assert_allclose(S[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(model.A_d(*pi)[:, 3], 0.0, atol=0)  # q column of A_d


def test_discrete_vertices_keep_depth_offset_equilibrium(model):
    ez = np.array([1.0, 0.0, 0.0, 0.0])
    for kind in ("box", "hull"):
        for v in Polytope(kind, model, TS).models:
            np.testing.assert_allclose((v.Phi + v.Gd) @ ez, ez, atol=1e-12)
            np.testing.assert_allclose(v.Gd[:, 3], 0.0, atol=1e-14)


def test_lpv_form_reproduces_planing_force(model):
    """F_p of the LPV form equals the direct formula of vehicle-model.md (bottom and top)."""
    V, L, R, m = model.V, model.L, model.R, model.m
    Rc, dRc = model.cav.Rc, model.cav.dRc
    for x, xd in [(np.array([0.05, 0.3, 0.01, 0.1]), np.array([0.0, 0.1, 0.0, 0.0])),
                  (np.array([-0.06, -0.3, -0.01, 0.0]), np.array([0.0, -0.2, 0.002, 0.0]))]:
        delta = x[0] + L * x[2] - xd[0]
        gap = Rc - R
        h = (abs(delta) - gap) / R
        assert h > 0
        sgn = 1.0 if delta > 0 else -1.0
        alpha = x[2] - xd[2] + (xd[1] - sgn * dRc) / V
        Rp = gap / R
        Fp = -(V**2 / (m * L)) * (1 + h) / (1 + 2 * h) * (1 - (Rp / (h + Rp)) ** 2) * alpha
        p1, p3 = model.pi_from_states(x, xd)
        assert p1 > 0 and p3 > 0
        assert model.planing_force(p1, p3, x, xd) == pytest.approx(Fp, rel=1e-12)
        # the same force through the LPV matrices (w row, divided by e1)
        dw = (model.A(p1, p3) - model.A(0, 0)) @ x + model.A_d(p1, p3) @ xd
        assert dw[1] / model.e[0] == pytest.approx(Fp, rel=1e-10)
    assert scheduling_parameters(0.01, V, L, R, m, model.cav) == (0.0, 0.0)


def test_pi1_maximum_matches_paper_box(model):
    deltas = np.linspace(model.cav.Rc - model.R + 1e-6, 0.5, 20001)
    p1 = [scheduling_parameters(dl, model.V, model.L, model.R, model.m, model.cav)[0]
          for dl in deltas]
    assert max(p1) == pytest.approx(864.92, rel=2e-4)
    assert max(p1) <= BOX_VERTICES[:, 0].max()


@pytest.mark.parametrize("kind", ["box", "hull"])
def test_vertex_weights_sum_to_one_and_reproduce_pi(model, kind):
    P = Polytope(kind, model, TS)
    rng = np.random.default_rng(0)
    lo, hi = P.vertices.min(axis=0), P.vertices.max(axis=0)
    for _ in range(200):
        pi = P.clip(lo + rng.random(2) * (hi - lo) * 1.2 - 0.1 * (hi - lo))
        eta = P.weights(pi)
        assert eta.min() >= -1e-12
        assert eta.sum() == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(eta @ P.vertices, pi, atol=1e-8)
    for i, v in enumerate(P.vertices):
        np.testing.assert_allclose(P.weights(v), np.eye(len(P.vertices))[i], atol=1e-12)


def test_box_weights_are_the_bilinear_eq12(model):
    P = Polytope("box", model, TS)
    p1, p3 = 300.0, 1000.0
    a, b = p1 / 865.625, p3 / 1416.35
    np.testing.assert_allclose(P.weights([p1, p3]),
                               [(1 - a) * (1 - b), a * (1 - b), (1 - a) * b, a * b])
    np.testing.assert_allclose(P.clip([953.6, -5.0]), [865.625, 0.0])


def test_hull_clip_projects_outside_points(model):
    P = Polytope("hull", model, TS)
    inside = np.array([600.0, 300.0])
    np.testing.assert_allclose(P.clip(inside), inside)
    c = P.clip([2000.0, 2000.0])
    assert P.weights(c).min() >= -1e-12
    assert np.linalg.norm(c - [2000.0, 2000.0]) > 1000.0
    np.testing.assert_allclose(HULL_VERTICES[2], P.clip(HULL_VERTICES[2] + [1.0, 2.0]),
                               atol=2.5)


def _rk4_held(A, Ad, B, x0, xd, u, T, n=4000):
    """Fine RK4 of dx/dt = A x + A_d xd + B u with xd and u held over [0, T]."""
    h, x = T / n, x0.copy()
    f = lambda y: A @ y + Ad @ xd + B @ u  # noqa: E731
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@pytest.mark.parametrize("vertex", [0, 1, 2, 3])
def test_zoh_matches_fine_simulation_of_the_delay_model(model, vertex):
    v = Polytope("box", model, TS).models[vertex]
    rng = np.random.default_rng(vertex)
    x0 = rng.normal(size=4) * [0.01, 0.1, 0.001, 0.01]
    xd = rng.normal(size=4) * [0.01, 0.1, 0.001, 0.01]
    u = rng.normal(size=2) * 0.05
    ref = _rk4_held(v.A, v.A_d, v.B, x0, xd, u, TS)
    got = v.Phi @ x0 + v.Gd @ xd + v.G @ u
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    Phi, Gd, G = zoh_delay(v.A, v.A_d, v.B, TS)
    np.testing.assert_array_equal(Phi, v.Phi)


def test_forward_euler_would_be_wrong_here(model):
    """T |A_d| is large at the planing vertices (why ZOH is required)."""
    v = Polytope("box", model, TS).models[2]
    assert TS * np.abs(v.A_d).max() > 50.0


def test_controller_never_imports_the_plant():
    root = Path(__file__).resolve().parents[3] / "fmu_controller"
    code = ("import sys; sys.path.insert(0, %r); import scv_qmm; "
            "print('scv_plant' in sys.modules)" % str(root))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"
    for f in (root / "scv_qmm").glob("*.py"):
        assert "scv_plant" not in f.read_text(), f.name
