"""Reference shaping: what state/input trajectory the QMM regulates the vehicle to.

Each planner turns the commanded depth ``z_target`` into a :class:`RefPoint` at ``t_k``:
the applied depth, the state reference ``x_ref`` (4,), the feed-forward input ``u_ff`` (2,)
(absolute, includes the trim) and the symmetric input margin ``tail`` (2,) that the feedback
tail ``F x`` may use without exceeding the absolute bounds while the plan lasts.

``"quintic"``    quintic depth profile over ``Tm`` from the current reference (position, rate,
                 acceleration) to the target; ``x_ref = [z_r, 0, -dz_r/V, -ddz_r/V]`` and the
                 planing-free feed-forward (qmm-controller.md, "What worked"). Re-planned
                 whenever the target changes.
``"rate_limit"`` the applied depth moves toward the target at most ``rate`` [m/s];
                 ``x_ref = [z_a, 0, 0, 0]``, ``u_ff = u_trim``.
``"raw"``        ``z_a = z_target`` (the paper's setup).
The reference governor reuses the constant reference of ``"raw"`` with a depth chosen by
the controller (it needs the LMI solver, see ``controller.py``).

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
.. [2] E. Garone, S. Di Cairano, I. Kolmanovsky, "Reference and command governors for
   systems with constraints: a survey", Automatica 75 (2017).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .model import DesignModel
from .records import quick_init

__all__ = ["RefPoint", "ConstantPlanner", "RateLimitPlanner", "QuinticPlanner", "govern"]

_N_GRID = 257
"""Points of the plan grid ``s_j = j Tm / (N - 1)`` on which the feed-forward peak of the
rest of the plan (the tail margin) is taken; evaluated once per plan, not per sample."""


@quick_init
@dataclass(frozen=True)
class RefPoint:
    """Reference at one sample (see module docstring); SI units, angles in rad."""

    z: float
    x_ref: np.ndarray
    u_ff: np.ndarray
    tail: np.ndarray


class ConstantPlanner:
    """Constant depth set point (``"raw"``; also used by the governor)."""

    shape_history = False  # deviations of the whole history from the current set point

    def __init__(self, model: DesignModel, u_max: np.ndarray) -> None:
        self.model, self.u_max = model, u_max
        self.tail = np.maximum(u_max - np.abs(model.u_trim), 0.0)

    def point(self, z: float) -> RefPoint:
        """Reference for the constant depth ``z`` [m]."""
        return RefPoint(float(z), np.array([z, 0.0, 0.0, 0.0]), self.model.u_trim.copy(),
                        self.tail.copy())

    def sample(self, t: float, z_target: float, z_meas: float) -> RefPoint:
        """Reference at ``t`` [s] for the target depth [m] (measured depth unused)."""
        return self.point(z_target)

    def feed_forward_at(self, t: float) -> np.ndarray:
        """Feed-forward of the current plan at a later time ``t`` [s] (the trim here)."""
        return self.model.u_trim.copy()

    def get_state(self) -> dict:
        return {}

    def set_state(self, st: dict) -> None:
        pass


class RateLimitPlanner(ConstantPlanner):
    """Depth reference moving toward the target at most ``rate`` [m/s] (starts at z_meas)."""

    def __init__(self, model: DesignModel, u_max: np.ndarray, rate: float, Ts: float) -> None:
        super().__init__(model, u_max)
        self.step_max = rate * Ts
        self.z_a: float | None = None

    def sample(self, t: float, z_target: float, z_meas: float) -> RefPoint:
        if self.z_a is None:
            self.z_a = float(z_meas)
        self.z_a += float(np.clip(z_target - self.z_a, -self.step_max, self.step_max))
        return self.point(self.z_a)

    def get_state(self) -> dict:
        return {"z_a": self.z_a}

    def set_state(self, st: dict) -> None:
        self.z_a = None if st["z_a"] is None else float(st["z_a"])


class QuinticPlanner:
    """Quintic depth transitions with the matching state reference and feed-forward.

    Parameters
    ----------
    model : DesignModel
        Design model (speed, trim, planing-free feed-forward).
    u_max : ndarray, shape (2,)
        Absolute deflection bounds [rad].
    Tm : float
        Shortest transition duration [s].
    ff_fraction : float, optional
        Largest share of the input margin ``u_max - |u_trim|`` (per channel) that the
        feed-forward deviation from the trim may take; a transition whose feed-forward would
        exceed it is lengthened until it does not (the rest is left to the feedback). ``inf``
        keeps every transition at ``Tm``.

    Attributes
    ----------
    Tm : float
        Duration of the current transition [s] (``>= Tm_min``).
    """

    shape_history = True  # delayed deviations use the stored reference history

    def __init__(self, model: DesignModel, u_max: np.ndarray, Tm: float,
                 ff_fraction: float = float("inf")) -> None:
        self.model, self.u_max, self.Tm = model, u_max, Tm
        self.Tm_min, self.ff_fraction = Tm, ff_fraction
        self.t0 = 0.0
        self.coef: np.ndarray | None = None  # z(t0 + s) = sum coef[j] s^j, s in [0, Tm]
        self.target: float | None = None
        self._na01, self._a11 = -float(model.a[0, 1]), float(model.a[1, 1])
        self._tail_end = np.maximum(u_max - np.abs(model.u_trim), 0.0)
        self._set_coef(None)

    def _derivs(self, t: np.ndarray | float) -> np.ndarray:
        """``[z, dz, ddz, dddz]`` of the current plan at ``t``, shape (4,) + shape(t).

        The plan is held at its end point after ``t0 + Tm``.
        """
        c = self.coef
        if np.ndim(t) == 0:  # one sample: Horner in floats, the same operations as polyval
            return np.array(self._derivs1(t))
        s = np.clip(np.asarray(t, dtype=float) - self.t0, 0.0, self.Tm)
        P = np.polynomial.polynomial
        out = np.array([P.polyval(s, c), P.polyval(s, self._d1), P.polyval(s, self._d2),
                        P.polyval(s, self._d3)])
        after = np.asarray(t, dtype=float) - self.t0 >= self.Tm
        out[0] = np.where(after, self.target, out[0])  # exactly the target, not polyval's roundoff
        out[1:] = np.where(after, 0.0, out[1:])
        return out

    def _plan(self, t: float, z0: float, v0: float, a0: float, z1: float) -> None:
        """Plan from ``(z0, v0, a0)`` to rest at ``z1``, lengthened for its feed-forward."""
        self.Tm = self.Tm_min
        self._plan_once(t, z0, v0, a0, z1)
        margin = np.maximum(self.u_max - np.abs(self.model.u_trim), 1e-12)
        for _ in range(40):                     # the feed-forward falls as Tm^-2 .. Tm^-3
            ratio = float(np.max(self._ff_peak / (self.ff_fraction * margin)))
            if not ratio > 1.0:
                break
            self.Tm *= max(ratio ** (1.0 / 3.0), 1.01)
            self._plan_once(t, z0, v0, a0, z1)

    def _plan_once(self, t: float, z0: float, v0: float, a0: float, z1: float) -> None:
        T = self.Tm
        Ms = np.array([[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4],
                       [6 * T, 12 * T**2, 20 * T**3]])
        rhs = np.array([z1 - z0 - v0 * T - 0.5 * a0 * T**2, -v0 - a0 * T, -a0])
        self._set_coef(np.concatenate([[z0, v0, 0.5 * a0], np.linalg.solve(Ms, rhs)]))
        self.t0, self.target = float(t), float(z1)

    def _set_coef(self, c: np.ndarray | None) -> None:
        self.coef = c
        self._peak = None
        self._tails = None
        self._held = None  # the end point, once reached (see sample)
        self._ff_end = None  # the feed-forward after the plan (see feed_forward_at)
        if c is not None:
            P = np.polynomial.polynomial
            self._d1, self._d2, self._d3 = P.polyder(c, 1), P.polyder(c, 2), P.polyder(c, 3)
            # the four polynomials' coefficients as floats, highest first (_horner)
            self._rev = tuple(tuple(float(a) for a in q[::-1])
                              for q in (c, self._d1, self._d2, self._d3))
            s = np.linspace(0.0, self.Tm, _N_GRID)
            der = np.array([P.polyval(s, c), P.polyval(s, self._d1), P.polyval(s, self._d2),
                            P.polyval(s, self._d3)])
            ff = self._ref(der)[1]                                  # (2, N)
            u_ff = np.abs(ff)
            self._ff_peak = np.max(np.abs(ff - self.model.u_trim[:, None]), axis=1)
            # suffix maxima: _peak[:, j] = max |u_ff| over grid points j..N-1
            self._peak = np.maximum.accumulate(u_ff[:, ::-1], axis=1)[:, ::-1].copy()
            # the margin of _tail per grid point, (N, 2): one row per sample instead of the
            # same element-wise operations every sample
            peak = np.maximum(np.abs(self.model.u_trim)[:, None], self._peak)
            self._tails = np.maximum(self.u_max[:, None] - peak, 0.0).T.copy()

    def _ref(self, der: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """State reference and feed-forward from ``[z, dz, ddz, dddz]`` (any trailing shape)."""
        V = self.model.V
        q_r, dq_r = -der[2] / V, -der[3] / V
        x_ref = np.array([der[0], np.zeros_like(der[0]), -der[1] / V, q_r])
        return x_ref, self.model.feed_forward(q_r, dq_r)

    def _derivs1(self, t: float) -> tuple[float, float, float, float]:
        """``(z, dz, ddz, dddz)`` of the plan at one time ``t`` [s], as floats (Horner; held at
        the end point after ``t0 + Tm``)."""
        s = float(t) - self.t0
        if s >= self.Tm:
            return self.target, 0.0, 0.0, 0.0
        s = max(s, 0.0)
        c, d1, d2, d3 = self._rev
        return _horner(c, s), _horner(d1, s), _horner(d2, s), _horner(d3, s)

    def _ff1(self, q_r: float, dq_r: float) -> np.ndarray:
        """:meth:`DesignModel.feed_forward` for one sample (the same operations)."""
        rhs = np.array([self._na01 * q_r, dq_r - self._a11 * q_r])
        return self.model.u_trim + self.model.b_inv @ rhs

    def sample(self, t: float, z_target: float, z_meas: float) -> RefPoint:
        """Reference at ``t`` [s]; re-plans when ``z_target`` [m] changes."""
        if self.coef is None:
            self._plan(t, z_meas, 0.0, 0.0, z_target)
        elif z_target != self.target:
            der = self._derivs(t)
            self._plan(t, der[0], der[1], der[2], z_target)
        done = float(t) - self.t0 >= self.Tm
        if done and self._held is not None:   # after the plan: the same point at every sample
            return self._held
        z, dz, ddz, dddz = self._derivs1(t)
        V = self.model.V
        q_r = -ddz / V
        x_ref = np.array([z, 0.0, -dz / V, q_r])
        u_ff = self._ff1(q_r, -dddz / V)
        point = RefPoint(float(z), x_ref, u_ff, self._tail(t))
        if done:
            for a in (x_ref, u_ff, point.tail):
                a.flags.writeable = False      # shared by the following samples
            self._held = point
        return point

    def feed_forward_at(self, t: float) -> np.ndarray:
        """Feed-forward of the current plan at ``t`` [s] without re-planning (the command
        sent at ``t_k`` under one sample of latency acts at ``t_k + Ts``)."""
        if self.coef is None:
            return self.model.u_trim.copy()
        if float(t) - self.t0 >= self.Tm:     # after the plan: computed once per plan
            if self._ff_end is None:
                self._ff_end = self._ff1(-0.0 / self.model.V, -0.0 / self.model.V)
            return self._ff_end.copy()
        _, _, ddz, dddz = self._derivs1(t)
        V = self.model.V
        return self._ff1(-ddz / V, -dddz / V)

    def _tail(self, t: float) -> np.ndarray:
        """Margin ``u_max - max |u_ff|`` over the rest of the plan (trim afterwards).

        The peak is the maximum over the plan grid points from the last one at or before
        ``t`` to the end (precomputed suffix maxima, see ``_set_coef``): O(1) per sample, and
        it includes a grid point before ``t`` (a smaller, i.e. safe, margin).
        """
        s = float(t) - self.t0
        if s < self.Tm and self._tails is not None:
            j = min(max(int(math.floor(s / self.Tm * (_N_GRID - 1))), 0), _N_GRID - 1)
            return self._tails[j].copy()
        return self._tail_end.copy()

    def get_state(self) -> dict:
        return {"t0": self.t0, "target": self.target, "Tm": self.Tm,
                "coef": None if self.coef is None else [float(c) for c in self.coef]}

    def set_state(self, st: dict) -> None:
        Tm = float(st["Tm"])
        if not Tm >= self.Tm_min or not math.isfinite(Tm):
            raise ValueError(f"quintic planner state: 'Tm' must be finite and >= {self.Tm_min}")
        self.Tm = Tm
        self.t0 = float(st["t0"])
        self.target = None if st["target"] is None else float(st["target"])
        coef = None if st["coef"] is None else np.array(st["coef"], dtype=float)
        if coef is not None and coef.shape != (6,):
            raise ValueError("quintic planner state: 'coef' must have 6 entries")
        self._set_coef(coef)


def _horner(r: tuple, s: float) -> float:
    """``sum_j c_j s^j`` by Horner's rule in the order of ``numpy.polynomial.polyval``, the
    coefficients ``r`` as floats, highest degree first."""
    v = r[0]
    for a in r[1:]:
        v = a + v * s
    return v


def govern(target: float, last: float, attempt: Callable[[float], tuple[bool, Any]],
           iters: int, retreat: float | None = None, min_fraction: float = 1e-6) -> Any:
    """Reference governor: the largest certified step from ``last`` toward ``target``.

    Try the full ``target``; if it is not certified, try ``last`` (the previously applied
    reference) and bisect ``iters`` times between the two. If ``last`` is not certified from
    the current state either (model mismatch near the boundary), retreat: try ``retreat``
    (the measured depth) and bisect from there toward ``last``; if that fails too, the failed
    attempt at ``last`` is returned for the fallback. The
    bisection runs on the logarithm of the step fraction ``(z - last) / (target - last)`` in
    ``[min_fraction, 1]``: the certified step per sample is typically 1e-3 of the remaining
    distance, which a linear bisection with 8 steps (resolution 1/256) cannot resolve.

    Parameters
    ----------
    target, last : float
        Commanded and previously applied depth [m].
    attempt : callable
        ``attempt(z) -> (certified, payload)`` solves the QMM problem for set point ``z``.
    iters : int
        Bisection steps.
    retreat : float, optional
        Depth to fall back to when ``last`` is not certified [m].
    min_fraction : float
        Smallest step fraction tried.

    Returns
    -------
    object
        The payload of the applied set point (or of the failed ``last`` attempt).
    """
    ok, best = attempt(target)
    if ok or last == target:
        return best
    ok, best = attempt(last)
    if ok:
        return _bisect(last, target, best, attempt, iters, min_fraction)
    if retreat is None or retreat == last:
        return best
    ok, cand = attempt(retreat)
    return _bisect(retreat, last, cand, attempt, iters, min_fraction) if ok else best


def _bisect(z_ok: float, z_bad: float, best: Any, attempt: Callable, iters: int,
            min_fraction: float) -> Any:
    """Log-scale bisection of the step from a certified ``z_ok`` toward ``z_bad``."""
    lo, hi = math.log(min_fraction), 0.0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        ok, cand = attempt(z_ok + (z_bad - z_ok) * math.exp(mid))
        if ok:
            best, lo = cand, mid
        else:
            hi = mid
    return best
