"""Augmented-state modes: stored certificates, nesting, closed-loop containment, fallback, files.

The certificate checks rebuild every LMI of docs/augmented.md from the matrices stored in the
shipped design files (``fmu_controller/scv_qmm/data/augmented_*.npz``) with plain numpy, not
with the design code's own check, and compare the stored vertex models with the controller's
own discretisation. The closed loops run on the plant core ``scv_plant`` and recompute the
augmented deviation ``xi`` from the plant's states, independently of the controller.
"""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from qmm_harness import closed_loop, make_plant
from qmm_harness import worst_set_lmi as _worst_lmi
from support import load_tool
from scv_qmm import ControllerSettings, from_settings, SettingsError, Status
from scv_qmm import augmented as aug
from scv_qmm.model import DesignModel
from scv_qmm.polytope import Polytope

scv_plant = pytest.importorskip("scv_plant")

TS = 0.008
TOL = 1e-7           # normalised smallest eigenvalue tolerance (stored sets pass with >= 0)
U20 = np.deg2rad(20.0)
DESIGN_FILES = sorted(p for p in aug.DATA_DIR.glob("augmented_*.npz")
                      if "_lat" not in p.stem)   # latency-1 sets: test_qmm_latency.py
POLYTOPES = [p.stem.split("_", 1)[1] for p in DESIGN_FILES]


def _augmented(Phi, Gd, G):
    """``A_a, B_a`` of one vertex, written out again (16 states, delay 3)."""
    n = 16
    A, B = np.zeros((n, n)), np.zeros((n, 2))
    A[:4, :4], A[:4, 12:], B[:4] = Phi, Gd, G
    for i in range(3):
        A[4 * (i + 1):4 * (i + 2), 4 * i:4 * (i + 1)] = np.eye(4)
    return A, B


@pytest.fixture(scope="module", params=POLYTOPES)
def design(request):
    return request.param, aug.load_design(aug.design_path(request.param))


def test_both_vertex_sets_are_shipped():
    assert set(POLYTOPES) >= {"box", "hull"}, POLYTOPES


def test_every_stored_set_passes_its_lmis(design):
    name, des = design
    models = [_augmented(des.Phi[i], des.Gd[i], des.G[i]) for i in range(len(des.vertices))]
    assert des.Q.shape[0] >= 2
    for j in range(des.Q.shape[0]):
        Q, Y, X = des.Q[j], des.Y[j], des.X[j]
        np.testing.assert_allclose(des.P[j] @ Q, np.eye(16), atol=1e-6)
        np.testing.assert_allclose(des.F[j] @ Q, Y, rtol=1e-6, atol=1e-9 * np.abs(Y).max())
        assert des.rho[j] == pytest.approx(math.exp(-TS / des.tau_c[j]), rel=1e-12)
        worst = _worst_lmi(Q, Y, X, des.rho[j], models, des.margins)
        assert worst >= -TOL, (name, j, worst)
        # ... and the check can fail: no feedback (the vehicle is open-loop unstable)
        assert _worst_lmi(Q, 0 * Y, X, des.rho[j], models, des.margins) < -1e-3


def test_stored_models_are_the_controllers_design_model(design):
    """The certificate is about the controller's own vertex models and input margins."""
    name, des = design
    s = ControllerSettings(polytope=name, mode="exact")
    model = DesignModel()
    poly = Polytope(name, model, s.Ts)
    np.testing.assert_allclose(des.vertices, poly.vertices)
    for i, v in enumerate(poly.models):
        for a, b in ((des.Phi[i], v.Phi), (des.Gd[i], v.Gd), (des.G[i], v.G)):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(des.margins, s.u_max_vec - np.abs(model.u_trim), rtol=1e-12)


