"""Offline design of the nested augmented-state ellipsoids (cvxpy + Clarabel, ~10 s per set).

Run by ``fmu_controller/tools/design_augmented.py``, never at controller instantiation. For a
vertex set, the deviation input margins ``m = u_max - |u_trim|`` and a decreasing sequence of
decay time constants ``tau_c,0 > tau_c,1 > ...`` the set ``j`` solves (see
:mod:`scv_qmm.augmented` for the LMIs)::

    minimise tau  s.t.  decay LMI at every vertex with rho_j = exp(-Ts / tau_c,j),
                        input LMI, X_cc <= m_c^2,
                        [[tau, v_k'], [v_k, Q]] >= 0  for v_z = [e_z; e_z; e_z; e_z] / l_z and
                                                          v_w = [e_w; e_w; e_w; e_w] / l_w,
                        Q <= Q_{j-1}                                      (nesting, j > 0)

i.e. the largest ellipsoid containing a depth offset at rest of ``l_z r`` and a vertical
velocity (constant pre-history) of ``l_w r``, ``r = tau^-1/2``, jointly. Numerics (spec): stage 1
in states scaled by ``diag(100, 10, 1000, 100)`` per delayed block (for a nested set first in
the coordinates where the previous set's ``Q`` is the identity: the nesting constraint fails
to solve in the scaled ones), refined up to ``REFINE`` times in the coordinates of its own
result while ``tau`` still improves; stage 2 re-solves in the
coordinates where the stage-1 ``Q`` is the identity, with ``tau <= (1 + backoff) tau_1``
(2 % back-off) and maximises a common margin ``t`` (every LMI ``>= t I`` there); the result is
accepted only if the eigenvalue check of :func:`~scv_qmm.augmented.set_eigs`, the ``(Q, Y, X)``
form and the nesting pass with non-negative smallest eigenvalues. Otherwise the back-off is
increased (x2.5, x5) and, failing that, the sequence stops at the last accepted set.

References
----------
.. [1] Z. Wan, M. V. Kothare, "An efficient off-line formulation of robust model predictive
   control using linear matrix inequalities", Automatica 39 (2003).
.. [2] M. V. Kothare, V. Balakrishnan, M. Morari, Automatica 32 (1996).
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import cvxpy as cp
import numpy as np

from .augmented import AugmentedDesign, MODEL_FIELDS, augment, nesting_margin, set_eigs
from .certificate import normalised_min_eig
from .model import DesignModel
from .polytope import Polytope
from .settings import ControllerSettings

__all__ = ["DesignInputs", "design", "max_radius", "q_form_eigs", "DEFAULT_DECAYS"]

DEFAULT_DECAYS = (5.0, 2.0, 1.0, 0.7, 0.5, 0.35, 0.25, 0.18, 0.13, 0.1, 0.08)
"""Decay time constants of the shipped sets [s], outermost first."""
REFINE = 2
"""Stage-1 refinements per set (re-solves in the stage-1 solution's own coordinates)."""
U_SCALING = 10.0
"""Stage-1 scaling of the ``u(k-1)`` entries of the latency-1 state [1/rad]."""
CLARABEL = {"chordal_decomposition_enable": False, "max_iter": 200}
"""Clarabel options (measured: 5-8 s per solve instead of 8-11 s with chordal decomposition)."""


@dataclass(frozen=True)
class DesignInputs:
    """Inputs of one offline design (stored in the design file's ``meta["inputs"]``).

    Attributes
    ----------
    settings : ControllerSettings
        Model parameters, ``Ts``, ``u_max`` and ``polytope`` (other fields are unused).
    decays : tuple of float
        Decay time constants ``tau_c`` [s], strictly decreasing (outermost set first).
    shape : tuple of float
        ``(l_z [m], l_w [m/s])``: relative size of the depth and velocity directions.
    scaling : tuple of float
        Stage-1 state scaling per delayed block [1/m, s/m, 1/rad, s/rad].
    backoff : float
        Relative back-off of ``tau`` in stage 2 [-].
    refine : int
        Stage-1 refinements in the coordinates of the previous stage-1 result [-].
    latency : int
        Command latency the sets are certified for [samples]: 0 (the command acts in the
        sample of its measurement) or 1 (one sample later; the state carries ``u(k-1)``).
    """

    settings: ControllerSettings = field(default_factory=ControllerSettings)
    decays: tuple = DEFAULT_DECAYS
    shape: tuple = (1.0, 1.0)
    scaling: tuple = (100.0, 10.0, 1000.0, 100.0)
    backoff: float = 0.02
    refine: int = REFINE
    latency: int = 0

    def to_json(self) -> dict:
        """JSON-able record: the design-relevant settings plus the design options."""
        s = self.settings
        rec = {k: getattr(s, k) for k in MODEL_FIELDS + ("Ts", "g", "polytope")}
        rec["u_max"] = [float(v) for v in s.u_max_vec]
        rec["delay"] = s.delay
        rec.update({k: v for k, v in asdict(self).items() if k != "settings"})
        rec["decays"], rec["shape"] = list(self.decays), list(self.shape)
        rec["scaling"] = list(self.scaling)
        return rec

    def problems(self) -> list[str]:
        """Every problem with these inputs (empty when valid)."""
        out = [f"settings.{p}" for p in self.settings.problems()]
        dec = np.asarray(self.decays, dtype=float)
        if dec.ndim != 1 or dec.size < 1 or not np.all(dec > 0) or np.any(np.diff(dec) >= 0):
            out.append(f"decays: must be positive and strictly decreasing, got {self.decays!r}")
        if len(self.shape) != 2 or min(self.shape) <= 0:
            out.append(f"shape: must be two positive numbers, got {self.shape!r}")
        if not isinstance(self.refine, int) or not 0 <= self.refine <= 10:
            out.append(f"refine: must be an integer in 0..10, got {self.refine!r}")
        if not 0 < self.backoff < 0.5:
            out.append(f"backoff: must be in (0, 0.5), got {self.backoff!r}")
        if self.latency not in (0, 1):
            out.append(f"latency: must be 0 or 1 samples, got {self.latency!r}")
        return out


def _vertices(s: ControllerSettings) -> tuple[DesignModel, Polytope]:
    model = DesignModel.of(s.vehicle)
    return model, Polytope(s.polytope, model, s.Ts)


def q_form_eigs(Q: np.ndarray, Y: np.ndarray, X: np.ndarray, rho: float, models: list[tuple],
                margins: np.ndarray) -> dict:
    """Normalised smallest eigenvalues of the ``(Q, Y, X)`` LMIs (decay, input) and bounds."""
    out = {"Q": normalised_min_eig(Q)}
    for i, (A, B) in enumerate(models):
        M = A @ Q + B @ Y
        out[f"decay.{i}"] = normalised_min_eig(np.block([[rho**2 * Q, M.T], [M, Q]]))
    out["input"] = normalised_min_eig(np.block([[X, Y], [Y.T, Q]]))
    out["X"] = float(np.min(margins**2 - np.diag(X)) / np.min(margins**2))
    return out


def _solve(models, margins, rho, dirs, Q_prev, T, stage2=None):
    """One SDP in coordinates ``xi = T zeta``; returns ``(Q, Y, X, tau, t, status, time)``.

    ``stage2=None``: minimise ``tau``. ``stage2=tau_max``: ``tau <= tau_max``, maximise the
    common margin ``t`` (decay, input and nesting LMIs ``>= t I``, input scaled by ``m^2``).
    """
    Ti = np.linalg.inv(T)
    n = T.shape[0]
    Q = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((2, n))
    X = cp.Variable((2, 2), symmetric=True)
    tau, t = cp.Variable(), cp.Variable()
    marg = 0.0 if stage2 is None else t
    cons = []
    for A, B in models:
        M = (Ti @ A @ T) @ Q + (Ti @ B) @ Y
        cons.append(cp.bmat([[rho**2 * Q, M.T], [M, Q]]) - marg * np.eye(2 * n) >> 0)
    Wm = np.diag(np.concatenate([margins**2, np.ones(n)]))
    cons += [cp.bmat([[X, Y], [Y.T, Q]]) - marg * Wm >> 0, cp.diag(X) <= margins**2]
    for v in dirs:
        vt = (Ti @ v)[:, None]
        cons.append(cp.bmat([[cp.reshape(tau, (1, 1), order="C"), vt.T], [vt, Q]]) >> 0)
    if Q_prev is not None:
        Qp = Ti @ Q_prev @ Ti.T
        cons.append(0.5 * (Qp + Qp.T) - Q - marg * np.eye(n) >> 0)
    if stage2 is None:
        prob = cp.Problem(cp.Minimize(tau), cons)
    else:
        prob = cp.Problem(cp.Maximize(t), cons + [tau <= stage2, t <= 1.0])
    t0 = time.perf_counter()
    try:
        prob.solve(solver=cp.CLARABEL, **CLARABEL)
    except cp.error.SolverError as exc:
        return None, None, None, None, None, f"solver error: {exc}", time.perf_counter() - t0
    dt = time.perf_counter() - t0
    if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or Q.value is None:
        return None, None, None, None, None, str(prob.status), dt
    Qo = T @ Q.value @ T.T
    Qo = 0.5 * (Qo + Qo.T)
    tv = None if stage2 is None else float(t.value)
    return Qo, Y.value @ T.T, X.value, float(tau.value), tv, str(prob.status), dt


def _accept(Q, Y, X, rho, models, margins, Q_prev) -> tuple[bool, dict]:
    """Eigenvalue check of a candidate (P-form, (Q, Y, X)-form, nesting)."""
    try:
        P = np.linalg.inv(Q)
        P = 0.5 * (P + P.T)
    except np.linalg.LinAlgError:
        return False, {"reason": "singular Q"}
    F = Y @ P
    eig = {f"P.{k}": v for k, v in set_eigs(P, F, rho, models, margins).items()}
    eig.update({f"Q.{k}": v for k, v in q_form_eigs(Q, Y, X, rho, models, margins).items()})
    if Q_prev is not None:
        eig["nesting"] = nesting_margin(Q_prev, Q)
    ok = all(math.isfinite(v) and v >= 0.0 for v in eig.values())
    return ok, eig


def solve_set(models, margins, rho, dirs, Q_prev, scaling, backoff, refine: int = REFINE,
              log: Callable[[str], None] = print) -> dict | None:
    """Two-stage solve of one set with eigenvalue acceptance; None when nothing passes.

    Stage 1 is repeated up to ``refine`` times in the coordinates where its last ``Q`` is the
    identity while ``tau`` improves by more than 0.1 % (Clarabel often stops "inaccurate" well
    above the optimum in the fixed scaling: measured 0.245 -> 0.16 for the hull at 5 s).
    """
    n = len(dirs[0])
    D = np.tile(np.asarray(scaling, dtype=float), n // 4)
    D = np.concatenate([D, np.full(n - D.size, U_SCALING)])   # latency 1: the u(k-1) entries
    frames = [np.diag(1.0 / D)]
    if Q_prev is not None:      # nested set: the previous set's identity coordinates first
        frames.insert(0, np.linalg.cholesky(Q_prev))
    dt1 = 0.0
    for T1 in frames:
        Q1, _, _, tau1, _, st1, dt = _solve(models, margins, rho, dirs, Q_prev, T1)
        dt1 += dt
        if Q1 is not None:
            break
        log(f"    stage 1: {st1} ({dt:.1f} s)")
    if Q1 is None:
        return None
    for _ in range(refine):
        Qr, _, _, taur, _, str_, dt = _solve(models, margins, rho, dirs, Q_prev,
                                             np.linalg.cholesky(Q1))
        dt1 += dt
        if Qr is None or not taur < (1.0 - 1e-3) * tau1:
            break
        log(f"    stage 1 refined: tau {tau1:.6g} -> {taur:.6g} ({str_}, {dt:.1f} s)")
        Q1, tau1, st1 = Qr, taur, str_
    T2 = np.linalg.cholesky(Q1)
    for b in (backoff, 2.5 * backoff, 5.0 * backoff):
        Q, Y, X, tau, t, st2, dt2 = _solve(models, margins, rho, dirs, Q_prev, T2,
                                           stage2=(1.0 + b) * tau1)
        if Q is None:
            log(f"    stage 2 (back-off {b:.0%}): {st2} ({dt2:.1f} s)")
            continue
        ok, eig = _accept(Q, Y, X, rho, models, margins, Q_prev)
        log(f"    stage 1 {st1} tau {tau1:.6g} ({dt1:.1f} s); stage 2 {st2} back-off {b:.0%} "
            f"margin t {t:.3g} ({dt2:.1f} s); check min eig {min(eig.values()):.3g} "
            f"-> {'accepted' if ok else 'rejected'}")
        if ok:
            return {"Q": Q, "Y": Y, "X": X, "tau": tau, "tau1": tau1, "t": t, "eig": eig,
                    "backoff": b, "status": [st1, st2], "time": dt1 + dt2}
    return None


def _directions(shape: tuple, d: int, latency: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Depth offset at rest and vertical velocity (constant pre-history, last command at the
    trim: zero deviation) in the augmented state."""
    pad = np.zeros(2 * latency)
    vz = np.concatenate([np.tile([1.0, 0.0, 0.0, 0.0], d + 1), pad]) / shape[0]
    vw = np.concatenate([np.tile([0.0, 1.0, 0.0, 0.0], d + 1), pad]) / shape[1]
    return vz, vw


def design(inp: DesignInputs, log: Callable[[str], None] = print) -> AugmentedDesign:
    """Nested certified sets for ``inp`` (outermost first); see the module docstring.

    Raises
    ------
    ValueError
        For invalid inputs, or when not even the outermost set can be certified.
    """
    probs = inp.problems()
    if probs:
        raise ValueError("invalid design inputs: " + "; ".join(probs))
    s = inp.settings
    model, poly = _vertices(s)
    d = s.delay
    lat = inp.latency
    models = [augment(v.Phi, v.Gd, v.G, d, lat) for v in poly.models]
    margins = s.u_max_vec - np.abs(model.u_trim)
    vz, vw = _directions((1.0, 1.0), d, lat)
    dirs = list(_directions(inp.shape, d, lat))
    sets, report, Q_prev, t0 = [], [], None, time.perf_counter()
    for tc in inp.decays:
        rho = math.exp(-s.Ts / tc)
        log(f"  set {len(sets)}: tau_c = {tc:g} s (rho = {rho:.6f})")
        r = solve_set(models, margins, rho, dirs, Q_prev, inp.scaling, inp.backoff,
                      refine=inp.refine, log=log)
        if r is None:
            log(f"  no certified set at tau_c = {tc:g} s: the sequence stops here")
            break
        P = np.linalg.inv(r["Q"])
        P = 0.5 * (P + P.T)
        r.update(P=P, F=r["Y"] @ P, rho=rho, tau_c=tc)
        sets.append(r)
        report.append({"tau_c": tc, "rho": rho, "r_z": float(1 / math.sqrt(vz @ P @ vz)),
                       "r_w": float(1 / math.sqrt(vw @ P @ vw)), "tau": r["tau"],
                       "tau_stage1": r["tau1"], "margin_t": r["t"], "backoff": r["backoff"],
                       "status": r["status"], "time": r["time"],
                       "min_eig": float(min(r["eig"].values()))})
        Q_prev = r["Q"]
    if not sets:
        raise ValueError(f"no certified augmented set for the {s.polytope!r} polytope")
    stack = lambda k: np.stack([r[k] for r in sets])  # noqa: E731
    meta = {"inputs": inp.to_json(), "sets": report, "design_time": time.perf_counter() - t0,
            "interpolation_min_eig": _interp_check(sets, models, margins)}
    return AugmentedDesign(Q=stack("Q"), P=stack("P"), Y=stack("Y"), F=stack("F"),
                           X=stack("X"), rho=np.array([r["rho"] for r in sets]),
                           tau_c=np.array([r["tau_c"] for r in sets]), margins=margins,
                           vertices=poly.vertices.copy(),
                           Phi=np.stack([v.Phi for v in poly.models]),
                           Gd=np.stack([v.Gd for v in poly.models]),
                           G=np.stack([v.G for v in poly.models]), meta=meta)


def _interp_check(sets: list[dict], models, margins) -> float:
    """Smallest normalised eigenvalue of the (Q, Y, X) LMIs at mu = 1/4, 1/2, 3/4 of each pair."""
    worst = np.inf
    for a, b in zip(sets, sets[1:]):
        for mu in (0.25, 0.5, 0.75):
            c = {k: mu * a[k] + (1 - mu) * b[k] for k in ("Q", "Y", "X")}
            eig = q_form_eigs(c["Q"], c["Y"], c["X"], a["rho"], models, margins)
            worst = min(worst, min(eig.values()))
    return float(worst)


def max_radius(settings: ControllerSettings, tau_c: float, direction: str,
               scaling=(100.0, 10.0, 1000.0, 100.0), backoff: float = 0.02,
               refine: int = REFINE, log: Callable[[str], None] = print,
               latency: int = 0) -> float:
    """Largest certified radius along one direction at one decay (no nesting), for the table.

    ``direction="z"``: depth offset at rest [m]; ``"w"``: vertical velocity with zero depth
    error and constant pre-history [m/s]. Returns ``nan`` when nothing passes the check.
    """
    model, poly = _vertices(settings)
    d = settings.delay
    models = [augment(v.Phi, v.Gd, v.G, d, latency) for v in poly.models]
    margins = settings.u_max_vec - np.abs(model.u_trim)
    v = _directions((1.0, 1.0), d, latency)[0 if direction == "z" else 1]
    r = solve_set(models, margins, math.exp(-settings.Ts / tau_c), [v], None, scaling, backoff,
                  refine=refine, log=log)
    return float("nan") if r is None else float(1.0 / math.sqrt(v @ np.linalg.inv(r["Q"]) @ v))
