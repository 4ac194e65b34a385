"""Helpers of the plant-core tests: scenarios and an independent DDE reference.

(A uniquely named module, not ``conftest``, so other test folders cannot shadow it.)
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from scv_plant import PlantSimulator, VehicleParams, planing, rhs, trim_inputs

H = 0.008  # communication step [s]


def kick_inputs(p: VehicleParams, kick_deg: float = 1.0, kick_s: float = 0.1,
                duration: float = 0.4) -> np.ndarray:
    """Trim plus a cavitator kick at the communication points ``t_k < kick_s`` (n_steps, 2)."""
    ut = trim_inputs(p)
    n = int(round(duration / H))
    u = np.tile(ut, (n, 1))
    u[np.arange(n) * H < kick_s - 1e-12, 1] += np.radians(kick_deg)
    return u


def run_sim(p: VehicleParams, useq: np.ndarray, dt: float = 0.0005, fast: bool = True,
            x0=(0.0, 0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray, PlantSimulator]:
    """States (n, 4) and [F_p, contact] (n, 2) after each communication step."""
    sim = PlantSimulator(p, x0, dt=dt, fast=fast)
    xs, extra = [], []
    for u in useq:
        sim.step(u, H)
        o = sim.outputs()
        xs.append(sim.x)
        extra.append((o.F_p, o.contact))
    return np.array(xs), np.array(extra), sim


def dde_reference(p: VehicleParams, useq: np.ndarray, x0=(0.0, 0.0, 0.0, 0.0),
                  rtol: float = 1e-11, atol: float = 1e-13) -> tuple[np.ndarray, np.ndarray]:
    """Independent method-of-steps solution with scipy's DOP853 and dense output.

    Each communication interval (input constant, shorter than tau) is one solve_ivp call whose
    delayed values come from the dense outputs of earlier intervals (constant pre-history).
    Returns the states (n, 4) and F_p (n,) at the communication points.
    """
    tau, segs = p.tau, []
    x = np.array(x0, dtype=float)

    def hist(t: float) -> np.ndarray:
        if t <= 0.0:
            return np.array(x0[:3], dtype=float)
        k = min(int(t / H), len(segs) - 1)
        while k > 0 and segs[k][0] > t:
            k -= 1
        while k < len(segs) - 1 and segs[k][1] < t:
            k += 1
        return segs[k][2](t)[:3]

    xs, fps = [], []
    for k, u in enumerate(useq):
        t0, t1 = k * H, (k + 1) * H
        sol = solve_ivp(lambda t, y: rhs(t, y, hist(t - tau), u, p), (t0, t1), x,
                        method="DOP853", rtol=rtol, atol=atol, dense_output=True)
        assert sol.success
        segs.append((t0, t1, sol.sol))
        x = sol.y[:, -1].copy()
        xs.append(x)
        fps.append(planing(x, hist(t1 - tau), p).F_p)
    return np.array(xs), np.array(fps)