def test_sets_are_nested_and_interpolation_stays_certified(design):
    name, des = design
    models = [_augmented(des.Phi[i], des.Gd[i], des.G[i]) for i in range(len(des.vertices))]
    assert np.all(np.diff(des.tau_c) < 0)                      # faster decay inward
    for j in range(des.Q.shape[0] - 1):
        L = np.linalg.cholesky(des.Q[j])
        Li = np.linalg.inv(L)
        lam = np.linalg.eigvalsh(Li @ des.Q[j + 1] @ Li.T)     # Q_{j+1} <= Q_j
        assert lam[-1] <= 1.0 + 1e-9, (name, j, lam[-1])
        for mu in (0.1, 0.5, 0.9):                             # the segment used online
            Qm, Ym, Xm = (mu * des.Q[j] + (1 - mu) * des.Q[j + 1],
                          mu * des.Y[j] + (1 - mu) * des.Y[j + 1],
                          mu * des.X[j] + (1 - mu) * des.X[j + 1])
            assert _worst_lmi(Qm, Ym, Xm, des.rho[j], models, des.margins) >= -TOL


def _member(des, level: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Q, Y)`` of the member ``level`` (``j + 1 - mu``) of the stored sequence."""
    N = des.Q.shape[0]
    if level >= N - 1:
        return des.Q[-1], des.Y[-1]
    j = int(math.floor(level))
    mu = j + 1 - level
    return (des.Q[j + 1] + mu * (des.Q[j] - des.Q[j + 1]),
            des.Y[j + 1] + mu * (des.Y[j] - des.Y[j + 1]))


def _run(polytope: str, k_Rc: float, x0, z_ref: float, T: float):
    ctl = from_settings(ControllerSettings(mode="augmented", reference="raw", polytope=polytope))
    run = closed_loop(ctl, make_plant(k_Rc, x0), z_ref, T)
    return ctl, run.x, run.u, run.aug_level, run.status, run.contact


CASES = [(k, x0, z) for x0, z in (((0, 0, 0, 0), 1.0), ((0, 1.0, 0, 0), 0.0))
         for k in (1.0, 0.8, 1.2)]


@pytest.mark.parametrize("k_Rc, x0, z_ref", CASES,
                         ids=[f"{c}-krc{k}" for c in ("step", "tailslap") for k in (10, 8, 12)])
@pytest.mark.parametrize("polytope", POLYTOPES)
def test_selected_set_contains_the_state_at_every_sample(polytope, k_Rc, x0, z_ref):
    """Raw 1 m step / w0 = 1 m/s: certified at every sample by a member that holds xi."""
    ctl, X, U, lev, st, con = _run(polytope, k_Rc, x0, z_ref, T=3.0)
    des = ctl.backup.design
    N = des.Q.shape[0]
    assert np.all(st == Status.CERTIFIED), np.unique(st, return_counts=True)
    assert np.all((lev >= 0) & (lev <= N - 1))
    x_r = np.array([z_ref, 0.0, 0.0, 0.0])
    u_trim = ctl.model.u_trim
    for k in range(X.shape[0]):
        xi = np.concatenate([X[max(k - i, 0)] - x_r for i in range(4)])
        Q, Y = _member(des, lev[k])
        v = float(xi @ np.linalg.solve(Q, xi))
        assert v <= 1.0 + 1e-9, (k, lev[k], v)
        if lev[k] < N - 1:                      # the smallest member: xi on its boundary
            assert v >= 1.0 - 1e-6, (k, lev[k], v)
        np.testing.assert_allclose(U[k], u_trim + Y @ np.linalg.solve(Q, xi), atol=1e-9)
    assert np.all(np.diff(lev) >= -1e-9)       # the level only moves inward
    assert lev[-1] == N - 1
    assert np.all(np.abs(U) <= U20 + 1e-12)
    assert np.all(con == 0)                     # no planing contact
    assert abs(X[-1, 0] - z_ref) < 5e-3 and abs(X[-1, 1]) < 0.02


@pytest.mark.parametrize("fallback", ["last_gain", "trim"])
def test_state_outside_all_sets_takes_the_documented_fallback(fallback):
    ctl = from_settings(ControllerSettings(mode="augmented", reference="raw", fallback=fallback))
    assert ctl.solver is None and ctl.backup is not None
    r = ctl.step(0.0, [0.0, 0.0, 0.0, 0.0], 10.0)          # 10 m depth error at rest
    assert r.status == Status.FALLBACK_INFEASIBLE and r.used_fallback
    assert r.aug_level == -1.0 and "outside the augmented sets" in r.detail
    xi = np.tile([-10.0, 0.0, 0.0, 0.0], 4)
    assert xi @ ctl.backup.design.P[0] @ xi > 1.0                   # really outside the outermost set
    u_trim, u_max = ctl.model.u_trim, ctl.u_max
    want = u_trim + ctl.backup.design.F[0] @ xi if fallback == "last_gain" else u_trim
    np.testing.assert_allclose(r.u, np.clip(want, -u_max, u_max), atol=1e-12)
    # back inside once the delayed samples (part of xi) are inside too: certified again
    later = [ctl.step(k * TS, [9.9, 0.0, 0.0, 0.0], 10.0) for k in range(1, 5)]
    assert [r.status for r in later[:3]] == [Status.FALLBACK_INFEASIBLE] * 3
    assert later[3].status == Status.CERTIFIED and later[3].aug_level >= 0


def _contracts(des, xi, u_dev, level) -> bool:
    """All vertex successors of ``xi`` under ``u_dev`` in ``rho E(level)`` (recomputed here)."""
    Q, _ = _member(des, level)
    rho = des.rho[min(int(math.floor(level)), des.Q.shape[0] - 1)]
    for i in range(len(des.vertices)):
        A, B = _augmented(des.Phi[i], des.Gd[i], des.G[i])
        nxt = A @ xi + B @ u_dev
        if nxt @ np.linalg.solve(Q, nxt) > rho**2 * (1 + 1e-9):
            return False
    return True


def test_exact_augmented_uses_the_sets_when_the_lk_step_fails():
    """Raw 1 m step: the LK problem is infeasible, the augmented set certifies the sample."""
    ctl = from_settings(ControllerSettings(mode="exact_augmented", reference="raw"))
    assert ctl.solver is not None and ctl.backup is not None
    r = ctl.step(0.0, [0.0, 0.0, 0.0, 0.0], 1.0)
    assert r.status == Status.CERTIFIED and r.aug_level >= 0 and "LK:" in r.detail
    assert r.gamma == 0.0                                    # LK command not applied
    xi = np.tile([-1.0, 0.0, 0.0, 0.0], 4)
    Q, Y = _member(ctl.backup.design, r.aug_level)
    np.testing.assert_allclose(r.u, ctl.model.u_trim + Y @ np.linalg.solve(Q, xi), atol=1e-9)
    far = ctl.step(TS, [-9.0, 0.0, 0.0, 0.0], 1.0)          # outside: LK fallback status kept
    assert far.status in (Status.FALLBACK_INFEASIBLE, Status.FALLBACK_UNCERTIFIED)
    assert far.aug_level == -1.0


@pytest.mark.slow
def test_exact_augmented_closed_loop_contracts_at_every_sample():
    """Raw 1 m step, 0.6 s: every command (LK or augmented) contracts the selected member."""
    ctl = from_settings(ControllerSettings(mode="exact_augmented", reference="raw"))
    plant = scv_plant.PlantSimulator(scv_plant.VehicleParams(), x0=(0, 0, 0, 0), dt=0.0005)
    xs = []
    for k in range(75):
        xs.insert(0, np.array(plant.x))
        r = ctl.step(k * TS, xs[0], 1.0)
        assert r.status == Status.CERTIFIED and r.aug_level >= 0, (k, r.detail)
        xi = np.concatenate([xs[min(i, len(xs) - 1)] - [1.0, 0, 0, 0] for i in range(4)])
        assert _contracts(ctl.backup.design, xi, r.u - ctl.model.u_trim, r.aug_level), k
        plant.step(u=(float(r.u[0]), float(r.u[1])), h=TS)
    assert plant.x[0] > 0.3                                  # moving to the new depth


def test_exact_augmented_keeps_a_contracting_lk_step():
    """Near the reference the LK step is feasible and contracts the member: it is applied."""
    ctl = from_settings(ControllerSettings(mode="exact_augmented", reference="raw"))
    r = ctl.step(0.0, [1.0 - 1e-3, 0.0, 0.0, 0.0], 1.0)    # 1 mm: LK certified
    xi = np.tile([-1e-3, 0.0, 0.0, 0.0], 4)
    assert r.status == Status.CERTIFIED and r.aug_level >= 0
    assert r.gamma > 0 and "contracts augmented level" in r.detail    # the LK command
    u_dev = r.u - ctl.model.u_trim
    assert _contracts(ctl.backup.design, xi, u_dev, r.aug_level)
    # the check itself can fail: the opposite command expands the set
    assert not _contracts(ctl.backup.design, xi, -50 * u_dev - 1e-2, r.aug_level)


def test_exact_augmented_replaces_a_non_contracting_lk_step(monkeypatch):
    """A certified LK command that does not contract the member is replaced by the set's law."""
    ctl = from_settings(ControllerSettings(mode="exact_augmented", reference="raw"))
    sets = ctl.backup.sets
    monkeypatch.setattr(sets, "select_contracts", lambda xi, a, du: (sets.select(xi, a), False))
    r = ctl.step(0.0, [1.0 - 1e-3, 0.0, 0.0, 0.0], 1.0)
    xi = np.tile([-1e-3, 0.0, 0.0, 0.0], 4)
    assert r.status == Status.CERTIFIED and r.aug_level >= 0 and r.gamma == 0.0
    assert "does not contract" in r.detail
    Q, Y = _member(ctl.backup.design, r.aug_level)
    np.testing.assert_allclose(r.u - ctl.model.u_trim, Y @ np.linalg.solve(Q, xi), atol=1e-12)


