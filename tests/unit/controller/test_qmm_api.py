"""Controller API: settings validation, bad inputs, status codes, state save/restore."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from scv_qmm import ControllerSettings, QMMController, from_settings, SettingsError, Status, StepResult
from scv_qmm.reference import QuinticPlanner, govern

TS = 0.008
U20 = np.deg2rad(20.0)


@pytest.fixture(scope="module")
def ctl() -> QMMController:
    return from_settings(ControllerSettings())


@pytest.mark.parametrize("kw, field", [
    (dict(Ts=0.0), "Ts"), (dict(Ts=-0.008), "Ts"), (dict(Ts=float("nan")), "Ts"),
    (dict(Ts=0.05), "Ts"),
    (dict(u_max=0.0), "u_max"), (dict(u_max=-0.1), "u_max"), (dict(u_max=(0.3, -1)), "u_max"),
    (dict(u_max=2.0), "u_max"),
    (dict(q1=(1, -1, 1, 1)), "q1"), (dict(q1=(1, 1, 1)), "q1"),
    (dict(q1=((1, 2, 0, 0), (2, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1))), "q1"),
    (dict(r=(1, -2)), "r"), (dict(r=((1, 1), (0, 1))), "r"),
    (dict(polytope="circle"), "polytope"), (dict(reference="step"), "reference"),
    (dict(scheduling="psychic"), "scheduling"), (dict(mode="fast"), "mode"),
    (dict(fallback="pray"), "fallback"), (dict(delay_weight="x"), "delay_weight"),
    (dict(Tm=0.0), "Tm"), (dict(rate=-1.0), "rate"), (dict(governor_iters=0), "governor_iters"),
    (dict(V=-75.0), "V"), (dict(scaling=(1, 2, 3)), "scaling"), (dict(initial_gain="yes"),
                                                                   "initial_gain"),
])
def test_nonsense_settings_are_named(kw, field):
    s = ControllerSettings(**kw)
    probs = s.problems()
    assert probs and any(p.startswith(field + ":") for p in probs), probs
    with pytest.raises(SettingsError, match=field):
        from_settings(s)


def test_all_problems_reported_together():
    probs = ControllerSettings(Ts=-1.0, u_max=0.0, reference="nope").problems()
    assert {p.split(":")[0] for p in probs} >= {"Ts", "u_max", "reference"}
    assert issubclass(SettingsError, ValueError)


def test_valid_settings_have_no_problems():
    assert ControllerSettings().problems() == []
    assert ControllerSettings(u_max=(0.3, 0.35), q1=np.eye(4).tolist(), r=((2, 0), (0, 1)),
                              polytope="hull", reference="governor").problems() == []
    with pytest.raises(dataclasses.FrozenInstanceError):
        ControllerSettings().Ts = 0.01  # type: ignore[misc]


def test_settings_field_docs_exist():
    import inspect

    from scv_qmm.settings import GROUPS

    for cls in (ControllerSettings, *GROUPS.values()):
        src = inspect.getsource(cls)
        for f in dataclasses.fields(cls):
            i = src.index(f"    {f.name}:")
            call_end = src.index("\n    ", i + 1)        # the field's declaration may wrap
            while src[call_end + 5] == " ":
                call_end = src.index("\n    ", call_end + 1)
            assert src[call_end + 5:call_end + 8] == '"""', (cls.__name__, f.name)


def test_settings_read_flat_and_nested_and_refuse_unknown_names():
    from scv_qmm.settings import VehicleSettings

    s = ControllerSettings(mode="exact", vehicle=VehicleSettings(V=76.0), L=1.9)
    assert (s.mode, s.loop.mode, s.V, s.vehicle.V, s.L) == ("exact", "exact", 76.0, 76.0, 1.9)
    assert s.replace(polytope="hull").polytope == "hull" and s.polytope == "box"
    assert s == ControllerSettings(mode="exact", V=76.0, L=1.9)
    with pytest.raises(TypeError, match="unknown setting"):
        ControllerSettings(V_typo=1.0)
    with pytest.raises(AttributeError):
        s.no_such_setting  # noqa: B018


