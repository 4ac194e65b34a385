"""Command latency: the shipped latency-1 sets, the detector and the latency-aware controller.

The certificate checks rebuild the 18-state latency-1 model (command-latency.md) and every LMI
of the shipped ``data/augmented_hull_lat1.npz`` with plain numpy, independently of the design
and run-time code. The closed loops run the plant core with the command applied in the sample
of its measurement (latency 0, Gauss-Seidel) or one sample later (latency 1, Jacobi).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from qmm_harness import closed_loop, make_plant
from qmm_harness import worst_set_lmi as _worst
from scv_qmm import ControllerSettings, from_settings, SettingsError, Status
from scv_qmm import augmented as aug
from scv_qmm.latency import LatencyDetector, LatencyVotes
from scv_qmm.factory import make_controller
from scv_qmm.latency_controller import CERTIFIES, LatencyAwareController
from scv_qmm.model import DesignModel
from scv_qmm.polytope import Polytope

pytest.importorskip("scv_plant")

TS = 0.008
TOL = 1e-7
U20 = np.deg2rad(20.0)
LAT1 = aug.design_path("hull", latency=1)


def _latency1_model(Phi, Gd, G):
    """``A_a, B_a`` with xi = [x(k); x(k-1); x(k-2); x(k-3); u(k-1)], written out again."""
    A, B = np.zeros((18, 18)), np.zeros((18, 2))
    A[:4, :4], A[:4, 12:16], A[:4, 16:] = Phi, Gd, G      # x(k+1) = ... + G u(k-1)
    for i in range(3):
        A[4 * (i + 1):4 * (i + 2), 4 * i:4 * (i + 1)] = np.eye(4)
    B[16:] = np.eye(2)                                     # the new u(k-1) is u(k)
    return A, B


@pytest.fixture(scope="module")
def des():
    return aug.load_design(LAT1)


def test_latency1_sets_pass_every_lmi_rebuilt_in_numpy(des):
    models = [_latency1_model(des.Phi[i], des.Gd[i], des.G[i]) for i in range(len(des.vertices))]
    assert des.latency == 1 and des.Q.shape[1:] == (18, 18) and des.Q.shape[0] >= 5
    for j in range(des.Q.shape[0]):
        Q, Y, X = des.Q[j], des.Y[j], des.X[j]
        np.testing.assert_allclose(des.P[j], np.linalg.inv(Q), rtol=1e-6,
                                   atol=1e-9 * np.abs(des.P[j]).max())
        assert des.rho[j] == pytest.approx(math.exp(-TS / des.tau_c[j]), rel=1e-12)
        assert _worst(Q, Y, X, des.rho[j], models, des.margins) >= -TOL, j
        # the check can fail: the same sets and gains do not hold at latency 0
        m0 = [aug.augment(des.Phi[i], des.Gd[i], des.G[i], 3) for i in range(len(des.vertices))]
        Q0, Y0 = Q[:16, :16], Y[:, :16]
        assert _worst(Q0, Y0, X, des.rho[j], m0, des.margins) < -1e-3, j
    for j in range(des.Q.shape[0] - 1):                   # nested, interpolation certified
        Li = np.linalg.inv(np.linalg.cholesky(des.Q[j]))
        assert np.linalg.eigvalsh(Li @ des.Q[j + 1] @ Li.T)[-1] <= 1.0 + 1e-9
        mid = [0.5 * (getattr(des, k)[j] + getattr(des, k)[j + 1]) for k in ("Q", "Y", "X")]
        assert _worst(*mid, des.rho[j], models, des.margins) >= -TOL


def test_latency1_model_is_the_controllers_model_and_covers_the_cavity_cases(des):
    s = ControllerSettings()
    poly = Polytope("hull", DesignModel(), s.Ts)
    for i, v in enumerate(poly.models):
        for a, b in ((des.Phi[i], v.Phi), (des.Gd[i], v.Gd), (des.G[i], v.G)):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    for i, (A, B) in enumerate(des.vertex_models()):     # the run-time model = the one above
        A2, B2 = _latency1_model(des.Phi[i], des.Gd[i], des.G[i])
        np.testing.assert_array_equal(A, A2)
        np.testing.assert_array_equal(B, B2)
    # the hull holds the reachable (pi1, pi3) of k_Rc 0.8 .. 1.2 (pi1 up to 953 at 0.8)
    for k_Rc in (0.8, 1.0, 1.2):
        m = DesignModel(k_Rc=k_Rc)
        for dz in np.linspace(-0.2, 0.2, 81):
            pi = np.array(m.pi_from_states(np.array([dz, 0.0, 0.0, 0.0]), np.zeros(4)))
            assert np.allclose(poly.clip(pi), pi, atol=1e-6), (k_Rc, dz, pi)


def test_latency1_fingerprint_matches_the_settings_and_detects_a_stale_file(des, tmp_path):
    want = aug.settings_fingerprint(ControllerSettings(), "hull", 1)
    assert des.meta["fingerprint"] == want == aug.design_fingerprint(des.meta["inputs"])
    assert aug.settings_fingerprint(ControllerSettings(V=76.0), "hull", 1) != want
    assert aug.settings_fingerprint(ControllerSettings(), "hull", 0) != want
    with pytest.raises(SettingsError, match="fingerprint"):
        make_controller(ControllerSettings(V=76.0, mode="augmented"))


def test_region_of_the_outermost_latency1_set(des):
    """Radii quoted in docs/latency.md: depth at rest, w0 with constant pre-history."""
    vz = np.concatenate([np.tile([1.0, 0, 0, 0], 4), [0, 0]])
    vw = np.concatenate([np.tile([0, 1.0, 0, 0], 4), [0, 0]])
    rz, rw = (1 / math.sqrt(v @ des.P[0] @ v) for v in (vz, vw))
    assert rz == pytest.approx(2.017, abs=5e-3) and rw == pytest.approx(0.813, abs=5e-3)


# -- detector ---------------------------------------------------------------------------
def _discrete_run(latency: int, n: int = 6):
    """Measurements of the discrete design model driven by varying commands."""
    m = DesignModel()
    poly = Polytope("box", m, TS)
    Phi, Gd, G = poly.discrete(poly.weights(np.zeros(2)))
    rng = np.random.default_rng(3)
    us = [m.u_trim + rng.normal(0, 0.01, 2) for _ in range(n)]
    xs, hist = [np.zeros(4)], [np.zeros(4)] * 4
    u_init = m.u_trim.copy()
    for k in range(n - 1):
        u = us[k] if latency == 0 else (us[k - 1] if k else u_init)
        x = Phi @ xs[-1] + Gd @ hist[3] + G @ (u - m.u_trim)
        hist = [xs[-1]] + hist[:3]
        xs.append(x)
    return m, (Phi, Gd, G), xs, us, u_init


@pytest.mark.parametrize("latency", [0, 1])
def test_detector_reads_the_latency_of_the_discrete_model(latency):
    m, model, xs, us, u_init = _discrete_run(latency)
    det = LatencyDetector(3, ControllerSettings().scaling, m.u_trim)
    det.sent(u_init)
    votes = []
    for k, x in enumerate(xs):
        votes.append(det.observe(x, model))
        det.sent(us[k])
    assert votes[0] is None                                   # nothing to compare yet
    assert all(v is not None and v.latency == latency and not v.between for v in votes[1:])
    assert all(abs(v.alpha - (1 - latency)) < 1e-6 for v in votes[1:])


def test_detector_ignores_samples_without_a_command_change_and_flags_in_between():
    m, model, xs, us, u_init = _discrete_run(0)
    det = LatencyDetector(3, ControllerSettings().scaling, m.u_trim)
    det.sent(u_init)
    det.observe(xs[0], model)
    det.sent(u_init)                                          # the same command again
    assert det.observe(xs[1], model) is None
    Phi, Gd, G = model
    det2 = LatencyDetector(3, ControllerSettings().scaling, m.u_trim)
    det2.sent(u_init)
    det2.observe(np.zeros(4), model)
    det2.sent(us[0])
    half = Phi @ np.zeros(4) + G @ (0.5 * (us[0] + u_init) - m.u_trim)   # half a sample late
    v = det2.observe(half, model)
    assert v is not None and v.between and abs(v.alpha - 0.5) < 1e-9
    votes = LatencyVotes(None)
    assert "between 0 and 1" in votes.add(v) and votes.intermediate


def test_votes_switch_only_after_consecutive_disagreement():
    from scv_qmm.latency import SWITCH_AFTER, Vote
    votes = LatencyVotes(None)
    assert "1 sample" in votes.add(Vote(0.0, 1, False, 1.0, 0.0)) and votes.estimate == 1
    for _ in range(SWITCH_AFTER - 1):
        assert votes.add(Vote(1.0, 0, False, 1.0, 0.0)) is None and votes.estimate == 1
    assert votes.add(Vote(1.0, 1, False, 1.0, 0.0)) is None          # agreement resets
    for _ in range(SWITCH_AFTER - 1):
        votes.add(Vote(1.0, 0, False, 1.0, 0.0))
    assert "0 sample" in votes.add(Vote(1.0, 0, False, 1.0, 0.0)) and votes.estimate == 0


# -- the composed controller in closed loop -----------------------------------------------
def _loop(latency: int, z_ref=1.0, x0=(0.0, 0.0, 0.0, 0.0), k_Rc=1.0, T=3.0, **kw):
    ctl = make_controller(ControllerSettings(**kw))
    return ctl, closed_loop(ctl, make_plant(k_Rc, x0), z_ref, T, latency=latency)


@pytest.mark.slow
@pytest.mark.parametrize("k_Rc", [1.0, 0.8, 1.2])
@pytest.mark.parametrize("latency", [0, 1])
def test_default_controller_is_certified_at_either_latency(latency, k_Rc):
    ctl, run = _loop(latency, k_Rc=k_Rc)
    assert ctl.latency == latency
    assert run.status[0] == Status.LATENCY_UNKNOWN and np.all(run.status[1:] == 0)
    assert run.settling_time(1.0) <= (1.5 if latency == 0 else 2.5)
    assert run.last_contact() < 0 and np.all(np.abs(run.u) <= U20 + 1e-12)
    if latency == 1:                          # the latency-1 sets certify every later sample
        assert np.all(run.aug_level[1:] >= 0)


def test_latency1_member_contains_xi_recomputed_from_the_plant(des):
    """At latency 1 every certified sample's xi (plant states, reference, sent commands) lies in
    the member the controller reports, and the next command is u_ff(t+T) + F xi."""
    ctl, run = _loop(1, T=1.5)
    law0 = ctl.law0
    planner = law0.new_planner()
    refs = [planner.sample(k * TS, 1.0, run.x[0, 0]) for k in range(run.t.size)]
    ff = [planner.feed_forward_at((k + 1) * TS) for k in range(run.t.size)]
    sets = aug.NestedSets(des)
    assert np.all(run.status[1:] == Status.CERTIFIED)
    for k in range(1, run.t.size):
        prev = run.u[k - 1]
        xi = np.concatenate([run.x[max(k - i, 0)] - refs[max(k - i, 0)].x_ref for i in range(4)]
                            + [prev - ff[k - 1]])
        lev = run.aug_level[k]
        a = sets.scale(refs[k].tail)
        assert sets.member_value(xi, lev, a) <= 1.0 + 1e-9, k
        sel = sets.select(xi, a)
        np.testing.assert_allclose(run.u[k], np.clip(ff[k] + sel.u, -U20, U20), atol=1e-12)


def test_command_latency_zero_reproduces_the_plain_mode_bit_for_bit():
    """Gauss-Seidel, command_latency 0: the commands of the mode alone, and on the paper's step
    those of the previous default (realtime) too."""
    ref = closed_loop(from_settings(ControllerSettings()), make_plant(1.0), 1.0, 1.0)
    old = closed_loop(from_settings(ControllerSettings(mode="realtime")), make_plant(1.0), 1.0, 1.0)
    ctl, run = _loop(0, T=1.0, command_latency="0")
    np.testing.assert_array_equal(run.u, ref.u)
    np.testing.assert_array_equal(run.status, ref.status)
    np.testing.assert_array_equal(run.u, old.u)
    assert np.all(run.status == 0)


def test_a_fixed_latency_the_loop_contradicts_is_flagged():
    ctl, run = _loop(0, T=0.2, command_latency="1")
    notes = ctl.pop_notices()
    assert run.status[0] == Status.CERTIFIED                  # before the first evidence
    assert np.all(run.status[1:] == Status.LATENCY_MISMATCH)
    assert any(w and "latency: 0 sample" in m and "certified for latency 1" in m
               for w, m in notes)


def test_a_latency_zero_mode_flags_a_one_sample_loop_and_refuses_a_fixed_one():
    ctl, run = _loop(1, T=0.3, mode="realtime")
    assert np.all(run.status[1:] == Status.LATENCY_MISMATCH)
    assert CERTIFIES["realtime"] == (0,) and CERTIFIES["exact"] == (0,)
    with pytest.raises(SettingsError, match="certifies command latency 0 only"):
        make_controller(ControllerSettings(mode="exact", command_latency="1"))


@pytest.mark.slow
@pytest.mark.parametrize("latency, w0", [(1, 1.0), (1, 1.5), (0, 1.5)])
def test_tail_slap_recovers_without_contact(latency, w0):
    ctl, run = _loop(latency, z_ref=0.0, x0=(0.0, w0, 0.0, 0.0), T=3.0)
    out = np.nonzero((np.abs(run.x[:, 0]) > 0.02) | (np.abs(run.x[:, 1]) > 0.05))[0]
    assert run.t[out[-1] + 1] <= (2.5 if latency == 1 else 3.0)
    assert run.last_contact() < 0 and np.all(np.abs(run.u) <= U20 + 1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("latency", [0, 1])
def test_five_metre_step_stays_certified_and_inside_the_cavity(latency):
    ctl, run = _loop(latency, z_ref=5.0, T=7.0)
    assert np.mean(run.status == 0) >= 0.99
    assert abs(run.x[-1, 0] - 5.0) < 0.1 and run.last_contact() < 0
    assert np.all(np.abs(run.u) <= U20 + 1e-12)
    assert ctl.law0.planner.Tm > 2.0                         # lengthened for its size


def test_half_metre_step_is_not_slowed_down():
    ctl = make_controller(ControllerSettings())
    ctl.step(0.0, np.zeros(4), 0.5)
    assert ctl.law0.planner.Tm == 1.0


def test_state_round_trip_replays_bit_for_bit():
    ctl, _ = _loop(1, T=0.1)
    plant = make_plant(1.0)
    for k in range(20):
        ctl.step(k * TS, plant.x, 1.0)
    blob = ctl.get_state()
    other = make_controller(ControllerSettings())
    other.set_state(blob)
    xs = [np.array([0.01 * k, 0.0, 0.0, 0.0]) for k in range(5)]
    a = [ctl.step((20 + k) * TS, x, 1.0) for k, x in enumerate(xs)]
    b = [other.step((20 + k) * TS, x, 1.0) for k, x in enumerate(xs)]
    for ra, rb in zip(a, b):
        np.testing.assert_array_equal(ra.u, rb.u)
        assert ra.status == rb.status
    with pytest.raises(SettingsError):
        other.set_state(blob[:-20])
    with pytest.raises(SettingsError):
        make_controller(ControllerSettings(mode="augmented")).set_state(blob)


def test_bad_input_holds_the_last_sent_command():
    ctl = make_controller(ControllerSettings())
    r0 = ctl.step(0.0, np.zeros(4), 1.0)
    r1 = ctl.step(TS, [np.nan, 0, 0, 0], 1.0)
    assert r1.status == Status.BAD_INPUT
    np.testing.assert_array_equal(r1.u, r0.u)
    assert isinstance(ctl, LatencyAwareController)


def _split_latency_loop(s: float, T: float = 0.3):
    """The plant gets the previous command for the first ``s`` of each interval."""
    ctl = make_controller(ControllerSettings())
    plant = make_plant(1.0)
    held, status = ctl.initial_command(), []
    for k in range(int(round(T / TS))):
        r = ctl.step(k * TS, plant.x, 1.0)
        plant.step(held, s)
        plant.step(r.u, TS - s)
        held = r.u
        status.append(r.status)
    return ctl, np.array(status)


@pytest.mark.parametrize("s", [0.001, 0.004, 0.007])
def test_a_latency_inside_the_sample_is_flagged(s):
    ctl, status = _split_latency_loop(s)
    assert ctl.votes.intermediate
    assert abs(ctl.votes.last_alpha - (1.0 - s / TS)) < 0.02     # alpha ~ 1 - latency / Ts
    assert np.all(status[1:] != Status.CERTIFIED)
    assert any(w and "between 0 and 1 sample" in m for w, m in ctl.pop_notices())


def test_commands_that_never_reach_the_plant_are_not_read_as_a_latency():
    """A command that is not connected fits neither latency consistently: flagged, warned."""
    ctl = make_controller(ControllerSettings())
    plant = make_plant(1.0)
    status = []
    for k in range(60):
        r = ctl.step(k * TS, plant.x, 1.0)
        plant.step(ctl.initial_command(), TS)                 # the command is not connected
        status.append(r.status)
    notes = ctl.pop_notices()
    assert ctl.votes.inconsistent or ctl.latency is None
    assert not np.any(np.array(status[30:]) == Status.CERTIFIED)
    assert any(w and ("neither command latency" in m or "still unknown" in m) for w, m in notes)