@pytest.fixture
def data_dir(tmp_path, monkeypatch):
    """A private copy of the design folder, used by the controller instead of the package's."""
    for p in DESIGN_FILES:
        shutil.copy(p, tmp_path / p.name)
    monkeypatch.setattr(aug, "DATA_DIR", tmp_path)
    return tmp_path


def _rewrite(path: Path, **changes) -> None:
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays.pop("meta")))
    for k, v in changes.items():
        if k == "meta":
            meta.update(v)
        else:
            arrays[k] = v(arrays[k])
    np.savez(path, meta=np.array(json.dumps(meta)), **arrays)


def test_missing_design_file_is_a_clear_error(data_dir):
    (data_dir / "augmented_box.npz").unlink()
    with pytest.raises(SettingsError, match=r"no stored augmented design for polytope 'box'"
                                            r".*design_augmented\.py --polytope box"):
        from_settings(ControllerSettings(mode="augmented", polytope="box"))


@pytest.mark.parametrize("content", [b"", b"not a design file" * 10, "truncated"])
def test_corrupt_design_file_is_a_clear_error(data_dir, content):
    path = data_dir / "augmented_box.npz"
    if content == "truncated":
        content = path.read_bytes()[:2000]
    path.write_bytes(content)
    with pytest.raises(SettingsError, match=r"unusable design file augmented_box\.npz.*"
                                            r"regenerate it"):
        from_settings(ControllerSettings(mode="augmented", polytope="box"))