def test_fingerprints_follow_the_declared_dependencies():
    s = ControllerSettings()
    assert s.fingerprint("vertices") == s.replace(k_Rc=1.1, Tm=2.0).fingerprint("vertices")
    assert s.fingerprint("vertices") != s.replace(V=76.0).fingerprint("vertices")
    assert s.fingerprint("shapes") != s.replace(q1=(2.0, 1.0, 1.0, 1.0)).fingerprint("shapes")


def _bounded(r: StepResult) -> bool:
    return bool(np.all(np.isfinite(r.u)) and np.all(np.abs(r.u) <= U20 + 1e-15))


@pytest.mark.parametrize("x, z_ref, t", [
    ((np.nan, 0, 0, 0), 1.0, 0.0), ((0, np.inf, 0, 0), 1.0, 0.0), ((0, 0, 0), 1.0, 0.0),
    ("garbage", 1.0, 0.0), (None, 1.0, 0.0), ((0, 0, 0, 0), float("nan"), 0.0),
    ((0, 0, 0, 0), None, 0.0), ((0, 0, 0, 0), 1.0, float("inf")),
])
def test_bad_inputs_give_bounded_command_and_status(ctl, x, z_ref, t):
    ctl.reset()
    r = ctl.step(t, x, z_ref)
    assert r.status == Status.BAD_INPUT
    assert _bounded(r) and np.isfinite(r.gamma)
    np.testing.assert_allclose(r.u, ctl.model.u_trim)  # trim before any command


def test_bad_input_holds_the_last_command(ctl):
    ctl.reset()
    good = ctl.step(0.0, (0.0, 0.0, 0.0, 0.0), 1.0)
    assert good.status == Status.CERTIFIED
    bad = ctl.step(TS, (0.0, np.nan, 0.0, 0.0), 1.0)
    assert bad.status == Status.BAD_INPUT
    np.testing.assert_array_equal(bad.u, good.u)
    again = ctl.step(2 * TS, (0.0, 0.0, 0.0, 0.0), 1.0)
    assert again.status == Status.CERTIFIED and _bounded(again)


def test_step_never_raises_even_if_the_solver_does(monkeypatch):
    c = from_settings(ControllerSettings(mode="realtime", reference="raw", initial_gain=False))

    def boom(*a, **k):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(c.solver, "solve", boom)
    r = c.step(0.0, (-1e-3, 0.0, 0.0, 0.0), 0.0)
    assert r.status == Status.FALLBACK_UNCERTIFIED and _bounded(r)
    assert "solver exploded" in r.detail


def test_status_enum_values():
    assert [int(s) for s in Status] == [0, 1, 2, 3, 4, 5, 6, 7]
    assert Status.CERTIFIED == 0 and Status.NO_GAIN == 4 and Status.NOT_STARTED == 5


