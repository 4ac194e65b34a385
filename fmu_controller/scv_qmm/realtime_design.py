"""Offline design of the real-time mode's shape table (and its small at-construction variant).

``select_shapes`` picks, greedily, the exact solutions whose shapes reproduce the exact
optimum best over a set of training samples: the loss of a sample is
``min(log(gamma_table / gamma_exact), PENALTY)`` (``PENALTY`` when no chosen shape is
feasible), weighted per sample; each step adds the candidate that lowers the weighted loss
most. ``quick_table`` solves the exact problem at the seeds stored in a shipped table for
other settings (used by :class:`~scv_qmm.realtime.RealtimeStrategy` when the shipped table
does not fit, ~0.05 s per seed). The training runs themselves (closed loops on the plant) live
in ``fmu_controller/tools/make_realtime_table.py``, outside this package.

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
.. [2] M. V. Kothare, V. Balakrishnan, M. Morari, "Robust constrained model predictive
   control using linear matrix inequalities", Automatica 32 (1996).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .certificate import Solution, certify
from .exact import ExactStrategy
from .solver import SolveRequest
from .model import DesignModel
from .polytope import Polytope
from .realtime import RealtimeStrategy
from .realtime_table import ShapeTable, design_inputs

__all__ = ["TrainingSample", "shape_of", "seed_of", "request_from_seed", "value_matrix",
           "select_shapes", "make_table", "quick_table", "PENALTY"]

PENALTY = 3.0
"""Loss of a sample no chosen shape is feasible for (``log`` of a gamma ratio of 20)."""


@dataclass(frozen=True)
class TrainingSample:
    """One exact solve: its data, the certified exact solution, where it came from."""

    req: SolveRequest
    pi: np.ndarray
    sol: Solution
    origin: str
    weight: float = 1.0


def shape_of(sol: Solution) -> tuple[np.ndarray, ...]:
    """``(Q, W, Y, X) / gamma`` of a solution (the shape, ``gamma = 1``)."""
    g = float(sol.gamma)
    return tuple(np.asarray(a, dtype=float) / g for a in (sol.Q, sol.W, sol.Y, sol.X))


def seed_of(s: TrainingSample) -> dict:
    """JSON-friendly problem data of a sample (deviations, pi, bounds)."""
    L = lambda a: np.asarray(a, dtype=float).tolist()  # noqa: E731
    return {"xs": [L(x) for x in s.req.xs], "pi": L(s.pi), "u_lo": L(s.req.u_lo),
            "u_hi": L(s.req.u_hi), "tail": L(s.req.tail), "origin": s.origin}


def request_from_seed(seed: dict, polytope: Polytope) -> SolveRequest:
    """The sample of a seed for (possibly other) vertex models."""
    pi = polytope.clip(np.asarray(seed["pi"], dtype=float))
    cur = polytope.discrete(polytope.weights(pi))
    A = lambda k: np.asarray(seed[k], dtype=float)  # noqa: E731
    return SolveRequest([np.asarray(x, dtype=float) for x in seed["xs"]], cur, A("u_lo"),
                        A("u_hi"), A("tail"))


def _candidate_strategy(samples: list[TrainingSample], Nb: np.ndarray, vertices: list,
                        settings) -> RealtimeStrategy:
    Q, W, Y, X = (np.stack(a) for a in zip(*(shape_of(s.sol) for s in samples)))
    table = ShapeTable(Q, W, Y, X, Nb, design_inputs(settings), vertices,
                       [s.origin for s in samples], [], {}, "candidates")
    return RealtimeStrategy(table, vertices, settings.Q1, settings.Rw, settings.delay,
                            settings.cert_tol, settings.scaling)


def value_matrix(strategy: RealtimeStrategy, samples: list[TrainingSample]) -> np.ndarray:
    """``gamma`` of every shape of ``strategy`` at every sample, shape (n_samples, N)."""
    with np.errstate(all="ignore"):
        return np.stack([strategy.shape_values(s.req, full=True)[0] for s in samples])


def select_shapes(samples: list[TrainingSample], Nb: np.ndarray, vertices: list, settings,
                  n_max: int = 48, log=print) -> tuple[list[int], dict]:
    """Greedy choice of at most ``n_max`` candidate shapes (indices into ``samples``).

    Every sample's exact solution is a candidate; candidates failing the shape certificate
    are never chosen. Returns the chosen indices (in order of choice) and statistics of the
    gamma ratio on the training samples.
    """
    st = _candidate_strategy(samples, Nb, vertices, settings)
    ok = np.ones(len(samples), bool)
    ok[[i for i, _, _ in st.rejected]] = False
    cand = np.nonzero(ok)[0]                 # kept shapes are st's 0..n-1 in this order
    V = value_matrix(st, samples)
    gam = np.array([s.sol.gamma for s in samples])
    w = np.array([s.weight for s in samples])
    with np.errstate(all="ignore"):
        Lm = np.where(np.isfinite(V), np.log(np.maximum(V / gam[:, None], 1.0)), PENALTY)
    Lm = np.minimum(Lm, PENALTY)
    cur = np.full(len(samples), PENALTY)
    chosen: list[int] = []
    for it in range(min(n_max, cand.size)):
        tot = (w[:, None] * np.minimum(Lm, cur[:, None])).sum(axis=0)
        tot[chosen] = np.inf
        k = int(np.argmin(tot))
        gain = float((w * cur).sum() - tot[k])
        if chosen and gain <= 1e-7 * float(w.sum()):
            break
        chosen.append(k)
        cur = np.minimum(cur, Lm[:, k])
        if log and (it < 8 or it % 8 == 7):
            r = np.exp(cur)
            log(f"  {it + 1:3d} shapes: ratio median {np.median(r):.5f} p90 "
                f"{np.percentile(r, 90):.5f} max {r.max():.4g}, uncovered "
                f"{int(np.sum(cur >= PENALTY))}")
    r = np.exp(cur)
    stats = {"samples": len(samples), "candidates": int(cand.size), "shapes": len(chosen),
             "ratio_median": float(np.median(r)), "ratio_p90": float(np.percentile(r, 90)),
             "ratio_p99": float(np.percentile(r, 99)), "ratio_max": float(r.max()),
             "uncovered": int(np.sum(cur >= PENALTY))}
    return [int(cand[k]) for k in chosen], stats


def make_table(samples: list[TrainingSample], chosen: list[int], Nb: np.ndarray,
               vertices: list, settings, provenance: dict, source: str) -> ShapeTable:
    """Table of the chosen samples' shapes, with their seeds, for ``settings``."""
    Q, W, Y, X = (np.stack(a) for a in zip(*(shape_of(samples[i].sol) for i in chosen)))
    return ShapeTable(Q, W, Y, X, np.asarray(Nb, dtype=float), design_inputs(settings),
                      [tuple(np.asarray(m, dtype=float) for m in v) for v in vertices],
                      [samples[i].origin for i in chosen], [seed_of(samples[i]) for i in chosen],
                      provenance, source)


