"""Equations of motion (the pure right-hand side) and trim.

::

    M [dw/dt; dq/dt] = A [w; q] + B [delta_f; delta_c] + F_grav + [1; L] F_p
    dz/dt = w - V theta,   dtheta/dt = q

with the forces normalised by the mass unit ``m rho pi R^2 L`` (accelerations, m/s^2).  The
matrices ``M``, ``A``, ``B``, ``F_grav`` and the other derived constants are in :mod:`.params`.

References
----------
.. [1] J. Dzielski and A. Kurdila, "A benchmark control problem for supercavitating vehicles and
   an initial investigation of solutions", Journal of Vibration and Control 9 (2003) 791-804.
.. [2] B. Vanek, J. Bokor, G. Balas and R. Arndt, "Longitudinal motion control of a high-speed
   supercavitation vehicle", Journal of Vibration and Control 13 (2007) 159-184.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .errors import ParameterError
from .params import VehicleParams
from .planing import planing

__all__ = ["rhs", "trim_inputs", "trim_state"]


def rhs(t: float, x: Sequence[float], x_delayed: Sequence[float], u: Sequence[float],
        p: VehicleParams) -> np.ndarray:
    """Right-hand side ``dx/dt`` of the delay-differential equations (pure function).

    Parameters
    ----------
    t : float
        Time [s] (unused: the model is time invariant; kept for the ``f(t, x, ...)`` form).
    x : array_like, shape (4,)
        State ``[z [m], w [m/s], theta [rad], q [rad/s]]`` at ``t``.
    x_delayed : array_like, shape (3,)
        ``[z, w, theta]`` at ``t - tau`` with ``tau = L/V`` [m, m/s, rad].
    u : array_like, shape (2,)
        Inputs ``[delta_f, delta_c]`` [rad], applied as given.
    p : VehicleParams
        Parameters (validated on first use).

    Returns
    -------
    numpy.ndarray, shape (4,)
        ``[dz/dt [m/s], dw/dt [m/s^2], dtheta/dt [rad/s], dq/dt [rad/s^2]]``.

    References
    ----------
    .. [1] Dzielski & Kurdila (2003); .. [2] Vanek, Bokor & Balas (2007).
    """
    k = p.constants
    x = np.asarray(x, dtype=float)
    F_p = planing(x, x_delayed, p).F_p
    acc = k.MiA @ x[[1, 3]] + k.MiB @ np.asarray(u, dtype=float) + k.MiF + k.e * F_p
    return np.array([x[1] - k.V * x[2], acc[0], x[3], acc[1]])


def trim_inputs(p: VehicleParams) -> np.ndarray:
    """Inputs holding ``w = q = theta = 0`` against gravity inside the cavity.

    Solves ``B u = -F_grav``.

    Parameters
    ----------
    p : VehicleParams

    Returns
    -------
    numpy.ndarray, shape (2,)
        ``[delta_f, delta_c]`` [rad]; nominal ``[0.09933, 0.03214]`` (5.691 deg, 1.841 deg).

    Raises
    ------
    ParameterError
        If the parameters are invalid or ``B`` is singular (``n = 0``: no fin authority).
    """
    k = p.constants
    if p.n == 0.0:
        raise ParameterError("n (fin effectiveness) = 0: no trim exists, B is singular")
    return np.linalg.solve(k.B, -k.F_grav)


def trim_state(p: VehicleParams, z: float = 0.0) -> np.ndarray:
    """Trimmed state ``[z, 0, 0, 0]`` (4,) at depth ``z`` [m] (an equilibrium with trim inputs)."""
    return np.array([float(z), 0.0, 0.0, 0.0])
