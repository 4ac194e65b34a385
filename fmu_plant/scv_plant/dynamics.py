"""Equations of motion, derived constants, gravity and trim.

::

    M [dw/dt; dq/dt] = A [w; q] + B [delta_f; delta_c] + F_grav + [1; L] F_p
    dz/dt = w - V theta,   dtheta/dt = q

with the forces normalised by the mass unit ``m rho pi R^2 L`` (accelerations, m/s^2).

References
----------
.. [1] J. Dzielski and A. Kurdila, "A benchmark control problem for supercavitating vehicles and
   an initial investigation of solutions", Journal of Vibration and Control 9 (2003) 791-804.
.. [2] B. Vanek, J. Bokor, G. Balas and R. Arndt, "Longitudinal motion control of a high-speed
   supercavitation vehicle", Journal of Vibration and Control 13 (2007) 159-184.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np

from .cavity import cavity
from .errors import ParameterError
from .planing import planing

if TYPE_CHECKING:  # pragma: no cover
    from .params import VehicleParams

__all__ = [
    "PlantConstants", "build_constants", "mass_matrix", "damping_matrix", "input_matrix",
    "gravity_force", "rhs", "trim_inputs", "trim_state",
]


def mass_matrix(p: "VehicleParams") -> np.ndarray:
    """Normalised mass matrix ``M`` (2, 2) [-, m; m, m^2] (uses the corrected 11 R^2/60).

    References
    ----------
    .. [1] Dzielski & Kurdila (2003); the paper's 11/16 R^2 is a typo.
    """
    L, R = p.L, p.R
    return np.array([[7.0 / 9.0, 17.0 * L / 36.0],
                     [17.0 * L / 36.0, 11.0 * R * R / 60.0 + 133.0 * L * L / 405.0]])


def damping_matrix(p: "VehicleParams") -> np.ndarray:
    """State matrix ``A`` (2, 2) acting on ``[w, q]`` [1/s, m/s; 1/s, m/s].

    ``A(1,1) = -(1+n) C V/(m L)`` with ``p.cavitator_in_a11`` (default), else ``-n C V/(m L)``.
    """
    C, V, m, n, L = p.C, p.V, p.m, p.n, p.L
    a11 = -((1.0 + n) if p.cavitator_in_a11 else n) / (m * L)
    return C * V * np.array([[a11, -n / m + 7.0 / (9.0 * C)],
                             [-n / m, -n * L / m + 17.0 * L / (36.0 * C)]])


def input_matrix(p: "VehicleParams") -> np.ndarray:
    """Input matrix ``B`` (2, 2) acting on ``[delta_f, delta_c]`` [m/s^2/rad; m^2/s^2/rad]."""
    C, V, m, n, L = p.C, p.V, p.m, p.n, p.L
    return C * V * V * np.array([[-n / (m * L), -1.0 / (m * L)], [-n / m, 0.0]])


def gravity_force(p: "VehicleParams") -> np.ndarray:
    """Gravity term ``F_grav = [7/9; 17 L/36] g`` (2,) [m/s^2; m^2/s^2].

    ``M^-1 F_grav = [g, 0]``: gravity translates the vehicle and does not pitch it.
    """
    return np.array([7.0 / 9.0, 17.0 * p.L / 36.0]) * p.g


@dataclass(frozen=True)
class PlantConstants:
    """Derived constants used by the right-hand side (all SI, see :func:`build_constants`)."""

    L: float
    V: float
    inv_V: float
    inv_R: float
    Rc: float
    dRc: float
    gap: float
    """``Rc - R`` [m]: free clearance between transom and cavity wall."""
    R_rel: float
    """``R' = (Rc - R)/R`` [-]."""
    K: float
    """``V^2/(m L)`` [1/s^2]."""
    M: np.ndarray
    A: np.ndarray
    B: np.ndarray
    F_grav: np.ndarray
    MiA: np.ndarray
    """``M^-1 A`` (2, 2)."""
    MiB: np.ndarray
    """``M^-1 B`` (2, 2)."""
    e: np.ndarray
    """``M^-1 [1; L]`` (2,)."""
    MiF: np.ndarray
    """``M^-1 F_grav`` (2,) (= ``[g, 0]`` up to rounding)."""
    A4: np.ndarray
    """Open-loop (no contact) state matrix (4, 4) on ``[z, w, theta, q]``."""
    a: tuple[float, float, float, float]
    """``M^-1 A`` as plain floats ``(a11, a12, a21, a22)``."""
    b: tuple[float, float, float, float]
    """``M^-1 B`` as plain floats ``(b11, b12, b21, b22)``."""
    e1: float
    e2: float
    g1: float
    """``(M^-1 F_grav)[0]`` [m/s^2]."""
    g2: float
    """``(M^-1 F_grav)[1]`` [rad/s^2] (0 up to rounding)."""


def build_constants(p: "VehicleParams") -> PlantConstants:
    """Compute all derived constants of valid parameters ``p`` (no validation here)."""
    Rc, dRc = cavity(p)
    M, A, B, Fg = mass_matrix(p), damping_matrix(p), input_matrix(p), gravity_force(p)
    Mi = np.linalg.inv(M)
    MiA, MiB = Mi @ A, Mi @ B
    e = Mi @ np.array([1.0, p.L])
    MiF = Mi @ Fg
    A4 = np.array([[0.0, 1.0, -p.V, 0.0],
                   [0.0, MiA[0, 0], 0.0, MiA[0, 1]],
                   [0.0, 0.0, 0.0, 1.0],
                   [0.0, MiA[1, 0], 0.0, MiA[1, 1]]])
    gap = Rc - p.R
    return PlantConstants(
        L=float(p.L), V=float(p.V), inv_V=1.0 / p.V, inv_R=1.0 / p.R, Rc=Rc, dRc=dRc, gap=gap,
        R_rel=gap / p.R, K=p.V * p.V / (p.m * p.L), M=M, A=A, B=B, F_grav=Fg, MiA=MiA,
        MiB=MiB, e=e, MiF=MiF, A4=A4, a=tuple(MiA.ravel().tolist()),
        b=tuple(MiB.ravel().tolist()), e1=float(e[0]), e2=float(e[1]), g1=float(MiF[0]),
        g2=float(MiF[1]),
    )


def rhs(t: float, x: Sequence[float], x_delayed: Sequence[float], u: Sequence[float],
        p: "VehicleParams") -> np.ndarray:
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


def trim_inputs(p: "VehicleParams") -> np.ndarray:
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


def trim_state(p: "VehicleParams", z: float = 0.0) -> np.ndarray:
    """Trimmed state ``[z, 0, 0, 0]`` (4,) at depth ``z`` [m] (an equilibrium with trim inputs)."""
    return np.array([float(z), 0.0, 0.0, 0.0])