def quick_table(settings, vertices: list, seeds: list[dict], n: int = 16) -> ShapeTable:
    """Small table for settings without a shipped one: exact solves at ``n`` seeds.

    Each seed is solved with the exact strategy of ``settings`` and certified with the full
    certificate; a seed that does not solve is retried at a tenth of its size.
    """
    t0 = time.perf_counter()
    ex = ExactStrategy.from_settings(settings, vertices)
    model = DesignModel.of(settings.vehicle)
    poly = Polytope(settings.polytope, model, settings.Ts)
    samples = []
    for seed in seeds[:n]:
        req = request_from_seed(seed, poly)
        for scale in (1.0, 0.1):
            r = SolveRequest([scale * x for x in req.xs], req.current, req.u_lo, req.u_hi,
                             req.tail)

            def check(sol, r=r):
                return certify(sol, r.xs, r.current, vertices, ex.Q1h, ex.Rh, ex.Nb,
                               r.u_lo, r.u_hi, r.tail, settings.cert_tol)

            out, cert = ex.solve(r, None, check)
            if cert is not None and cert.ok and out.solution.gamma > 0.0:
                samples.append(TrainingSample(r, np.asarray(seed["pi"], float), out.solution,
                                              f"quick: {seed.get('origin', '')} x{scale:g}"))
                break
    if not samples:
        raise RuntimeError("realtime: no seed could be solved for these settings")
    dt = time.perf_counter() - t0
    return make_table(samples, list(range(len(samples))), ex.Nb, vertices, settings,
                      {"built": f"at construction from {len(samples)} seeds in {dt:.2f} s"},
                      f"computed at construction ({len(samples)} seeds, {dt:.2f} s)")


def ratio_stats(r: np.ndarray) -> dict:
    """Median, p90, max of gamma ratios (finite ones) and how many are infinite."""
    f = r[np.isfinite(r)]
    if f.size == 0:
        return {"n": int(r.size), "infinite": int(r.size)}
    return {"n": int(r.size), "median": float(np.median(f)), "p90": float(np.percentile(f, 90)),
            "max": float(f.max()), "infinite": int(r.size - f.size),
            "log_mean": float(np.mean(np.log(f))) if np.all(f > 0) else math.nan}
