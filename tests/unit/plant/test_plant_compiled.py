"""The compiled contact-free chunk (``scv_plant/_kernels.c``) gives its numpy form's numbers bit
for bit (issue 15).

The kernel is compared with :func:`scv_plant.compiled.linear_chunk_numpy` (the reference the
plant runs when the library is not built) on random cases chosen to reach every branch (a whole
chunk written, contact from a substep inside the chunk and from its first, uniform window and
interpolated history, a chunk inside the step and the step's last, NaN and inf states), then
whole trajectories are run with and without the library (contact, odd and multi-chunk
communication steps, a substep that does not divide tau, the start-up history, a non-finite
step): every state byte and output must be identical. The library is compiled from the current
source into a temporary folder, so a stale build next to the sources cannot hide a change.
"""
from __future__ import annotations

import hashlib

import numpy as np
import pytest

from scv_plant import PlantError, PlantSimulator, VehicleParams, compiled, trim_inputs
from scv_plant.kernels import LinearChunk
from support import HAVE_CC, assert_bad_libraries_ignored, float_bits, fresh_library

pytestmark = pytest.mark.skipif(not HAVE_CC, reason="no C compiler: the plant runs its numpy form")
_bits = float_bits


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return fresh_library(compiled, tmp_path_factory.mktemp("kernels"))


def _case(rng, p: VehicleParams, lc: LinearChunk):
    """A random buffer, window start, state and history form for chunk ``lc``."""
    m, nw = lc.m, lc.window.nw
    e = nw + int(rng.integers(0, 5))
    cap = e + m + 3
    T = rng.standard_normal(cap)
    H = rng.standard_normal((cap, 9)) * 0.02
    i0 = e - 1 - lc.window.lo + int(rng.integers(0, 2))
    i0 = max(0, min(i0, e - nw))
    x = rng.standard_normal(4) * np.array([0.03, 0.5, 0.01, 0.3]) * rng.choice([0.1, 1.0, 3.0])
    io = np.zeros(13)
    io[0:4] = x
    io[4:6] = rng.standard_normal(2) * 5.0
    io[6], io[7] = 1.25, 1.25 + 0.3
    zd = None
    if rng.random() < 0.3:
        zd = rng.standard_normal(4 * m + 1) * 0.02
    return io, T, H, e, i0, zd


def _run_both(lib, lc, io, T, H, e, i0, zd, inner, n_rest, offsets):
    a = (io.copy(), T.copy(), H.copy())
    b = (io.copy(), T.copy(), H.copy())
    ka = compiled.linear_chunk_numpy(lc, lc.limit, a[0], offsets, n_rest, zd, a[1], a[2], e, i0,
                                     inner)
    ctx = compiled.ChunkContext.of(lc, lc.limit)
    kb = lib.scv_linear_chunk(ctx, compiled.address(b[0]), compiled.address(offsets), n_rest,
                              None if zd is None else compiled.address(zd),
                              compiled.address(b[1]), compiled.address(b[2]), e, i0, inner)
    return ka, kb, a, b


def test_the_chunk_matches_the_numpy_form(lib):
    rng = np.random.default_rng(15)
    seen = {"whole": 0, "inside": 0, "first": 0, "nan": 0, "interp": 0, "inner": 0, "last": 0}
    for trial in range(1500):
        p = VehicleParams(k_Rc=float(rng.choice([0.8, 1.0, 1.2])))
        dt = float(rng.choice([0.0005, 0.0007, 0.0003]))
        m = int(rng.integers(1, min(49, int(p.tau / dt) + 1)))
        lc = LinearChunk(p.constants, m, dt, p.tau)
        io, T, H, e, i0, zd = _case(rng, p, lc)
        if trial % 40 == 0:
            io[int(rng.integers(4))] = rng.choice([np.nan, np.inf, -np.inf])
            seen["nan"] += 1
        inner = bool(rng.random() < 0.5)
        n_rest = m + int(rng.integers(0, 2))
        offsets = dt * np.arange(1, n_rest + 1, dtype=float)
        ka, kb, a, b = _run_both(lib, lc, io, T, H, e, i0, zd, inner, n_rest, offsets)
        assert ka == kb, trial
        for u, v in zip(a, b):
            assert np.array_equal(_bits(u), _bits(v)), trial
        seen["whole" if ka == m else "inside" if ka else "first"] += 1
        seen["interp"] += zd is not None
        seen["inner"] += inner
        seen["last"] += n_rest == m and ka == m
    assert min(seen.values()) >= 10, seen


def _trajectory_digest(monkeypatch, lib) -> str:
    """Every state byte and output along trajectories that reach every path of the step."""
    monkeypatch.setattr(compiled, "LIB", lib)
    h = hashlib.sha256()
    rng = np.random.default_rng(3)

    def feed(sim, seq, step):
        for u in seq:
            try:
                sim.step(u, step)
            except PlantError:
                h.update(b"PlantError")
            h.update(sim.get_state() + repr(sim.output_values()).encode())

    contact = 0
    for k_Rc in (0.8, 1.0):
        p = VehicleParams(k_Rc=k_Rc)
        ut = trim_inputs(p)
        for step in (0.008, 0.0075, 0.03):      # one chunk, odd substeps, several chunks
            sim = PlantSimulator(p)
            feed(sim, [(ut[0], ut[1] + (np.radians(1.0) if k < 12 else 0.0))
                       for k in range(40)], step)
            contact += sim.n_contact
            sim = PlantSimulator(p, x0=(0.0, 1.0, 0.0, 0.0))
            for _ in range(60):                  # a crude feedback with noise
                x = sim.x
                feed(sim, [(ut[0] - 0.05 * x[1] - 0.3 * x[3] + 0.01 * rng.standard_normal(),
                            ut[1] + 0.02 * x[1] - 0.1 * x[3])], step)
        feed(PlantSimulator(p, dt=0.0007), [(ut[0], ut[1] + 0.02)] * 30, 0.008)  # dt !| tau
    sim = PlantSimulator(VehicleParams(), x0=(0.0, 1e300, 0.0, 1e300))
    feed(sim, [(0.0, 0.0)] * 2, 0.008)           # overflows: PlantError, state kept
    assert contact > 0
    return h.hexdigest()


def test_the_plant_is_bit_identical_with_and_without_the_library(lib, monkeypatch):
    assert _trajectory_digest(monkeypatch, lib) == _trajectory_digest(monkeypatch, None)


def test_a_missing_foreign_or_stale_library_is_ignored(tmp_path):
    assert_bad_libraries_ignored(compiled, "scv_plant_kernels_hash", tmp_path)