def test_wrong_version_is_a_clear_error(data_dir):
    _rewrite(data_dir / "augmented_box.npz", meta={"version": aug.VERSION + 1})
    with pytest.raises(SettingsError, match=rf"version {aug.VERSION + 1}, expected "
                                            rf"'scv_qmm.augmented' version {aug.VERSION}"):
        from_settings(ControllerSettings(mode="augmented", polytope="box"))


def test_design_for_other_settings_is_refused():
    with pytest.raises(SettingsError, match=r"made for other settings: V \(design 75.0, "
                                            r"settings 80.0\)"):
        from_settings(ControllerSettings(mode="augmented", V=80.0))


def test_tampered_set_fails_the_load_check(data_dir):
    _rewrite(data_dir / "augmented_box.npz", F=lambda F: 3.0 * F)
    with pytest.raises(SettingsError, match=r"stored set 0 of augmented_box\.npz fails its "
                                            r"eigenvalue check"):
        from_settings(ControllerSettings(mode="augmented", polytope="box"))


def test_state_round_trip_replays_bit_exactly():
    """get_state, continue; set_state (same and fresh instance), replay: identical outputs."""
    ctl = from_settings(ControllerSettings(mode="augmented", reference="raw"))
    plant = scv_plant.PlantSimulator(scv_plant.VehicleParams(), x0=(0, 0.5, 0, 0), dt=0.0005)
    for k in range(40):
        r = ctl.step(k * TS, plant.x, 1.0)
        plant.step(u=(float(r.u[0]), float(r.u[1])), h=TS)
    blob, xs, first = ctl.get_state(), [], []
    for k in range(40, 80):
        xs.append(np.array(plant.x))
        first.append(ctl.step(k * TS, xs[-1], 1.0))
        plant.step(u=(float(first[-1].u[0]), float(first[-1].u[1])), h=TS)
    fresh = from_settings(ControllerSettings(mode="augmented", reference="raw"))
    for target in (ctl, fresh):
        target.set_state(blob)
        replay = [target.step((40 + i) * TS, x, 1.0) for i, x in enumerate(xs)]
        for a, b in zip(first, replay):
            assert a.u.tobytes() == b.u.tobytes()
            assert (a.aug_level, a.status, a.detail) == (b.aug_level, b.status, b.detail)
    assert len({r.aug_level for r in first}) > 1          # the level moved during the replay
    with pytest.raises(SettingsError, match="controller state"):
        fresh.set_state(b"garbage")