def test_result_is_frozen_and_complete(ctl):
    ctl.reset()
    r = ctl.step(0.0, (0.0, 0.0, 0.0, 0.0), 1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.status = 1  # type: ignore[misc]
    assert r.u.shape == (2,) and r.solve_time > 0 and r.solves >= 1
    assert r.z_ref_applied == 0.0 and r.governed  # quintic starts at the measured depth
    assert not r.used_fallback


def test_scheduling_input_uses_and_clips_pi():
    c = from_settings(ControllerSettings(mode="realtime", scheduling="input", reference="raw"))
    r = c.step(0.0, (-1e-3, 0.0, 0.0, 0.0), 0.0, pi=(2000.0, -5.0))
    assert r.pi == (865.625, 0.0)
    assert c.step(TS, (-1e-3, 0.0, 0.0, 0.0), 0.0, pi=None).status == Status.BAD_INPUT
    assert c.step(2 * TS, (-1e-3, 0, 0, 0), 0.0, pi=(np.nan, 0)).status == Status.BAD_INPUT


def test_measured_scheduling_sees_planing():
    c = from_settings(ControllerSettings(mode="realtime", reference="raw"))
    c.step(0.0, (0.0, 0.0, 0.0, 0.0), 0.0)
    for k in range(1, 3):
        c.step(k * TS, (0.0, 0.0, 0.0, 0.0), 0.0)
    r = c.step(3 * TS, (0.06, 0.0, 0.0, 0.0), 0.0)   # transom 6 cm below the delayed axis
    assert r.pi[0] > 0 and r.pi[1] > 0
    assert r.status != Status.CERTIFIED and _bounded(r)


def test_raw_step_is_infeasible_at_k0_and_falls_back_to_trim_without_gain():
    c = from_settings(ControllerSettings(mode="realtime", reference="raw", initial_gain=False))
    r = c.step(0.0, (0.0, 0.0, 0.0, 0.0), 1.0)
    assert r.status == Status.NO_GAIN
    np.testing.assert_allclose(r.u, c.model.u_trim)
    trim_fb = from_settings(ControllerSettings(mode="realtime", reference="raw", fallback="trim",
                                               initial_gain=False))
    assert trim_fb.step(0.0, (0.0, 0.0, 0.0, 0.0), 1.0).status in (1, 2)


def test_raw_step_with_initial_gain_uses_saturated_feedback():
    c = from_settings(ControllerSettings(mode="realtime", reference="raw"))  # initial_gain=True
    assert c._F is not None
    r = c.step(0.0, (0.0, 0.0, 0.0, 0.0), 1.0)
    assert r.status in (Status.FALLBACK_INFEASIBLE, Status.FALLBACK_UNCERTIFIED)
    assert _bounded(r) and np.any(np.isclose(np.abs(r.u), U20))


def _replay(c: QMMController, xs, k0: int):
    return [c.step((k0 + i) * TS, x, 1.0) for i, x in enumerate(xs)]


@pytest.mark.parametrize("mode", ["realtime", "exact"])
def test_state_round_trip_is_bit_exact(mode):
    ctl = from_settings(ControllerSettings(mode=mode))
    rng = np.random.default_rng(1)
    for k in range(5):
        ctl.step(k * TS, (0.0, 0.0, 0.0, 0.0), 1.0)
    blob = ctl.get_state()
    xs = [rng.normal(size=4) * [1e-4, 1e-3, 1e-5, 1e-4] for _ in range(3)]
    first = _replay(ctl, xs, 5)
    other = from_settings(ControllerSettings(mode=mode))
    other.set_state(blob)
    second = _replay(other, xs, 5)
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a.u, b.u)
        assert (a.status, a.gamma, a.z_ref_applied) == (b.status, b.gamma, b.z_ref_applied)
    assert other.get_state() == ctl.get_state()


def test_reset_reproduces_the_first_samples(ctl):
    ctl.reset()
    a = [ctl.step(k * TS, (0.0, 0.0, 0.0, 0.0), 1.0).u for k in range(2)]
    ctl.reset()
    b = [ctl.step(k * TS, (0.0, 0.0, 0.0, 0.0), 1.0).u for k in range(2)]
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("blob, match", [
    (b"", "bad header"), (b"hello world", "bad header"), ("text", "must be bytes"),
    (b"SCVQMM-STATE-1\n{not json", "corrupt JSON"),
    (b'SCVQMM-STATE-1\n{"fingerprint": "x", "payload": {}}', "different ControllerSettings"),
])
def test_garbage_state_is_rejected(ctl, blob, match):
    with pytest.raises(SettingsError, match=match):
        ctl.set_state(blob)


