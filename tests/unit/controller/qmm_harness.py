"""Closed-loop harness for the controller tests.

``make_plant`` returns the plant core ``scv_plant.PlantSimulator`` when it is importable,
otherwise :class:`LPVDelayPlant`: the continuous LPV time-delay model of vehicle-model.md
(``dx/dt = A(pi) x + A_d(pi) x(t - tau) + B u + [0, g, 0, 0]``, pi from the cavity model of
the given ``k_Rc``; this is the planing force in LPV form, i.e. the nonlinear plant) with RK4
at 0.5 ms and a history buffer for the delay (midpoint stages interpolated).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from scv_qmm.model import DesignModel

try:  # the plant core (another package; tests only)
    from scv_plant import PlantSimulator, VehicleParams
except ImportError:  # pragma: no cover - until the plant core exists
    PlantSimulator = VehicleParams = None

TS = 0.008


class LPVDelayPlant:
    """LPV delay model of the vehicle with gravity (stand-in for the plant core)."""

    def __init__(self, k_Rc: float = 1.0, x0=(0.0, 0.0, 0.0, 0.0), dt: float = 0.0005):
        self.m = DesignModel(k_Rc=k_Rc)
        self.dt = dt
        self.nd = int(round(self.m.tau / dt))
        self.x = np.array(x0, dtype=float)
        self.buf = [self.x.copy() for _ in range(self.nd + 1)]  # buf[0] = x(t - tau)
        self.grav = np.array([0.0, self.m.g, 0.0, 0.0])
        self.contact = 0

    def _f(self, x, xd, u):
        p1, p3 = self.m.pi_from_states(x, xd)
        return self.m.A(p1, p3) @ x + self.m.A_d(p1, p3) @ xd + self.m.B @ u + self.grav

    def step(self, u, h: float = TS) -> None:
        u = np.asarray(u, dtype=float)
        for _ in range(int(round(h / self.dt))):
            x, dt = self.x, self.dt
            xd0, xd1 = self.buf[0], self.buf[1]
            xdh = 0.5 * (xd0 + xd1)
            k1 = self._f(x, xd0, u)
            k2 = self._f(x + 0.5 * dt * k1, xdh, u)
            k3 = self._f(x + 0.5 * dt * k2, xdh, u)
            k4 = self._f(x + dt * k3, xd1, u)
            self.x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            self.buf.append(self.x.copy())
            self.buf.pop(0)
        p1, _ = self.m.pi_from_states(self.x, self.buf[0])
        delta = self.x[0] + self.m.L * self.x[2] - self.buf[0][0]
        self.contact = 0 if p1 == 0.0 else int(np.sign(delta))


class CorePlant:
    """Adapter of ``scv_plant.PlantSimulator`` to the harness interface."""

    def __init__(self, k_Rc: float = 1.0, x0=(0.0, 0.0, 0.0, 0.0)):
        self.sim = PlantSimulator(VehicleParams(k_Rc=k_Rc), x0=tuple(x0), dt=0.0005)

    @property
    def x(self) -> np.ndarray:
        return np.asarray(self.sim.x, dtype=float)

    @property
    def contact(self) -> int:
        return int(self.sim.outputs().contact)

    def step(self, u, h: float = TS) -> None:
        self.sim.step(u=(float(u[0]), float(u[1])), h=h)


def make_plant(k_Rc: float = 1.0, x0=(0.0, 0.0, 0.0, 0.0)):
    """The plant core when available, else the LPV delay stand-in."""
    if PlantSimulator is not None:
        return CorePlant(k_Rc, x0)
    return LPVDelayPlant(k_Rc, x0)


@dataclass
class Run:
    """Closed-loop record: arrays over samples and summary metrics."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    status: np.ndarray
    contact: np.ndarray
    z_applied: np.ndarray
    results: list = field(default_factory=list)
    """The controller's StepResult per sample (status, aug_level, detail, ...)."""

    @property
    def aug_level(self) -> np.ndarray:
        return np.array([r.aug_level for r in self.results])

    def settling_time(self, z_target: float, band: float = 0.02) -> float:
        """First time after which ``|z - z_target| <= band |z_target|`` for good [s]."""
        out = np.nonzero(np.abs(self.x[:, 0] - z_target) > band * abs(z_target))[0]
        if out.size == 0:
            return 0.0
        return float(self.t[out[-1] + 1]) if out[-1] + 1 < self.t.size else float("inf")

    def overshoot(self, z_target: float) -> float:
        """Overshoot [% of the step]."""
        return max(0.0, 100.0 * (self.x[:, 0].max() - z_target) / z_target)

    def last_contact(self) -> float:
        """Time of the last sample with planing contact [s] (-1: never)."""
        idx = np.nonzero(self.contact != 0)[0]
        return float(self.t[idx[-1]]) if idx.size else -1.0


def closed_loop(ctl, plant, z_target: float, T: float, z_limit: float = 100.0,
                latency: int = 0) -> Run:
    """Run ``ctl`` against ``plant`` for ``T`` seconds at ``TS`` (t_k = k TS); a run whose
    depth leaves ``z_limit`` [m] (or turns non-finite) ends at that sample.

    ``latency = 0``: the command computed from ``x(t_k)`` acts over ``[t_k, t_k+1)``
    (Gauss-Seidel); ``1``: over ``[t_k+1, t_k+2)``, the first interval getting the
    controller's ``initial_command()`` (a Jacobi master). ``Run.u`` holds the commands the
    controller computed at each sample (the plant applies them ``latency`` samples later)."""
    n = int(round(T / TS))
    t = np.arange(n) * TS
    X, U = np.zeros((n, 4)), np.zeros((n, 2))
    S, C, Z = np.zeros(n, int), np.zeros(n, int), np.zeros(n)
    results = []
    held = ctl.initial_command()
    for k in range(n):
        X[k] = plant.x
        r = ctl.step(t[k], X[k], z_target)
        results.append(r)
        U[k], S[k], Z[k] = r.u, r.status, r.z_ref_applied
        plant.step(r.u if latency == 0 else held, TS)
        held = r.u
        C[k] = plant.contact
        if not np.all(np.isfinite(plant.x)) or abs(plant.x[0]) > z_limit:
            return Run(t[:k + 1], X[:k + 1], U[:k + 1], S[:k + 1], C[:k + 1], Z[:k + 1],
                       results)
    return Run(t, X, U, S, C, Z, results)
