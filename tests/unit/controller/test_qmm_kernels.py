"""The compiled per-sample arithmetic (``scv_qmm/_kernels.c``) gives the numpy forms' numbers bit
for bit (issue 15).

Each kernel is compared with its numpy form (the reference the controller runs when the library
is not built) on random cases chosen to reach every branch (in-box and boundary minimisers of
the shape QP, infeasible shapes, NaN, both Newton exits, every member of the sets, both
latency laws' sets), then the whole controller is run along the paper's 1 m step with and
without the library: every command, gamma, status and detail must be identical. The library is compiled from the current source
into a temporary folder, so a stale build next to the sources cannot hide a change.
"""
from __future__ import annotations

import hashlib

import numpy as np
import pytest

from qmm_harness import TS, make_plant
from scv_qmm import ControllerSettings, augmented_sets, kernels, realtime
from scv_qmm.augmented_sets import _root
from scv_qmm.factory import make_controller
from scv_qmm.realtime import closed_form_values
from scv_qmm.solver import SolveRequest
from support import HAVE_CC, assert_bad_libraries_ignored, float_bits, fresh_library

pytestmark = pytest.mark.skipif(not HAVE_CC, reason="no C compiler: the controller runs its numpy forms")
_bits = float_bits


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return fresh_library(kernels, tmp_path_factory.mktemp("kernels"))


def _ptr(a: np.ndarray) -> int:
    assert a.flags.c_contiguous and a.dtype == np.float64
    return a.ctypes.data


def test_shape_values_match_the_numpy_form(lib):
    rng = np.random.default_rng(7)
    n, boundary, nan_cases = 48, 0, 0
    with np.errstate(all="ignore"):
        for trial in range(3000):
            A = rng.standard_normal((n, 3, 3)) * rng.choice([1e-3, 1.0, 1e3])
            P = np.ascontiguousarray(np.einsum("nij,nkj->nik", A, A).reshape(n, 9))
            if trial % 50 == 0:
                P[rng.integers(n), rng.integers(9)] = np.nan
                nan_cases += 1
            wis, wq = np.abs(rng.standard_normal(n)), float(abs(rng.standard_normal()))
            Rd, r01 = np.abs(rng.standard_normal(2)) + 0.1, 0.1 * float(rng.standard_normal())
            s = rng.choice([1e-3, 0.05, 1.0, 100.0])
            lo, hi = -np.abs(rng.standard_normal(2)) * s, np.abs(rng.standard_normal(2)) * s
            cmax = np.abs(rng.standard_normal(n)) * rng.choice([0.1, 10.0, 1e6])
            full = bool(trial % 2)
            v_np, U_np = closed_form_values(P, wis, wq, Rd, r01, lo, hi, cmax, full)
            v_c, U_c = np.empty(n), np.empty((n, 2))
            boundary += lib.scv_shape_values(n, _ptr(P), _ptr(wis), wq, float(Rd[0]),
                                             float(Rd[1]), r01, _ptr(lo), _ptr(hi),
                                             _ptr(cmax), int(full), _ptr(v_c), _ptr(U_c))
            assert np.array_equal(_bits(v_np), _bits(v_c)), f"vals differ (case {trial})"
            assert np.array_equal(_bits(U_np), _bits(U_c)), f"U differs (case {trial})"
    assert boundary > 1000 and nan_cases > 0      # the box-QP branch was exercised


def test_root_matches_the_numpy_form(lib):
    rng = np.random.default_rng(8)
    exits = set()
    for trial in range(3000):
        n = (16, 5, 8, 13, 40)[trial % 5]
        lam = np.abs(rng.standard_normal(n)) * rng.choice([0.1, 1.0, 10.0])
        y2 = np.abs(rng.standard_normal(n))
        y2 *= rng.uniform(1.0, 3.0) / y2.sum()         # h(0) > 1: a root in (0, 1] or mu = 1
        mu_np, mu_c = _root(y2, lam), lib.scv_root(n, _ptr(y2), _ptr(lam))
        assert _bits(mu_np) == _bits(mu_c), f"case {trial}: {mu_np!r} vs {mu_c!r}"
        exits.add(mu_np == 1.0)
    assert exits == {True, False}


def _pair(monkeypatch, library, mode: str = "realtime_augmented"):
    """The default controller built with ``library`` (None: the numpy forms)."""
    monkeypatch.setattr(realtime, "LIB", library)
    monkeypatch.setattr(augmented_sets, "LIB", library)
    return make_controller(ControllerSettings(mode=mode))


def _random_request(rng, verts: list, d: int, top: float) -> SolveRequest:
    """A sample's request: any convex model of the polytope, deviations of 1e-4 .. 10^top,
    bounds that cut or not."""
    w = rng.dirichlet(np.ones(len(verts)))
    current = tuple(sum(wi * v[j] for wi, v in zip(w, verts)) for j in range(3))
    scale = 10.0 ** rng.uniform(-4, top)
    xs = [rng.standard_normal(4) * scale for _ in range(d + 1)]
    hi = np.abs(rng.standard_normal(2)) * 10.0 ** rng.uniform(-3, 0)
    lo = -np.abs(rng.standard_normal(2)) * 10.0 ** rng.uniform(-3, 0)
    return SolveRequest(xs, current, lo, hi, np.abs(rng.standard_normal(2)) * 0.2)