def test_state_from_other_settings_or_tampered_is_rejected(ctl):
    blob = from_settings(ControllerSettings(Tm=0.8)).get_state()
    with pytest.raises(SettingsError, match="different ControllerSettings"):
        ctl.set_state(blob)
    good = ctl.get_state()
    tampered = good.replace(b'"k":', b'"kk":')
    with pytest.raises(SettingsError, match="missing keys"):
        ctl.set_state(tampered)


def test_quintic_planner_profile():
    c = from_settings(ControllerSettings())
    p = QuinticPlanner(c.model, c.u_max, 1.0)
    r0, rm, r1 = p.sample(0.0, 1.0, 0.0), p.sample(0.5, 1.0, 0.0), p.sample(1.0, 1.0, 0.0)
    assert (r0.z, r1.z) == (0.0, 1.0) and rm.z == pytest.approx(0.5)
    assert rm.x_ref[2] == pytest.approx(-1.875 / 75.0)   # theta_r = -dz_r / V
    np.testing.assert_allclose(r1.u_ff, c.model.u_trim, atol=1e-12)
    assert np.all(r0.tail > 0) and np.all(r0.tail < r1.tail)
    re = p.sample(1.5, 2.0, 0.0)                       # re-plan from rest at z = 1
    assert re.z == pytest.approx(1.0) and p.sample(2.5, 2.0, 0.0).z == pytest.approx(2.0)


def test_governor_logic_bisects_toward_the_target():
    feasible = lambda z: (z <= 0.3, z)  # noqa: E731
    z = govern(1.0, 0.0, feasible, 8)
    assert 0.3 * (1 - 0.06) <= z <= 0.3
    tiny = lambda z: (z <= 1e-3, z)  # noqa: E731
    assert 0.94e-3 <= govern(1.0, 0.0, tiny, 8) <= 1e-3   # log-scale resolution
    assert govern(0.2, 0.0, feasible, 8) == 0.2
    assert govern(1.0, 0.5, feasible, 8) == 0.5   # last applied not feasible -> its attempt
    z = govern(1.0, 0.5, feasible, 8, retreat=0.1)  # ... unless the retreat is feasible
    assert 0.1 < z <= 0.3


@pytest.mark.parametrize("kw", [dict(Ts=1e-300), dict(Ts=5e-324), dict(Ts=1e-6),
                                dict(V=1e-300), dict(L=1e300)])
def test_a_delay_beyond_the_documented_bound_is_refused_before_any_allocation(kw):
    from scv_qmm.settings import MAX_DELAY_SAMPLES
    probs = ControllerSettings(**kw).problems()
    assert any(p.startswith("Ts:") and f"more than {MAX_DELAY_SAMPLES} samples" in p
               for p in probs), probs
    with pytest.raises(SettingsError, match="Ts"):
        from_settings(ControllerSettings(**kw))


def test_delay_bound_boundary_both_ways():
    from scv_qmm.settings import MAX_DELAY_SAMPLES
    tau = ControllerSettings().L / ControllerSettings().V
    assert ControllerSettings().delay == 3
    at_limit = ControllerSettings(Ts=tau / MAX_DELAY_SAMPLES)
    assert at_limit.problems() == [] and at_limit.delay == MAX_DELAY_SAMPLES
    assert ControllerSettings(Ts=tau / (MAX_DELAY_SAMPLES + 1)).problems()


def test_references_and_measurements_beyond_the_model_are_bad_input():
    from scv_qmm.controller import X_MAX, Z_REF_MAX
    c = from_settings(ControllerSettings())
    r = c.step(0.0, (0.0, 0.0, 0.0, 0.0), 2 * Z_REF_MAX)
    assert r.status == Status.BAD_INPUT and "beyond" in r.detail
    assert np.all(np.isfinite(r.u)) and np.isfinite(r.z_ref_applied)
    r = c.step(TS, (2 * X_MAX, 0.0, 0.0, 0.0), 1.0)
    assert r.status == Status.BAD_INPUT
    assert c.step(2 * TS, (0.0, 0.0, 0.0, 0.0), Z_REF_MAX).status != Status.BAD_INPUT
