"""Real-time mode: every command certified, the fallback, gamma and trajectories against the
exact mode, the shipped tables and their errors, FMU state replay (docs/realtime.md).

"Certified" is always re-checked here with the full :func:`scv_qmm.certificate.certify` on the
sample's own data (all LMIs rebuilt from the variables), never only with the strategy's check.
"""
from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from qmm_harness import TS, make_plant
from support import load_tool
from scv_qmm import ControllerSettings, QMMController, from_settings, SettingsError, Status
from scv_qmm import factory as rt_mod
from scv_qmm.certificate import Certificate, certify, normalised_min_eig
from scv_qmm.solver import SolveRequest
from scv_qmm.lmi import lmi18
from scv_qmm.realtime import MAX_TRIES, RealtimeStrategy, RealtimeTableWarning
from scv_qmm.realtime_table import (REGENERATE, TABLE_VERSION, RealtimeTableError,
                                    design_mismatch, load_table, table_path)

POLYTOPES = ("box", "hull")
K_RC = (1.0, 0.8, 1.2)          # the paper's cavity-radius cases (plant core)
T_PAPER = 2.5                   # certification runs [s]
T_CMP = 1.5                     # runs compared with the exact mode (~30 ms per exact sample) [s]
GAMMA_RATIO = 1.02              # median gamma_realtime / gamma_exact bound (issue 6)
TRAJ_REL = 0.02                 # trajectory bound (see _traj_dev)


def _ctl(**kw) -> QMMController:
    with warnings.catch_warnings():
        warnings.simplefilter("error", RealtimeTableWarning)   # the shipped table must fit
        return from_settings(ControllerSettings(**{"mode": "realtime", **kw}))


def _full_cert(ctl: QMMController, req: SolveRequest, sol) -> Certificate:
    st = ctl.solver
    return certify(sol, req.xs, req.current, ctl.vertices, st.Q1h, st.Rh, st.Nb, req.u_lo,
                   req.u_hi, req.tail, ctl.settings.cert_tol)


def _loop(ctl: QMMController, plant, z_target: float, T: float, hook=None) -> dict:
    """Closed loop recording, per sample, the result and every solve (request, outcome)."""
    calls: list = []
    solve = ctl.solve

    def spy(req):
        out = solve(req)
        calls.append((req, *out))
        return out

    ctl.solve = spy
    n = int(round(T / TS))
    X, U, res, solves = np.zeros((n, 4)), np.zeros((n, 2)), [], []
    for k in range(n):
        if hook is not None:
            hook(k)
        X[k] = plant.x
        calls.clear()
        r = ctl.step(k * TS, X[k], z_target)
        res.append(r)
        solves.append(list(calls))
        U[k] = r.u
        plant.step(r.u, TS)
    ctl.solve = solve
    return {"x": X, "u": U, "res": res, "solves": solves,
            "status": np.array([r.status for r in res])}


def _check_every_command(ctl: QMMController, run: dict) -> int:
    """Certified samples: full certificate of the applied solution, and the applied command
    is ``u_ff`` plus its first move. Returns the number of certified samples checked."""
    n = 0
    for r, solves in zip(run["res"], run["solves"]):
        if r.status != Status.CERTIFIED:
            continue
        req, out, cert = solves[-1]
        assert out.kind == "solved" and cert.ok
        full = _full_cert(ctl, req, out.solution)
        assert full.ok, (full.reason, full.min_eigs)
        assert r.gamma == out.solution.gamma > 0.0
        u_ff = -ctl.u_max - req.u_lo                     # u_lo = -u_max - u_ff
        np.testing.assert_allclose(r.u, np.clip(u_ff + out.solution.u, -ctl.u_max, ctl.u_max),
                                   rtol=0, atol=1e-12)
        n += 1
    return n