def test_the_realtime_values_and_certificate_match_the_numpy_forms(lib, monkeypatch):
    """Random samples (states over six decades, any convex model of the polytope, bounds that
    cut or not): every shape's value and move, and the (17) margin of every shape at its move
    and at a random move, bit for bit."""
    c_st = _pair(monkeypatch, lib).law0.online.solver
    np_st = _pair(monkeypatch, None).law0.online.solver
    assert c_st._ctx is not None and np_st._ctx is None
    rng = np.random.default_rng(10)
    verts, d = c_st.vertices, c_st.d
    verdicts = set()
    for trial in range(120):
        req = _random_request(rng, verts, d, 2)
        full = bool(trial % 2)
        got, want = c_st.shape_values(req, full), np_st.shape_values(req, full)
        for g, w_ in zip(got, want):
            assert np.array_equal(_bits(g), _bits(w_)), f"case {trial}"
        vals, U, cmax = got
        for k in range(c_st.n_shapes):
            for u in (U[k], rng.standard_normal(2) * 0.05):
                c = float(vals[k]) if np.isfinite(vals[k]) else float(cmax[k]) + 1e-3
                sol = c_st.solution(k, abs(c) + 1e-12, u)
                a, b = c_st.certificate(sol, req), np_st.certificate(sol, req)
                assert (a.ok, a.reason) == (b.ok, b.reason)
                verdicts.add(a.ok)
                assert _bits(a.min_eigs["17"]) == _bits(b.min_eigs["17"]), f"case {trial}"
    assert verdicts == {True, False}


