"""The reference numbers of shared/spec/vehicle-model.md."""

from __future__ import annotations

import numpy as np
import pytest

from scv_plant import (
    VehicleParams, cavity, gamma1, lpv_matrices, mass_matrix, planing, trim_inputs,
)


def test_lift_coefficient(nominal):
    assert nominal.C == pytest.approx(0.0596981, rel=1e-6)


def test_cavity_radius_and_rate(nominal):
    Rc, dRc = cavity(nominal)
    assert Rc == pytest.approx(0.090175, rel=1e-5)
    assert Rc - nominal.R == pytest.approx(0.039375, rel=1e-4)
    assert (Rc - nominal.R) / nominal.R == pytest.approx(0.77511, rel=1e-5)
    assert dRc == pytest.approx(-3.2965, rel=2e-5)
    assert dRc / nominal.V == pytest.approx(-0.043954, rel=1e-5)


def test_planing_gain_and_gamma1_max(nominal):
    k = nominal.constants
    assert k.K == pytest.approx(1562.5, rel=1e-12)
    h = np.linspace(0.0, 10.0, 200001)
    g = gamma1(h, k.R_rel)
    i = int(np.argmax(g))
    assert g[i] == pytest.approx(0.55355, rel=1e-5)
    assert h[i] == pytest.approx(1.79, abs=0.01)
    assert k.K * g[i] == pytest.approx(864.92, rel=1e-5)
    assert k.K * g[i] == pytest.approx(865.625, rel=1e-3)  # the paper's bound, 0.08 %


def test_mass_matrix(nominal):
    np.testing.assert_allclose(mass_matrix(nominal), [[0.77778, 0.85], [0.85, 1.06447]],
                               rtol=1e-5)


def test_normalised_matrices(nominal):
    k = nominal.constants
    np.testing.assert_allclose(k.MiA, [[-9.8119, 79.943], [6.7834, -5.8397]], rtol=2e-5)
    np.testing.assert_allclose(k.MiB, [[205.95, -941.84], [-243.32, 752.08]], rtol=2e-5)
    np.testing.assert_allclose(k.e, [-4.41578, 5.21705], rtol=2e-6)


def test_gravity_translates_without_pitching(nominal):
    k = nominal.constants
    np.testing.assert_allclose(k.MiF, [nominal.g, 0.0], atol=1e-12)


def test_trim(nominal):
    u = trim_inputs(nominal)
    np.testing.assert_allclose(u, [0.09933, 0.03214], atol=1e-5)
    np.testing.assert_allclose(np.degrees(u), [5.691, 1.841], atol=1e-3)
    # trim holds the equilibrium: M^-1 (B u + F_grav) = 0
    k = nominal.constants
    np.testing.assert_allclose(k.MiB @ u + k.MiF, 0.0, atol=1e-12)


def test_open_loop_eigenvalues(nominal):
    ev = np.sort_complex(np.linalg.eigvals(lpv_matrices(nominal, 0.0, 0.0).A))
    np.testing.assert_allclose(ev.imag, 0.0, atol=1e-9)
    np.testing.assert_allclose(np.sort(ev.real), [-31.2, 0.0, 0.0, 15.55], atol=0.01)


def test_fins_only_switch_changes_a11_only(nominal):
    p = VehicleParams(cavitator_in_a11=False)
    A, A0 = p.constants.A, nominal.constants.A
    C, V, m, n, L = p.C, p.V, p.m, p.n, p.L
    assert A[0, 0] == pytest.approx(-n * C * V / (m * L))
    assert A0[0, 0] == pytest.approx(-(1 + n) * C * V / (m * L))
    np.testing.assert_array_equal(A.ravel()[1:], A0.ravel()[1:])


def test_quasi_steady_contact_threshold(nominal):
    # steady w, theta = 0: Delta = z(t) - z(t - tau) = w tau, contact when |w| tau > Rc - R
    k = nominal.constants
    assert k.gap / nominal.tau == pytest.approx(1.64, abs=0.005)
    tau = nominal.tau
    for w, flag in ((1.63, 0), (1.65, 1), (-1.63, 0), (-1.65, -1)):
        z = w * 1.0  # z(t) = w t at t = 1 s, z(t - tau) = w (t - tau)
        pl = planing((z, w, 0.0, 0.0), (w * (1.0 - tau), w, 0.0), nominal)
        assert pl.contact == flag, w