def _tool():
    return load_tool("fmu_controller/tools/design_augmented.py")


def _doc_region_tables() -> dict[str, list[tuple[float, float, float]]]:
    """``(tau_c, depth radius, w0 radius)`` rows of the nested-set tables in docs/augmented.md."""
    text = (Path(__file__).resolve().parents[3] / "docs" / "augmented.md").read_text()
    tables, name = {}, None
    for line in text.splitlines():
        if line.startswith("**Paper's box"):
            name = "box"
        elif line.startswith("**Hull"):
            name = "hull"
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if name and len(cells) == 6 and cells[0].isdigit():
            tables.setdefault(name, []).append(tuple(float(cells[k]) for k in (1, 3, 4)))
    return tables


def test_design_command_prints_the_region_table_recorded_in_the_docs(capsys):
    """The command's table of the shipped designs is the one docs/augmented.md records."""
    assert _tool().main(["--check"]) == 0
    out = capsys.readouterr().out
    docs = _doc_region_tables()
    for name in POLYTOPES:
        section = out.split(f"polytope {name!r}")[1].split("polytope ")[0]
        printed = [tuple(float(v) for v in line.split()[1:4]) for line in section.splitlines()
                   if line.strip()[:1].isdigit() and len(line.split()) == 5]
        assert printed and len(printed) == len(docs[name]), (name, printed)
        for got, want in zip(printed, docs[name]):
            assert got == pytest.approx(want, abs=6e-5), (name, got, want)
        assert "largest radii per decay" in out


def test_design_inputs_are_validated():
    from scv_qmm.augmented_design import DesignInputs, design
    bad = DesignInputs(decays=(1.0, 2.0), shape=(1.0, -1.0), backoff=0.9, refine=-1)
    probs = bad.problems()
    assert [p.split(":")[0] for p in probs] == ["decays", "shape", "refine", "backoff"], probs
    with pytest.raises(ValueError, match="invalid design inputs: decays"):
        design(bad)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:Solution may be inaccurate")
def test_design_of_one_set_passes_the_independent_check():
    """One outer set of the box at tau_c = 5 s from scratch (about 30 s): certified, >= 1 m."""
    from scv_qmm.augmented_design import DesignInputs, design
    des = design(DesignInputs(settings=ControllerSettings(polytope="box", mode="exact"),
                              decays=(5.0,), refine=0), log=lambda m: None)
    models = [_augmented(des.Phi[i], des.Gd[i], des.G[i]) for i in range(len(des.vertices))]
    assert _worst_lmi(des.Q[0], des.Y[0], des.X[0], des.rho[0], models, des.margins) >= -TOL
    vz = np.tile([1.0, 0, 0, 0], 4)
    assert 1 / np.sqrt(vz @ des.P[0] @ vz) > 1.0           # a metre, not millimetres
    assert des.meta["inputs"]["decays"] == [5.0] and des.meta["inputs"]["polytope"] == "box"