# -- shipped tables --------------------------------------------------------------------------
@pytest.mark.parametrize("polytope", POLYTOPES)
def test_shipped_table_fits_and_every_shape_is_certified(polytope):
    ctl = _ctl(polytope=polytope)
    st = ctl.solver
    assert ctl.settings.mode == "realtime"
    assert ControllerSettings().mode == "realtime_augmented"   # the default: this step + sets
    assert isinstance(st, RealtimeStrategy)
    assert st.table.source == str(table_path(polytope))
    assert st.table.design["polytope"] == polytope and st.rejected == []
    assert st.n_shapes == len(st.table) >= 16
    prov = st.table.provenance
    assert prov["command"].startswith("fmu_controller/tools/make_realtime_table.py")
    assert "--out" not in prov["command"] and prov["date"] and prov["machine"]
    # the construction-time part of the certificate, rebuilt independently at gamma = 1
    for k in range(st.n_shapes):
        Q, W, Y = st.table.Q[k], st.table.W[k], st.table.Y[k]
        for Phi, Gd, G in ctl.vertices:
            assert normalised_min_eig(lmi18(1.0, Q, W, Y, Phi, Gd, G, st.Q1h, st.Rh,
                                            st.Nb)) >= -ctl.settings.cert_tol


# -- every command certified -----------------------------------------------------------------
@pytest.mark.parametrize("polytope", POLYTOPES)
@pytest.mark.parametrize("k_Rc", K_RC)
def test_paper_scenarios_every_command_is_certified(polytope, k_Rc):
    """1 m quintic step on the plant core: all samples certified (full certificate)."""
    ctl = _ctl(polytope=polytope)
    run = _loop(ctl, make_plant(k_Rc), 1.0, T_PAPER)
    assert np.all(run["status"] == Status.CERTIFIED), np.unique(run["status"],
                                                                 return_counts=True)
    assert _check_every_command(ctl, run) == run["status"].size
    assert abs(run["x"][-1, 0] - 1.0) < 1e-3 and np.all(np.abs(run["u"]) <= ctl.u_max)


def test_no_solver_runs_online_and_a_sample_is_cheap(monkeypatch):
    """The real-time path never calls an optimisation solver; its per-sample thread CPU time
    is far below the 8 ms budget (generous bound, the benchmark measures it: bench/)."""
    import time

    import cvxpy as cp

    ctl = _ctl()

    def no_solver(*a, **k):
        raise AssertionError("cvxpy solve called in realtime mode")

    monkeypatch.setattr(cp.Problem, "solve", no_solver)
    plant, cpu = make_plant(1.0), []
    for k in range(150):
        x = plant.x
        c0 = time.thread_time()
        r = ctl.step(k * TS, x, 1.0)
        cpu.append(time.thread_time() - c0)
        assert r.status == Status.CERTIFIED, r.detail
        plant.step(r.u, TS)
    assert np.median(cpu) < 1.5e-3, np.median(cpu)


def _random_request(ctl: QMMController, rng) -> SolveRequest:
    """Problem data unlike the table's training: independent random history entries, sizes
    over five decades, random scheduling point and feed-forward offset (a seed the table
    tool never uses)."""
    Dx = np.asarray(ctl.settings.scaling, dtype=float)
    size = 10 ** rng.uniform(-4.0, 1.0)
    xs = [rng.normal(size=4) / Dx * size for _ in range(ctl.d + 1)]
    if rng.random() < 0.5:                       # correlated histories as well
        xs = [xs[0] + 0.1 * i * x for i, x in enumerate(xs)]
    V = ctl.polytope.vertices
    pi = ctl.polytope.clip(rng.dirichlet(np.ones(len(V))) @ V)
    cur = ctl.polytope.discrete(ctl.polytope.weights(pi))
    u_ff = ctl.model.u_trim + rng.uniform(-1, 1, 2) * np.deg2rad([6.0, 2.0])
    um = ctl.u_max
    return SolveRequest(xs, cur, -um - u_ff, um - u_ff, np.maximum(um - np.abs(u_ff), 0.0))


