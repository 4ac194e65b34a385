"""PlantSimulator: API, errors, step policy, fast path equivalence, state save/restore."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from plant_helpers import H, kick_inputs, run_sim
from scv_plant import (
    InputError, ParameterError, PlantError, PlantOutputs, PlantSimulator, StateError,
    VehicleParams, trim_inputs,
)


# ---------------------------------------------------------------------------- parameters
@pytest.mark.parametrize("field, value", [
    ("V", 0.0), ("V", -75.0), ("k_Rc", 0.0), ("L", 0.0), ("m", -2.0), ("sigma", 0.0),
    ("Rn", 0.0), ("R", 0.2), ("g", float("nan")), ("Cx0", float("inf")), ("n", -0.1),
    ("k_Rc", 0.5), ("sigma", 0.7), ("L", 2.4),
])
def test_problems_name_the_parameter(field, value):
    p = VehicleParams(**{field: value})
    probs = p.problems()
    assert probs and any(f"{field} " in s for s in probs), probs
    with pytest.raises(ParameterError, match=rf"\b{field} "):
        PlantSimulator(p)


def test_problems_lists_everything_at_once():
    probs = VehicleParams(V=-1.0, m=0.0, L=float("nan")).problems()
    assert [s.split()[0] for s in probs] == ["m", "L", "V"]
    assert VehicleParams().problems() == []
    with pytest.raises(ValueError):  # PlantError derives from ValueError
        VehicleParams(m=0.0).validate()


@pytest.mark.parametrize("kwargs, name", [
    ({"dt": 0.0}, "dt"), ({"dt": -1e-3}, "dt"), ({"dt": float("nan")}, "dt"),
    ({"dt": 0.03}, "dt"), ({"x0": (0.0, float("nan"), 0.0, 0.0)}, r"x0\[1\] \(w\)"),
    ({"x0": (0.0, 0.0, 0.0)}, "x0"), ({"u_limit": -0.1}, r"u_limit\[0\]"),
    ({"u_limit": (0.2, float("nan"))}, r"u_limit\[1\]"), ({"t0": float("inf")}, "t0"),
])
def test_simulator_configuration_errors(nominal, kwargs, name):
    with pytest.raises(ParameterError, match=name):
        PlantSimulator(nominal, **kwargs)


# ---------------------------------------------------------------------------- inputs
@pytest.mark.parametrize("u, h, name", [
    ((float("nan"), 0.0), H, r"u\[0\] \(delta_f\)"),
    ((0.0, float("inf")), H, r"u\[1\] \(delta_c\)"),
    ((0.0, 0.0), 0.0, r"\bh = 0"), ((0.0, 0.0), -H, r"\bh = "), ((0.0, 0.0), float("nan"), "h"),
    ((0.0,), H, "u"), ("ab", H, "u"), ((0.0, 0.0), 1e4, "internal steps"),
])
def test_bad_inputs_raise_and_keep_state(nominal, u, h, name):
    sim = PlantSimulator(nominal)
    sim.step(trim_inputs(nominal), H)
    before = sim.get_state()
    with pytest.raises(InputError, match=name):
        sim.step(u, h)
    assert sim.get_state() == before


def test_nonfinite_state_raises_and_keeps_previous_state(nominal):
    sim = PlantSimulator(nominal)
    sim.step(trim_inputs(nominal), H)
    before, x, t = sim.get_state(), sim.x, sim.time
    with pytest.raises(PlantError, match="nonfinite"):
        sim.step((1e306, -1e306), H)
    assert sim.get_state() == before and (sim.x == x).all() and sim.time == t
    sim.step(trim_inputs(nominal), H)  # still usable
    assert np.isfinite(sim.x).all()


def test_inputs_applied_as_given_unless_limited(nominal):
    u = (0.5, -0.4)  # far beyond any realistic actuator range
    free, lim = PlantSimulator(nominal), PlantSimulator(nominal, u_limit=(0.3, 0.2))
    ref = PlantSimulator(nominal)
    for s, uu in ((free, u), (lim, u), (ref, (0.3, -0.2))):
        s.step(uu, H)
    assert (lim.x == ref.x).all() and not (free.x == ref.x).all()


# ---------------------------------------------------------------------------- step policy
def test_time_is_integer_step_count(nominal):
    sim = PlantSimulator(nominal)
    u = trim_inputs(nominal)
    for _ in range(1000):
        sim.step(u, H)
    assert sim.time == 1000 * H
    sim.step(u, 0.001)
    sim.step(u, 0.001)
    assert sim.time == 1000 * H + 2 * 0.001


def test_initial_time_offset(nominal):
    useq = kick_inputs(nominal, duration=0.2)
    a, b = PlantSimulator(nominal), PlantSimulator(nominal, t0=10.0)
    assert b.time == 10.0
    for u in useq:
        a.step(u, H)
        b.step(u, H)
    assert b.time == 10.0 + len(useq) * H
    np.testing.assert_allclose(b.x, a.x, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("h, n", [(0.008, 16), (0.0005, 1), (0.0012, 3), (0.007, 14),
                                  (0.0013, 3), (0.1, 200)])
def test_substeps_divide_the_communication_step(nominal, h, n):
    sim = PlantSimulator(nominal)
    sim.step(trim_inputs(nominal), h)
    T = sim.buffer.live()[0]
    assert len(T) == n + 1 and T[-1] == sim.time == h
    np.testing.assert_allclose(np.diff(T), h / n, rtol=1e-9)
    assert h / n <= sim.dt * (1 + 1e-9)


def test_odd_communication_step_is_accurate(nominal):
    """h = 8/6 ms, not divisible by dt: 3 substeps of 0.444 ms, as accurate as the default."""
    useq = kick_inputs(nominal)
    odd = PlantSimulator(nominal)
    xs = []
    for u in useq:
        for _ in range(6):
            odd.step(u, H / 6)
        xs.append(odd.x)
    assert odd.buffer.live()[0].size > 3
    np.testing.assert_allclose(np.diff(odd.buffer.live()[0]), H / 18, rtol=1e-6)
    fine, extra, _ = run_sim(nominal, useq, dt=0.00005)
    assert (extra[:, 1] != 0).any()
    err = np.abs(np.array(xs) - fine).max(axis=0) / np.ptp(fine, axis=0)
    assert (err < 0.005).all(), err


# ---------------------------------------------------------------------------- fast path
@pytest.mark.parametrize("params, h", [
    (VehicleParams(), 0.008),
    (VehicleParams(k_Rc=0.8), 0.008),
    (VehicleParams(V=70.0), 0.008),          # tau = 25.71 ms, not a multiple of dt
    (VehicleParams(V=300.0), 0.008),         # tau = 6 ms < h: several chunks per step
    (VehicleParams(), 0.0013),               # substeps of h/3
    (VehicleParams(cavitator_in_a11=False), 0.008),
])
def test_fast_paths_equal_straightforward_rk4(params, h):
    n = int(round(0.3 / h))
    useq = np.tile(trim_inputs(params), (n, 1))
    useq[: int(0.1 / h), 1] += np.radians(1.0)
    fast, slow = PlantSimulator(params), PlantSimulator(params, fast=False)
    xf, xs, cf = [], [], []
    for u in useq:
        fast.step(u, h)
        slow.step(u, h)
        xf.append(fast.x)
        xs.append(slow.x)
        cf.append(fast.outputs().contact)
    xf, xs = np.array(xf), np.array(xs)
    scale = np.ptp(xs, axis=0)
    assert (np.abs(xf - xs) <= 1e-9 * scale).all()
    assert fast.n_linear > 0 and fast.n_contact > 0 and any(cf)


# ---------------------------------------------------------------------------- outputs
def test_outputs_are_plain_and_finite(nominal):
    sim = PlantSimulator(nominal, x0=(0.2, 1.0, 0.01, 0.1))
    o = sim.outputs()
    assert isinstance(o, PlantOutputs)
    for f in dataclasses.fields(o):
        v = getattr(o, f.name)
        assert type(v) is (int if f.name == "contact" else float), f.name
        assert math.isfinite(v)
    assert (o.z_delayed, o.w_delayed, o.theta_delayed) == (0.2, 1.0, 0.01)
    assert (o.Rc, o.dRc) == (nominal.constants.Rc, nominal.constants.dRc)


def test_constant_prehistory(nominal):
    x0 = (0.2, 1.5, 0.01, 0.3)
    sim = PlantSimulator(nominal, x0=x0)
    u = trim_inputs(nominal)
    while sim.time + H <= nominal.tau:
        sim.step(u, H)
        assert sim.delayed() == list(x0[:3])
    sim.step(u, H)
    assert sim.delayed() != list(x0[:3])


def test_outputs_in_contact_consistent(nominal):
    xs, extra, sim = run_sim(nominal, kick_inputs(nominal, duration=0.1))
    o = sim.outputs()
    assert o.contact != 0
    lpv = -o.pi1 * (o.theta - o.theta_delayed + o.w_delayed / nominal.V) - o.pi3 * o.Delta
    assert lpv == pytest.approx(o.F_p, rel=1e-10)


# ---------------------------------------------------------------------------- state
def _trajectory(sim, useq):
    out = []
    for u in useq:
        sim.step(u, H)
        o = sim.outputs()
        out.append([*sim.x, o.F_p, o.pi1, o.pi3, o.z_delayed, o.w_delayed])
    return np.array(out)


@pytest.mark.parametrize("params", [VehicleParams(), VehicleParams(V=70.0)])
def test_state_roundtrip_replays_bit_exactly(params):
    useq = kick_inputs(params, duration=0.4)
    sim = PlantSimulator(params)
    _trajectory(sim, useq[:20])
    state = sim.get_state()
    first = _trajectory(sim, useq[20:])
    sim.set_state(state)  # rewind the same instance
    again = _trajectory(sim, useq[20:])
    other = PlantSimulator(params)  # a fresh instance, different buffer layout
    _trajectory(other, useq[:3])
    other.set_state(state)
    third = _trajectory(other, useq[20:])
    assert (first == again).all() and (first == third).all()
    assert other.get_state() == sim.get_state()


def test_state_includes_the_delay_buffer(nominal):
    useq = kick_inputs(nominal, duration=0.2)
    sim = PlantSimulator(nominal)
    _trajectory(sim, useq[:10])
    s1 = sim.get_state()
    T1, Y1, *_ = (a.copy() for a in sim.buffer.live())
    _trajectory(sim, useq[10:])
    sim.set_state(s1)
    T2, Y2, *_ = sim.buffer.live()
    n = len(T2)
    assert (T1[-n:] == T2).all() and (Y1[-n:] == Y2).all()
    assert T2[0] <= sim.time - nominal.tau - sim.dt  # the whole delay window is in the state


def test_reset_replays_from_the_start(nominal):
    useq = kick_inputs(nominal, duration=0.2)
    sim = PlantSimulator(nominal, x0=(0.1, 0.0, 0.0, 0.0))
    first = _trajectory(sim, useq)
    sim.reset()
    assert sim.time == 0.0 and (sim.x == [0.1, 0, 0, 0]).all()
    assert sim.get_state() == PlantSimulator(nominal, x0=(0.1, 0.0, 0.0, 0.0)).get_state()
    assert (_trajectory(sim, useq) == first).all()


def test_set_state_rejects_garbage(nominal):
    sim = PlantSimulator(nominal)
    sim.step(trim_inputs(nominal), H)
    good = sim.get_state()
    bad_nan = bytearray(good)
    bad_nan[-8:] = np.array([np.nan]).tobytes()
    cases = [b"", b"garbage" * 10, good[:-8], good + b"\0" * 8, bytes(bad_nan),
             b"X" + good[1:], "not bytes"]
    for b in cases:
        with pytest.raises(StateError):
            sim.set_state(b)  # type: ignore[arg-type]
    assert sim.get_state() == good
    other = PlantSimulator(VehicleParams(k_Rc=0.8))
    with pytest.raises(PlantError, match="k_Rc"):
        other.set_state(good)


@pytest.mark.parametrize("params", [VehicleParams(), VehicleParams(V=70.0)])
def test_delayed_output_matches_generic_interpolation(params):
    sim = PlantSimulator(params)
    for u in kick_inputs(params, duration=0.2):
        sim.step(u, H)
        generic = sim.buffer.value(sim.time - params.tau)
        np.testing.assert_allclose(sim.delayed(), generic, rtol=1e-12, atol=1e-14)
