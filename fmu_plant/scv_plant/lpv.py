"""Time-delay LPV form of the planing force: scheduling parameters and matrices.

In contact the planing force is written exactly as ::

    F_p = -pi1 [theta - theta(t-tau) + w(t-tau)/V] - pi3 [z + L theta - z(t-tau)]

with ``pi1 = V^2 gamma1/(m L)``, ``pi3 = pi1 gamma2/gamma3``, ``gamma2 = -dRc/V`` (bottom),
``+dRc/V`` (top), ``gamma3 = Delta``; both are 0 inside the cavity.  Then ::

    dx/dt = A(pi) x + A_d(pi) x(t-tau) + B u (+ gravity, handled by trim)

References
----------
.. [1] J. Dzielski and A. Kurdila, "A benchmark control problem for supercavitating vehicles and
   an initial investigation of solutions", Journal of Vibration and Control 9 (2003) 791-804.
.. [2] B. Vanek, J. Bokor, G. Balas and R. Arndt, "Longitudinal motion control of a high-speed
   supercavitation vehicle", Journal of Vibration and Control 13 (2007) 159-184.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from .params import VehicleParams
from .planing import BOTTOM, INSIDE, PlaningForce, planing_force

__all__ = ["LPVMatrices", "scheduling", "lpv_matrices", "PI1_BOX", "PI3_BOX"]

PI1_BOX = (0.0, 865.625)
"""The paper's scheduling range of ``pi1`` [1/s^2] (eq. 11-12)."""
PI3_BOX = (0.0, 1416.35)
"""The paper's scheduling range of ``pi3`` [1/s^2] (eq. 11-12)."""


class LPVMatrices(NamedTuple):
    """Matrices of the time-delay LPV model on the state ``[z, w, theta, q]``.

    Attributes
    ----------
    A : numpy.ndarray, shape (4, 4)
        Multiplies ``x(t)``.
    A_d : numpy.ndarray, shape (4, 4)
        Multiplies ``x(t - tau)`` (the ``q(t - tau)`` column is zero).
    B : numpy.ndarray, shape (4, 2)
        Multiplies ``u = [delta_f, delta_c]``.
    """

    A: np.ndarray
    A_d: np.ndarray
    B: np.ndarray


def scheduling(x: Sequence[float], x_delayed: Sequence[float], p: VehicleParams,
               force: PlaningForce | None = None) -> tuple[float, float]:
    """Scheduling parameters ``(pi1, pi3)`` at the current and delayed state.

    Parameters
    ----------
    x : array_like, shape (4,)
        ``[z [m], w [m/s], theta [rad], q [rad/s]]``.
    x_delayed : array_like, shape (3,)
        ``[z, w, theta]`` at ``t - tau``.
    p : VehicleParams
    force : callable, optional
        ``planing_force(p.constants)``, if the caller keeps one.

    Returns
    -------
    pi1, pi3 : float
        [1/s^2], both >= 0 in contact and exactly 0 inside the cavity.

    Notes
    -----
    ``F_p`` is linear in the planing angle, so ``pi1 = V^2 gamma1/(m L)`` is minus the force of
    :func:`~scv_plant.planing.planing_force` at unit angle (``theta = 1``, delayed angles 0).
    """
    k = p.constants
    delta = float(x[0]) + k.L * float(x[2]) - float(x_delayed[0])
    f_unit, contact = (force or planing_force(k))(delta, 1.0, 0.0, 0.0)
    if contact == INSIDE:
        return 0.0, 0.0
    pi1 = -f_unit
    gamma2 = (-k.dRc if contact == BOTTOM else k.dRc) * k.inv_V
    return pi1, pi1 * gamma2 / delta


def lpv_matrices(p: VehicleParams, pi1: float, pi3: float) -> LPVMatrices:
    """Time-delay LPV matrices ``A(pi), A_d(pi), B`` of the spec (gravity excluded).

    Parameters
    ----------
    p : VehicleParams
    pi1, pi3 : float
        Scheduling parameters [1/s^2]; ``(0, 0)`` gives the open-loop cavity-only model whose
        eigenvalues are about ``{0, 0, -31.2, +15.55}`` (nominal, cavitator in A(1,1)).

    Returns
    -------
    LPVMatrices
    """
    k = p.constants
    V, L = k.V, k.L
    (a11, a12), (a21, a22) = k.MiA
    e1, e2 = k.e
    s = pi1 + L * pi3
    A = np.array([[0.0, 1.0, -V, 0.0],
                  [-e1 * pi3, a11, -e1 * s, a12],
                  [0.0, 0.0, 0.0, 1.0],
                  [-e2 * pi3, a21, -e2 * s, a22]])
    row = np.array([pi3, -pi1 / V, pi1, 0.0])
    A_d = np.zeros((4, 4))
    A_d[1], A_d[3] = e1 * row, e2 * row
    B = np.zeros((4, 2))
    B[1], B[3] = k.MiB
    return LPVMatrices(A, A_d, B)