@pytest.mark.parametrize("polytope", POLYTOPES)
def test_random_problem_data_never_seen_is_certified_or_refused(polytope):
    ctl = _ctl(polytope=polytope)
    rng = np.random.default_rng(20261215)       # the table tool uses seed 7
    solved = refused = 0
    for _ in range(400):
        req = _random_request(ctl, rng)
        out, cert = ctl.solve(req)
        if out.kind == "solved":
            assert cert.ok and _full_cert(ctl, req, out.solution).ok
            assert np.all(out.solution.u >= req.u_lo - 1e-9)
            assert np.all(out.solution.u <= req.u_hi + 1e-9)
            solved += 1
        else:
            assert out.kind == "failure" and cert is None and out.solution is None
            refused += 1
    assert solved >= 100 and refused >= 20, (solved, refused)   # both branches exercised


@pytest.mark.slow
@pytest.mark.parametrize("polytope", POLYTOPES)
def test_random_problem_data_coverage_against_the_exact_mode(polytope):
    """Where the exact problem is certified, the table nearly always is too (measured
    2026-12-15: box 87 of 89, hull 92 of 98); where it is not, neither is the table
    (the table's sets are subsets of the exact feasible set; exact solver failures aside)."""
    rt = _ctl(polytope=polytope)
    ex = from_settings(ControllerSettings(mode="exact", polytope=polytope))
    rng = np.random.default_rng(20261215)
    both = ex_only = rt_only = 0
    for _ in range(120):
        req = _random_request(rt, rng)
        o_rt, c_rt = rt.solve(req)
        o_ex, c_ex = ex.solve(req)
        ok_rt, ok_ex = o_rt.kind == "solved", c_ex is not None and c_ex.ok
        if ok_rt and ok_ex:     # the table never beats the exact optimum by more than 0.1 %
            assert o_rt.solution.gamma >= (1.0 - 1e-3) * o_ex.solution.gamma
        both += ok_rt and ok_ex
        ex_only += ok_ex and not ok_rt
        rt_only += ok_rt and not ok_ex
    assert both >= 60 and ex_only <= 0.1 * (both + ex_only), (both, ex_only, rt_only)
    assert rt_only <= 3, rt_only


@pytest.mark.slow
@pytest.mark.parametrize("polytope", POLYTOPES)
def test_random_initial_states_closed_loop(polytope):
    """Disturbed starts (w, theta, q) the training never ran: certified samples pass the
    full certificate, the others apply the saturated last certified gain."""
    rng = np.random.default_rng(5)
    ctl = _ctl(polytope=polytope)
    for _ in range(4):
        x0 = rng.uniform(-1, 1, 4) * [0.01, 0.3, 0.005, 0.1]
        ctl.reset()
        run = _loop(ctl, make_plant(1.0, x0), 0.0, 0.6)
        n = _check_every_command(ctl, run)
        assert n >= 0.8 * run["status"].size, (x0, np.unique(run["status"], return_counts=True))
        assert np.all(run["status"][-20:] == Status.CERTIFIED)
        assert np.all(np.isin(run["status"], (Status.CERTIFIED, Status.FALLBACK_UNCERTIFIED)))
        assert np.all(np.abs(run["u"]) <= ctl.u_max + 1e-15)


