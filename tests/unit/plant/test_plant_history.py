"""Delay buffer: Hermite exactness on polynomials, one-sided derivatives, pre-history."""

from __future__ import annotations

import numpy as np
import pytest

from scv_plant import DelayBuffer, hermite
from scv_plant.history import UniformWindow

COEF = np.array([[0.3, -1.2, 4.0, 7.5], [1.0, 0.5, -3.0, 2.0], [-0.2, 0.0, 9.0, -11.0]])


def poly(t):
    t = np.asarray(t, dtype=float)
    return np.stack([c[0] + c[1] * t + c[2] * t**2 + c[3] * t**3 for c in COEF], axis=-1)


def dpoly(t):
    t = np.asarray(t, dtype=float)
    return np.stack([c[1] + 2 * c[2] * t + 3 * c[3] * t**2 for c in COEF], axis=-1)


def test_hermite_exact_on_cubics_nonuniform_knots():
    rng = np.random.default_rng(0)
    T = np.cumsum(rng.uniform(0.2e-3, 0.7e-3, 40))
    q = rng.uniform(T[0], T[-1], 500)
    out = hermite(q, T, poly(T), dpoly(T), dpoly(T))
    np.testing.assert_allclose(out, poly(q), rtol=0, atol=1e-13)


def test_hermite_returns_knot_values_exactly():
    T = np.linspace(0.0, 0.01, 21)
    Y = poly(T)
    np.testing.assert_array_equal(hermite(T, T, Y, dpoly(T), dpoly(T)), Y)


def test_one_sided_derivatives_keep_kinks():
    """A C0 function with a derivative jump at a knot is reproduced on both sides."""
    T = np.linspace(0.0, 1.0, 11)
    f = lambda t: np.where(t < 0.5, 2.0 * t, 1.0 - 3.0 * (t - 0.5))  # noqa: E731
    Y = f(T)[:, None]
    DR = np.where(T < 0.5, 2.0, -3.0)[:, None]
    DL = np.where(T <= 0.5, 2.0, -3.0)[:, None]
    q = np.linspace(0.0, 1.0, 401)
    np.testing.assert_allclose(hermite(q, T, Y, DR, DL)[:, 0], f(q), atol=1e-14)


def _filled_buffer(T):
    buf = DelayBuffer(T[0], poly(T[0]), capacity=8)
    buf.H[buf.start, 3:6] = dpoly(T[0])
    buf.reserve(len(T) - 1, -np.inf)
    e = buf.end
    buf.T[e:e + len(T) - 1] = T[1:]
    buf.H[e:e + len(T) - 1] = np.hstack([poly(T[1:]), dpoly(T[1:]), dpoly(T[1:])])
    buf.end = e + len(T) - 1
    return buf


def test_buffer_interp_exact_and_prehistory():
    T = 0.1 + 0.0005 * np.arange(60)
    buf = _filled_buffer(T)
    q = np.linspace(T[0], T[-1], 333)
    np.testing.assert_allclose(buf.interp(q), poly(q), atol=1e-13)
    np.testing.assert_allclose(buf.interp_z(q), poly(q)[:, 0], atol=1e-13)
    # before the initial time: the constant pre-history, exactly
    pre = np.array([-5.0, 0.0, 0.0999, 0.1])
    np.testing.assert_array_equal(buf.interp(pre), np.tile(poly(0.1), (4, 1)))
    assert buf.value(0.05).tolist() == poly(0.1).tolist()


def test_single_knot_buffer_is_prehistory():
    buf = DelayBuffer(0.0, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(buf.interp(np.array([-1.0, 0.0])), [[1, 2, 3], [1, 2, 3]])


def test_dropping_old_knots_is_invisible():
    T = 0.0005 * np.arange(100)
    buf = _filled_buffer(T)
    q = np.linspace(0.03, T[-1], 97)
    before = buf.interp(q)
    buf.reserve(buf.T.shape[0], 0.03)  # forces a compaction that drops knots < 0.03
    assert buf.T[buf.start] <= 0.03 < buf.T[buf.start + 1]
    np.testing.assert_array_equal(buf.interp(q), before)


@pytest.mark.parametrize("tau", [0.024, 0.0257142857, 0.00605])
def test_uniform_window_matches_generic_hermite(tau):
    dt, m = 0.0005, 4
    T = 0.0005 * np.arange(120)
    Y, D = np.sin(40 * T)[:, None] * [1, 2, 3], 40 * np.cos(40 * T)[:, None] * [1, 2, 3]
    H = np.hstack([Y, D, D])
    w = UniformWindow(m, dt, tau)
    last = 100
    i0 = last - w.lo
    got = w.W @ H[i0:i0 + w.nw].reshape(-1, 3)
    q = T[last] + 0.5 * dt * np.arange(2 * m + 1) - tau
    ref = hermite(q, T, Y, D, D)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    if tau == 0.024:  # tau = 48 dt: even queries hit knots exactly
        np.testing.assert_array_equal(got[::2], Y[last - 48:last - 48 + m + 1])
