"""Fixed-step classical Runge-Kutta (RK4) for the delay-differential plant equations.

Two implementations of the *same* scheme (identical in exact arithmetic, equal to rounding):

* :func:`rk4_step` / :func:`reference_substeps`: the straightforward one, numpy arrays and the
  pure :func:`~scv_plant.dynamics.rhs` at every stage.  It is the baseline of the benchmark and
  the reference the optimised paths are tested against.
* :mod:`scv_plant.kernels`: the optimised paths used by default (plain floats in contact; the
  exact RK4 propagator of the linear cavity dynamics when no stage touches the wall).

The stage times of a substep ``[t, t+dt]`` are ``t, t+dt/2, t+dt/2, t+dt``; the delayed values
at those times come from the history buffer (cubic Hermite), never from a coarser grid.

References
----------
.. [1] J. Dzielski and A. Kurdila, "A benchmark control problem for supercavitating vehicles and
   an initial investigation of solutions", Journal of Vibration and Control 9 (2003) 791-804.
.. [2] B. Vanek, J. Bokor, G. Balas and R. Arndt, "Longitudinal motion control of a high-speed
   supercavitation vehicle", Journal of Vibration and Control 13 (2007) 159-184.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .dynamics import rhs
from .history import DelayBuffer
from .params import VehicleParams

__all__ = ["substep_count", "rk4_step", "reference_substeps"]


def substep_count(h: float, dt_max: float) -> int:
    """Number of equal internal substeps for a communication step.

    ``n = ceil(h/dt_max - 1e-9)``, so the substep ``h/n`` never exceeds ``dt_max`` (beyond a
    relative 1e-9) and equals it when ``dt_max`` divides ``h``.

    Parameters
    ----------
    h : float
        Communication step [s], > 0.
    dt_max : float
        Maximum internal step [s], > 0.

    Returns
    -------
    int
        ``n >= 1``.
    """
    return max(1, math.ceil(h / dt_max - 1e-9))


def rk4_step(f: Callable[[float, np.ndarray], np.ndarray], t: float, x: np.ndarray, dt: float,
             k1: np.ndarray | None = None) -> np.ndarray:
    """One classical RK4 step of ``dx/dt = f(t, x)``.

    Parameters
    ----------
    f : callable
        ``f(t, x) -> dx/dt`` (delayed values looked up inside ``f``).
    t : float
        Start time [s].
    x : numpy.ndarray, shape (k,)
        State at ``t``.
    dt : float
        Step [s].
    k1 : numpy.ndarray, optional
        ``f(t, x)`` if already known (first-same-as-last reuse).

    Returns
    -------
    numpy.ndarray, shape (k,)
        State at ``t + dt``.
    """
    if k1 is None:
        k1 = f(t, x)
    k2 = f(t + 0.5 * dt, x + 0.5 * dt * k1)
    k3 = f(t + 0.5 * dt, x + 0.5 * dt * k2)
    k4 = f(t + dt, x + dt * k3)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def reference_substeps(p: VehicleParams, buf: DelayBuffer, x: np.ndarray, u: np.ndarray,
                       times: np.ndarray, dt: float) -> np.ndarray:
    """Straightforward RK4 over the knots ``times`` (numpy, :func:`rhs` at every stage).

    Appends each new knot (value, left/right derivative) to ``buf`` and overwrites the right
    derivative of the start knot for the current input.

    Parameters
    ----------
    p : VehicleParams
    buf : DelayBuffer
        History; its last knot is ``(times[0], x[:3])``.
    x : numpy.ndarray, shape (4,)
        State at ``times[0]``.
    u : numpy.ndarray, shape (2,)
        Input held over the step [rad].
    times : numpy.ndarray, shape (n+1,)
        Knot times [s], ``times[0]`` the current time.
    dt : float
        The substep [s] (``times`` are ``times[0] + i dt`` up to rounding).

    Returns
    -------
    numpy.ndarray, shape (4,)
        State at ``times[-1]``.
    """
    tau = p.tau

    def f(t: float, xs: np.ndarray) -> np.ndarray:
        return rhs(t, xs, buf.value(t - tau), u, p)

    fx = f(times[0], x)
    buf.DR[buf.end - 1] = fx[:3]
    for i in range(times.shape[0] - 1):
        t1 = times[i + 1]
        x = rk4_step(f, times[i], x, dt, fx)
        buf.reserve(1, -math.inf)
        e = buf.end
        buf.T[e], buf.Y[e] = t1, x[:3]
        buf.end = e + 1
        fx = f(t1, x)
        buf.DL[e] = buf.DR[e] = fx[:3]
    return x