# -- fallback --------------------------------------------------------------------------------
def test_fallback_engages_when_every_candidate_fails_and_recovers(monkeypatch):
    ctl = _ctl()
    plant = make_plant(1.0)
    window = range(60, 85)                       # 0.48 .. 0.68 s, mid-manoeuvre
    calls = []

    def failing(self, sol, req):
        calls.append(sol.shape)
        return Certificate(False, -1.0, {}, "forced failure (test)")

    state = {}

    # the injected certificate decides every candidate only on the numpy path: the compiled
    # first-candidate call (scv_rt_first) does not call it; test_qmm_kernels.py shows both
    # paths give the same outcomes
    def hook(k):
        if k == window.start:
            state["F"], state["sol"] = ctl._F.copy(), ctl._sol
            monkeypatch.setattr(RealtimeStrategy, "certificate", failing)
            monkeypatch.setattr(ctl.solver, "_ctx", None)
        if k == window.stop:
            monkeypatch.undo()                   # the real certificate and compiled call again

    run = _loop(ctl, plant, 1.0, 1.2, hook)
    st = run["status"]
    assert np.all(st[:window.start] == Status.CERTIFIED)
    assert np.all(st[window.start:window.stop] == Status.FALLBACK_UNCERTIFIED)
    assert np.all(st[window.stop:] == Status.CERTIFIED)
    assert _check_every_command(ctl, run) == st.size - len(window)
    # the fallback gain is the last certified one: its (18') holds at every vertex
    sol, F = state["sol"], state["F"]
    np.testing.assert_array_equal(F, sol.F)
    s = ctl.solver
    for Phi, Gd, G in ctl.vertices:
        M = lmi18(sol.gamma, sol.Q, sol.W, sol.Y, Phi, Gd, G, s.Q1h, s.Rh, s.Nb)
        assert normalised_min_eig(M) >= -ctl.settings.cert_tol
    for k in window:
        r, (req, out, cert) = run["res"][k], run["solves"][k][-1]
        assert out.kind == "failure" and cert is None and r.gamma == 0.0
        assert "no candidate certified" in r.detail
        assert 1 <= out.iterations <= MAX_TRIES + 1
        u_ff = -ctl.u_max - req.u_lo
        np.testing.assert_allclose(r.u, np.clip(u_ff + F @ req.xs[0], -ctl.u_max, ctl.u_max),
                                   rtol=0, atol=1e-12)
    assert np.all(np.abs(run["u"]) <= ctl.u_max + 1e-15)
    assert np.abs(run["x"][:, 0]).max() < 1.05 and abs(run["x"][-1, 0] - 1.0) < 0.02
    assert len(calls) >= len(window)


def test_a_failed_candidate_is_skipped_for_the_next(monkeypatch):
    ctl = _ctl()
    real = RealtimeStrategy.certificate
    seen: list = []

    def first_fails(self, sol, req):
        seen.append(sol.shape)
        if len(seen) == 1:
            return Certificate(False, -1.0, {}, "forced failure (test)")
        return real(self, sol, req)

    x = np.array([-2e-3, 0.01, 1e-4, 0.0])
    req = _random_request(ctl, np.random.default_rng(3))
    req = SolveRequest([x] * (ctl.d + 1), req.current, req.u_lo, req.u_hi, req.tail)
    best, _ = ctl.solve(req)
    # the injected certificate decides every candidate only on the numpy path: the compiled
    # first-candidate call (scv_rt_first) does not call it; test_qmm_kernels.py shows both
    # paths give the same outcomes
    monkeypatch.setattr(ctl.solver, "_ctx", None)
    monkeypatch.setattr(RealtimeStrategy, "certificate", first_fails)
    out, cert = ctl.solve(req)
    assert out.kind == "solved" and out.iterations == 2 and seen[0] == best.solution.shape
    assert out.solution.shape != best.solution.shape
    assert _full_cert(ctl, req, out.solution).ok
    assert out.solution.gamma >= best.solution.gamma


def test_previous_shape_is_tried_when_the_best_candidates_fail(monkeypatch):
    """Recursive-feasibility candidate: the last certified shape is evaluated exactly
    even when it is not among the MAX_TRIES best."""
    ctl = _ctl()
    st = ctl.solver
    req = _random_request(ctl, np.random.default_rng(11))
    x = np.array([1e-3, 0.0, 0.0, 0.0])
    req = SolveRequest([x] * (ctl.d + 1), req.current, req.u_lo, req.u_hi, req.tail)
    vals = st.shape_values(req, full=True)[0]
    order = np.argsort(vals)
    kp = int(order[MAX_TRIES + 2])               # feasible, but not among the best
    assert np.isfinite(vals[kp])
    prev = st.solution(kp, 1.0, np.zeros(2))
    real = RealtimeStrategy.certificate

    def only_prev(self, sol, r):
        if sol.shape != kp:
            return Certificate(False, -1.0, {}, "forced failure (test)")
        return real(self, sol, r)

    # the injected certificate decides every candidate only on the numpy path: the compiled
    # first-candidate call (scv_rt_first) does not call it; test_qmm_kernels.py shows both
    # paths give the same outcomes
    monkeypatch.setattr(st, "_ctx", None)
    monkeypatch.setattr(RealtimeStrategy, "certificate", only_prev)
    out, cert = st.solve(req, prev, lambda s: _full_cert(ctl, req, s))
    assert out.kind == "solved" and out.solution.shape == kp
    assert out.iterations == MAX_TRIES + 1
    assert _full_cert(ctl, req, out.solution).ok
    np.testing.assert_allclose(out.solution.gamma, vals[kp], rtol=1e-7)
    # a plain Solution (as restored from a saved state) is matched to its shape
    from scv_qmm.certificate import Solution
    plain = Solution(prev.gamma, prev.u, prev.Q, prev.W, prev.Y, prev.X)
    assert st.shape_index(plain) == kp and st.shape_index(None) == -1