def test_the_realtime_solve_matches_the_numpy_form(lib, monkeypatch):
    """Whole solves (``scv_rt_first``, the first candidate in one call, and the general path
    after it): outcome, shape, gamma, move, tries and certificate, bit for bit; a negative
    certificate tolerance makes candidates fail (17), so the general path after the call is
    reached; some samples carry a NaN or infinite deviation or tail."""
    c_st = _pair(monkeypatch, lib).law0.online.solver
    np_st = _pair(monkeypatch, None).law0.online.solver
    rng, where = np.random.default_rng(12), np.random.default_rng(13)
    verts, d, tol0 = c_st.vertices, c_st.d, c_st.tol
    tries = set()
    for trial in range(300):
        tol = tol0 if trial % 3 else -10.0 ** rng.uniform(-7, -5)
        c_st.tol = np_st.tol = c_st._ctx.tol = tol
        req = _random_request(rng, verts, d, 1)
        if trial % 10 == 7:                       # a non-finite deviation or tail
            bad = (np.nan, np.inf, -np.inf)[trial // 10 % 3]
            if trial // 10 % 2:
                req.xs[int(where.integers(d + 1))][int(where.integers(4))] = bad
            else:
                req.tail[int(where.integers(2))] = bad
        (oa, ca), (ob, cb) = c_st.solve(req, None, None), np_st.solve(req, None, None)
        assert (oa.kind, oa.solver_status, oa.iterations) == \
            (ob.kind, ob.solver_status, ob.iterations), f"case {trial}"
        assert (ca is None) == (cb is None)
        if oa.solution is not None:
            sa, sb = oa.solution, ob.solution
            assert (sa.shape, _bits(sa.gamma)) == (sb.shape, _bits(sb.gamma)), f"case {trial}"
            assert np.array_equal(_bits(sa.u), _bits(sb.u))
            assert (ca.ok, ca.reason, _bits(ca.worst)) == (cb.ok, cb.reason, _bits(cb.worst))
            assert {k: _bits(v) for k, v in ca.min_eigs.items()} == \
                {k: _bits(v) for k, v in cb.min_eigs.items()}
        tries.add((oa.kind, oa.iterations))
    assert {("solved", 1), ("solved", 2), ("failure", 0), ("failure", 3)} <= tries


@pytest.mark.parametrize("law", ["law0", "law1"])
def test_the_sets_select_and_contract_as_the_numpy_forms(lib, monkeypatch, law):
    """Random deviations around every member (inside the innermost, between members,
    outside), margin scales, moves and levels: selection and contraction, bit for bit."""
    pick = (lambda c: c.law0.backup.sets) if law == "law0" else (lambda c: c.law1.sets)
    c_sets, np_sets = pick(_pair(monkeypatch, lib)), pick(_pair(monkeypatch, None))
    assert c_sets._ctx is not None and np_sets._ctx is None
    rng = np.random.default_rng(11)
    where, contracted = set(), set()
    for trial in range(2000):
        xi = rng.standard_normal(c_sets.n) * 10.0 ** rng.uniform(-4, 0)
        a = float(rng.choice([1.0, rng.uniform(0.05, 1.0), 0.0]))
        s1, s2 = c_sets.select(xi, a), np_sets.select(xi, a)
        assert (s1.certified, _bits(s1.level), _bits(s1.value)) == \
            (s2.certified, _bits(s2.level), _bits(s2.value)), f"case {trial}"
        assert np.array_equal(_bits(s1.u), _bits(s2.u)), f"case {trial}"
        where.add(-1 if not s1.certified else int(s1.level == c_sets.N - 1))
        level = s1.level if s1.certified else float(rng.uniform(0, c_sets.N - 1))
        u = s1.u + rng.standard_normal(2) * 10.0 ** rng.uniform(-5, -1)
        if a > 0:
            assert c_sets.contracts(xi, u, level, a) == np_sets.contracts(xi, u, level, a)
        s1, ok1 = c_sets.select_contracts(xi, a, u)
        s2, ok2 = np_sets.select_contracts(xi, a, u)
        assert (s1.certified, _bits(s1.level), _bits(s1.value), ok1) == \
            (s2.certified, _bits(s2.level), _bits(s2.value), ok2), f"case {trial}"
        assert np.array_equal(_bits(s1.u), _bits(s2.u)), f"case {trial}"
        contracted.add(ok1)
    assert where == {-1, 0, 1}                  # outside, between members, innermost
    assert contracted == {True, False}


def _model(w, verts) -> tuple:
    return tuple(np.ascontiguousarray(sum(wi * getattr(v, n) for wi, v in zip(w, verts)))
                 for n in ("Phi", "Gd", "G"))


def test_the_latency_vote_matches_the_numpy_form(lib, monkeypatch):
    """Random histories, commands and models (both polytopes' vertices mixed): every vote's
    alpha, separation and residual, bit for bit (and None at the same samples)."""
    from scv_qmm import latency
    ctl = _pair(monkeypatch, None)
    verts = ctl.law0.polytope.models
    d, W, ut = ctl.settings.delay, ctl.settings.scaling, ctl.model.u_trim
    monkeypatch.setattr(latency, "LIB", lib)
    c_det = latency.LatencyDetector(d, W, ut)
    monkeypatch.setattr(latency, "LIB", None)
    np_det = latency.LatencyDetector(d, W, ut)
    assert c_det._lib is not None and np_det._lib is None
    rng = np.random.default_rng(12)
    votes, xs, us, model = 0, [], [], None
    for k in range(3000):
        if k % 300 == 0:
            c_det.reset(), np_det.reset()
            xs, us, model = [], [], None
        u = ut + rng.standard_normal(2) * 10.0 ** rng.uniform(-6, -1)
        if model is not None and len(xs) > d and len(us) >= 2:   # near either latency's
            Phi, Gd, G = model          # prediction (the previous sample's model), or anywhere
            lat = int(rng.integers(0, 3))
            x = (Phi @ xs[-1] + Gd @ xs[-1 - d] + G @ (us[-1 - min(lat, 1)] - ut)
                 + rng.standard_normal(4) * 10.0 ** rng.uniform(-9, -3) * (lat < 2))
        else:
            x = rng.standard_normal(4) * 1e-2
        model = _model(rng.dirichlet(np.ones(len(verts))), verts)
        a, b = c_det.observe(x, model, bool(k % 7)), np_det.observe(x, model, bool(k % 7))
        for det in (c_det, np_det):                  # as the controller: observe, then send
            det.sent(u)
        xs.append(x)
        us.append(u)
        assert (a is None) == (b is None), f"sample {k}"
        if a is not None:
            votes += 1
            assert (_bits(a.alpha), _bits(a.separation), _bits(a.residual)) == \
                (_bits(b.alpha), _bits(b.separation), _bits(b.residual)), f"sample {k}"
    assert votes > 100


def _closed_loop_digest(monkeypatch, library, mode: str, samples: int = 400) -> str:
    ctl = _pair(monkeypatch, library, mode)
    plant = make_plant(k_Rc=1.0)
    h = hashlib.sha256()
    for k in range(samples):
        r = ctl.step(k * TS, plant.x, 1.0)
        h.update(np.asarray(r.u, dtype=float).tobytes() + np.float64(r.gamma).tobytes())
        h.update(repr((int(r.status), r.detail, r.aug_level)).encode())
        plant.step(r.u, TS)
    return h.hexdigest()


@pytest.mark.parametrize("mode", ["realtime_augmented", "realtime", "augmented"])
def test_the_controller_is_bit_identical_with_and_without_the_library(lib, monkeypatch, mode):
    assert _closed_loop_digest(monkeypatch, lib, mode) == \
        _closed_loop_digest(monkeypatch, None, mode)


def test_a_missing_foreign_or_stale_library_is_ignored(tmp_path):
    assert_bad_libraries_ignored(kernels, "scv_kernels_hash", tmp_path)