def _loop(mode: str, x0, z_ref: float, T: float, k_Rc: float = 1.0):
    ctl = from_settings(ControllerSettings(mode=mode))          # default quintic reference
    run = closed_loop(ctl, make_plant(k_Rc, x0), z_ref, T, z_limit=5.0)
    return ctl, run.x, run.results


def test_realtime_augmented_is_the_realtime_step_backed_by_the_sets():
    ctl = from_settings(ControllerSettings(mode="realtime_augmented"))
    assert ctl.solver is not None and ctl.backup is not None
    assert ctl.solver.name == "realtime"                   # no cvxpy solve online


@pytest.mark.slow
def test_realtime_augmented_recovers_where_the_plain_lk_fallback_diverges():
    """1 m step from w0 = 1 m/s: realtime (LK fallback = saturated last gain) diverges; the
    sets certify the recovery and the nominal manoeuvre is that of the realtime mode."""
    _, Xr, rr = _loop("realtime", (0, 1.0, 0, 0), 1.0, 2.0)
    assert abs(Xr[-1, 0]) > 4.0                              # diverged (stopped at |z| > 5 m)
    assert sum(r.status != Status.CERTIFIED for r in rr) > 0.9 * len(rr)
    ctl, X, res = _loop("realtime_augmented", (0, 1.0, 0, 0), 1.0, 3.0)
    st = np.array([r.status for r in res])
    lev = np.array([r.aug_level for r in res])
    first_in = int(np.argmax(lev >= 0))
    assert lev[first_in] >= 0 and first_in < 20              # inside the sets within 0.16 s
    assert np.all(st[first_in:] == Status.CERTIFIED)
    assert np.all(np.abs([r.u for r in res]) <= ctl.u_max + 1e-12)
    assert abs(X[-1, 0] - 1.0) < 0.02 and abs(X[-1, 1]) < 0.02
    # nominal step: the same trajectory as the realtime mode (LK commands contract the sets)
    _, Xa, ra = _loop("realtime_augmented", (0, 0, 0, 0), 1.0, 1.5)
    _, Xb, rb = _loop("realtime", (0, 0, 0, 0), 1.0, 1.5)
    assert all(r.status == Status.CERTIFIED for r in ra + rb)
    assert np.max(np.abs(Xa[:, 0] - Xb[:, 0])) <= 0.02 * 1.0


def test_margin_scale_follows_every_change_of_the_tail(design):
    """``NestedSets.scale`` keeps the last tail's scale: a changed tail, the same array
    changed in place, -0.0 and NaN must give what ``min(1, min(tail / margins))`` gives."""
    from scv_qmm.augmented_sets import NestedSets
    sets = NestedSets(design[1])
    m = np.asarray(sets.margins, dtype=float)

    def want(tail):
        with np.errstate(all="ignore"):
            r = np.asarray(tail, dtype=float) / m
        return 1.0 if np.isnan(r).any() else float(min(1.0, r.min()))

    tail = np.array(m * 0.5)
    seq = [tail, tail, m * 2.0, m * 0.25, [0.1 * m[0], 0.2 * m[1]], (m * 0.25).tolist()]
    for t in seq:
        assert sets.scale(t) == want(t)
    tail[0] = 0.1 * m[0]                      # the same array object, changed in place
    assert sets.scale(tail) == want(tail) == pytest.approx(0.1)
    for t in ([0.0, m[1]], [-0.0, m[1]], [np.nan, m[1]], [0.0, m[1]]):
        got = sets.scale(t)
        assert got == want(t) and math.copysign(1.0, got) == math.copysign(1.0, want(t))