@pytest.mark.slow
def test_state_far_outside_falls_back_and_recovers():
    """w0 = 1 m/s: outside every shape's set for a while (status 2, saturated last gain),
    then certified again at the set point."""
    ctl = _ctl()
    run = _loop(ctl, make_plant(1.0, (0.0, 1.0, 0.0, 0.0)), 0.0, 1.0)
    st = run["status"]
    fb = [r for r in run["res"] if r.status != Status.CERTIFIED]
    assert fb and all(r.status == Status.FALLBACK_UNCERTIFIED for r in fb)
    assert any("no table shape" in r.detail for r in fb)
    assert _check_every_command(ctl, run) == int(np.sum(st == Status.CERTIFIED))
    assert np.all(st[-50:] == Status.CERTIFIED)
    assert np.abs(run["x"][:, 0]).max() < 0.1 and abs(run["x"][-1, 0]) < 1e-3
    assert np.all(np.abs(run["u"]) <= ctl.u_max + 1e-15)


# -- against the exact mode ------------------------------------------------------------------
@pytest.fixture(scope="module")
def exact_runs() -> dict:
    """Exact-mode closed loops of the paper's scenarios (computed once, ~6 s each)."""
    cache: dict = {}

    def get(polytope: str, k_Rc: float) -> dict:
        if (polytope, k_Rc) not in cache:
            ctl = from_settings(ControllerSettings(mode="exact", polytope=polytope))
            cache[polytope, k_Rc] = _loop(ctl, make_plant(k_Rc), 1.0, T_CMP)
        return cache[polytope, k_Rc]

    return get


def _traj_dev(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per column: ``max_k |a_k - b_k| / (max_k b_k - min_k b_k)`` (b = exact run)."""
    return np.abs(a - b).max(axis=0) / np.ptp(b, axis=0)


@pytest.mark.slow
@pytest.mark.parametrize("polytope", POLYTOPES)
@pytest.mark.parametrize("k_Rc", K_RC)
def test_gamma_within_2_percent_of_the_exact_optimum(exact_runs, polytope, k_Rc):
    """Same sample data (the exact run's requests) solved by both modes."""
    ex = exact_runs(polytope, k_Rc)
    ctl = _ctl(polytope=polytope)
    ratios = []
    for solves in ex["solves"]:
        req, out, cert = solves[-1]
        if out.kind != "solved" or not cert.ok or out.solver_status.startswith("below"):
            continue                              # roundoff-level deviation: no optimum
        o2, c2 = ctl.solve(req)
        assert o2.kind == "solved" and c2.ok and _full_cert(ctl, req, o2.solution).ok
        ratios.append(o2.solution.gamma / out.solution.gamma)
    r = np.array(ratios)
    assert r.size >= 100
    assert np.median(r) <= GAMMA_RATIO, np.median(r)
    assert r.min() >= 1.0 - 1e-3, r.min()          # nothing certified beats the optimum


@pytest.mark.slow
@pytest.mark.parametrize("polytope", POLYTOPES)
@pytest.mark.parametrize("k_Rc", K_RC)
def test_closed_loop_within_2_percent_of_the_exact_mode(exact_runs, polytope, k_Rc):
    ex = exact_runs(polytope, k_Rc)
    ctl = _ctl(polytope=polytope)
    rt = _loop(ctl, make_plant(k_Rc), 1.0, T_CMP)
    assert np.all(rt["status"] == Status.CERTIFIED) and np.all(ex["status"] == Status.CERTIFIED)
    dx, du = _traj_dev(rt["x"], ex["x"]), _traj_dev(rt["u"], ex["u"])
    assert np.all(dx <= TRAJ_REL) and np.all(du <= TRAJ_REL), (dx, du)


# -- table errors ----------------------------------------------------------------------------
def _doc(polytope: str = "box") -> dict:
    return json.loads(table_path(polytope).read_text())


@pytest.mark.parametrize("content, match", [
    (None, "not found"),
    ("{not json", "unreadable"),
    (json.dumps({"format": "something else"}), "not a realtime shape table"),
    ("VERSION", f"table version 99, this code reads version {TABLE_VERSION}"),
    ("BADSHAPE", r"shape 0: 'Q' must be finite with shape \(4, 4\)"),
    ("NOSHAPES", "no shapes"),
    ("NAN", r"shape 1: .Y. must be finite with shape \(2, 4\), got non-finite entries"),
    ("EDITED", "stored fingerprint .* does not match its design inputs"),
])
def test_bad_table_gives_a_clear_error(monkeypatch, tmp_path, content, match):
    path = tmp_path / "realtime_box.json"
    doc = _doc()
    if content == "VERSION":
        doc["version"] = 99
    elif content == "BADSHAPE":
        doc["shapes"][0]["Q"] = [[1.0, 0.0], [0.0, 1.0]]
    elif content == "NOSHAPES":
        doc["shapes"] = []
    elif content == "NAN":
        doc["shapes"][1]["Y"][0][0] = float("nan")
    elif content == "EDITED":                        # design inputs changed, fingerprint kept
        doc["design"]["q1"] = [2.0, 1.0, 1.0, 1.0]
    if content is not None:
        path.write_text(content if content not in ("VERSION", "BADSHAPE", "NOSHAPES", "NAN",
                                                   "EDITED") else json.dumps(doc))
    with pytest.raises(RealtimeTableError, match=match) as info:
        load_table(path)
    assert str(path) in str(info.value) and REGENERATE in str(info.value)
    monkeypatch.setattr(rt_mod, "table_path", lambda polytope: path)
    with pytest.raises(SettingsError, match=match):     # RealtimeTableError is one
        from_settings(ControllerSettings())
    from_settings(ControllerSettings(mode="exact"))     # the exact mode does not need it


def test_uncertified_shapes_are_dropped_and_an_all_bad_table_is_refused(monkeypatch, tmp_path):
    path = tmp_path / "realtime_box.json"
    doc = _doc()
    doc["shapes"][0]["Y"] = (100.0 * np.array(doc["shapes"][0]["Y"])).tolist()
    path.write_text(json.dumps(doc))
    monkeypatch.setattr(rt_mod, "table_path", lambda polytope: path)
    ctl = from_settings(ControllerSettings())
    st = ctl.solver
    assert [i for i, _, _ in st.rejected] == [0] and "violated" in st.rejected[0][2]
    assert st.n_shapes == len(doc["shapes"]) - 1
    for s in doc["shapes"]:
        s["Y"] = (100.0 * np.array(s["Y"])).tolist()
    path.write_text(json.dumps(doc))
    with pytest.raises(RealtimeTableError, match="no shape of .* passes its certificate"):
        from_settings(ControllerSettings())


def test_table_for_other_settings_is_replaced_with_a_warning():
    """A setting the table was not built for (here Q1): a small certified table is computed
    from the shipped seeds, with a warning naming the difference and the command."""
    with pytest.warns(RealtimeTableWarning, match=r"q1: table .*make_realtime_table"):
        ctl = from_settings(ControllerSettings(q1=(2.0, 1.0, 1.0, 1.0)))
    st = ctl.solver
    assert st.table.source.startswith("computed at construction") and st.n_shapes >= 4
    assert st.table.design["q1"] == [2.0, 1.0, 1.0, 1.0]
    run = _loop(ctl, make_plant(1.0), 1.0, 0.4)
    assert _check_every_command(ctl, run) >= 0.9 * run["status"].size



def _table_tool():
    return load_tool("fmu_controller/tools/make_realtime_table.py")


@pytest.mark.slow
def test_table_tool_designs_for_other_settings(tmp_path):
    """``--set q1=...``: a table whose design inputs fit a controller with those weights."""
    out = tmp_path / "t.json"
    assert _table_tool().main(["--quick", "--set", "q1=(2.0, 1.0, 1.0, 1.0)",
                               "--out", str(out)]) == 0
    table = load_table(out)
    ctl = from_settings(ControllerSettings(mode="exact", q1=(2.0, 1.0, 1.0, 1.0)))
    assert design_mismatch(table, ctl.settings, ctl.vertices) == []
    assert design_mismatch(table, from_settings(ControllerSettings(mode="exact")).settings,
                           ctl.vertices) != []


@pytest.mark.parametrize("item, message", [("nonsense", "expected NAME=VALUE"),
                                           ("bogus=1", "bogus"),
                                           ("q1=(1, 2)", "q1: expected 4"),
                                           ("mode=exact", "not a design input")])
def test_table_tool_refuses_bad_settings(item, message, capsys):
    with pytest.raises(SystemExit) as exc:
        _table_tool().main(["--quick", "--set", item, "--out", "/nonexistent/t.json"])
    assert exc.value.code == 2 and message in capsys.readouterr().err

# -- FMU state -------------------------------------------------------------------------------
FMU_STATE_SCRIPT = """
import sys
sys.path.insert(0, sys.argv[2])
from fmu_tools import Driver, emit
from scv_plant import PlantSimulator, VehicleParams

h = 0.008
d = Driver(sys.argv[1], "rt")
d.init(0.0, mode="realtime", z_ref=1.0)
plant = PlantSimulator(VehicleParams(k_Rc=1.0), x0=(0.0, 0.0, 0.0, 0.0), dt=0.0005)
OUT = ("delta_f", "delta_c", "gamma", "status", "z_ref_applied")

def step(k, x):
    d.set(z=x[0], w=x[1], theta=x[2], q=x[3])
    assert d.step(k * h, h) == 0
    return d.get(*OUT)

for k in range(40):                       # into the manoeuvre, closed loop on the plant core
    out = step(k, plant.x)
    plant.step(u=(out[0], out[1]), h=h)
state = d.slave.getFMUstate()
blob = bytes(d.slave.serializeFMUstate(state))
xs, first = [], []
for k in range(40, 70):
    xs.append([float(v) for v in plant.x])
    out = step(k, plant.x)
    first.append(out)
    plant.step(u=(out[0], out[1]), h=h)
d.slave.setFMUstate(state)
d.slave.freeFMUstate(state)
again = [step(40 + i, x) for i, x in enumerate(xs)]
d.close()
e = Driver(sys.argv[1], "fresh")
e.init(0.0, mode="realtime", z_ref=1.0)
s2 = e.slave.deSerializeFMUstate(blob)
e.slave.setFMUstate(s2)
e.slave.freeFMUstate(s2)
d = e
fresh = [step(40 + i, x) for i, x in enumerate(xs)]
e.close()
emit({"first": first, "again": again, "fresh": fresh})
"""


@pytest.mark.fmu
def test_fmu_state_round_trip_replays_bit_exactly_in_realtime_mode(fmu_dir):
    from support import ROOT, run_json

    out = run_json(FMU_STATE_SCRIPT, str(fmu_dir / "QMMController.fmu"),
                   str(ROOT / "fmu_plant"), timeout=600)
    assert len(out["first"]) == 30
    assert all(row[3] == 0 and row[2] > 0 for row in out["first"])   # certified realtime
    assert out["again"] == out["first"]
    assert out["fresh"] == out["first"]


def test_the_default_controller_runs_without_importing_cvxpy():
    """The realtime mode never solves online: cvxpy (about 1 s to import) stays unloaded."""
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[3]
    code = ("import sys; sys.path.insert(0, 'fmu_controller'); import scv_qmm\n"
            "c = scv_qmm.from_settings(); r = c.step(0.0, (0.0, 0.0, 0.0, 0.0), 1.0)\n"
            "print(int(r.status), 'cvxpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["0", "False"]
