"""Controller-side design model of the supercavitating vehicle (LPV time-delay form).

This is the controller's own copy of the model of ``vehicle-model.md``: it is built from the
controller's *nominal* parameters and never imports the plant package, so a mismatch between
plant and design model is a legitimate scenario.

State ``x = [z, w, theta, q]`` (m, m/s, rad, rad/s), input ``u = [delta_f, delta_c]`` (rad).
Continuous LPV time-delay model (gravity removed by trim)::

    dx/dt = A(pi) x(t) + A_d(pi) x(t - tau) + B u(t),   pi = (pi1, pi3)

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model
   (QMM robust MPC on the Dzielski-Kurdila benchmark with the planing memory effect).
.. [2] J. Dzielski, A. Kurdila, "A benchmark control problem for supercavitating vehicles
   and an initial investigation of solutions", J. Vib. Control 9 (2003).
.. [3] B. Vanek, J. Bokor, G. Balas, "Theoretical aspects of high-speed supercavitation vehicle
   control", ACC 2006 (memory effect of the planing force).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DesignModel", "Cavity", "cavity", "scheduling_parameters"]


@dataclass(frozen=True)
class Cavity:
    """Cavity radius and its contraction rate at the planing location ``x = L``.

    Attributes
    ----------
    Rc : float
        Cavity radius at the transom [m] (scaled by ``k_Rc``).
    dRc : float
        Rate of change of the cavity radius seen by the transom [m/s] (< 0, scaled by ``k_Rc``).
    """

    Rc: float
    dRc: float


def cavity(V: float, L: float, Rn: float, sigma: float, Cx0: float, k_Rc: float = 1.0) -> Cavity:
    """Logvinovich cavity radius and rate at ``x = L`` (vehicle-model.md, "Cavity").

    Parameters
    ----------
    V : float
        Forward speed [m/s].
    L : float
        Vehicle length [m].
    Rn : float
        Cavitator radius [m].
    sigma : float
        Cavitation number [-].
    Cx0 : float
        Cavitator drag coefficient at ``sigma = 0`` [-].
    k_Rc : float
        Cavity-radius scale [-] (1 nominal).

    Returns
    -------
    Cavity
        ``Rc`` [m] and ``dRc`` [m/s].
    """
    Rk = Rn * np.sqrt(Cx0 * (1.0 + sigma) / sigma)
    Lc = Rn * (1.92 / sigma - 3.0)
    X = 1.0 - L / Lc
    a = 1.0 - 4.5 * sigma / (1.0 + sigma)
    Rc = Rk * np.sqrt(1.0 - a * abs(X) ** (40.0 / 17.0))
    dRc = -(20.0 / 17.0) * (Cx0 * (1.0 + sigma) / sigma) * V * a * (Rn**2 / (Lc * Rc)) \
        * abs(X) ** (23.0 / 17.0)
    return Cavity(Rc=float(k_Rc * Rc), dRc=float(k_Rc * dRc))


NO_CONTACT = (0.0, 0.0)
"""``(pi1, pi3)`` inside the cavity: :func:`scheduling_parameters` returns this one tuple, so a
caller may recognise it by identity."""


def scheduling_parameters(delta: float, V: float, L: float, R: float, m: float,
                          cav: Cavity) -> tuple[float, float]:
    """Scheduling parameters ``(pi1, pi3)`` of the LPV form for a transom offset ``delta``.

    Parameters
    ----------
    delta : float
        Transom offset from the delayed cavity axis ``z(t) + L theta(t) - z(t - tau)`` [m].
    V, L, R, m : float
        Speed [m/s], length [m], vehicle radius [m], density ratio [-].
    cav : Cavity
        Cavity radius and rate of the design model.

    Returns
    -------
    tuple of float
        ``(pi1, pi3)`` [1/s^2, 1/s^2 per m of offset]; both zero inside the cavity and
        non-negative in contact (vehicle-model.md, "LPV time-delay form").
    """
    gap = cav.Rc - R
    if delta > gap:
        h = (delta - gap) / R
        gamma2 = -cav.dRc / V
    elif delta < -gap:
        h = (-delta - gap) / R
        gamma2 = cav.dRc / V
    else:
        return NO_CONTACT
    Rp = gap / R
    gamma1 = (1.0 + h) / (1.0 + 2.0 * h) * (1.0 - (Rp / (h + Rp)) ** 2)
    pi1 = V**2 * gamma1 / (m * L)
    pi3 = pi1 * gamma2 / delta
    return float(pi1), float(pi3)


class DesignModel:
    """Continuous LPV time-delay design model built from nominal vehicle parameters.

    Parameters
    ----------
    V, L, R, Rn, m, n, sigma, Cx0, g : float
        Vehicle parameters of vehicle-model.md [SI].
    k_Rc : float
        Cavity-radius scale assumed by the controller [-].
    cavitator_in_A : bool
        Include the cavitator angle of attack in ``A(1,1)`` (default of the spec).

    Attributes
    ----------
    M, A2, B2 : ndarray, shape (2, 2)
        Mass matrix, velocity and input matrices of the (w, q) equations (normalised units).
    a, b : ndarray, shape (2, 2)
        ``M^-1 A2`` [1/s, m/s] and ``M^-1 B2`` [m/s^2/rad, 1/s^2/rad].
    e : ndarray, shape (2,)
        ``M^-1 [1; L]``, planing-force input direction.
    u_trim : ndarray, shape (2,)
        Inputs [rad] that cancel gravity at ``w = q = 0`` (``B2 u = -F_grav``).
    tau : float
        Memory delay ``L / V`` [s].
    """

    def __init__(self, V: float = 75.0, L: float = 1.8, R: float = 0.0508, Rn: float = 0.0191,
                 m: float = 2.0, n: float = 0.5, sigma: float = 0.03, Cx0: float = 0.82,
                 g: float = 9.81, k_Rc: float = 1.0, cavitator_in_A: bool = True) -> None:
        self.V, self.L, self.R, self.m, self.g = V, L, R, m, g
        Cx = Cx0 * (1.0 + sigma)
        C = 0.5 * Cx * (Rn / R) ** 2
        self.C = C
        self.M = np.array([[7.0 / 9.0, 17.0 * L / 36.0],
                           [17.0 * L / 36.0, 11.0 * R**2 / 60.0 + 133.0 * L**2 / 405.0]])
        a11 = -(1.0 + n) / (m * L) if cavitator_in_A else -n / (m * L)
        self.A2 = C * V * np.array([[a11, -n / m + 7.0 / (9.0 * C)],
                                    [-n / m, -n * L / m + 17.0 * L / (36.0 * C)]])
        self.B2 = C * V**2 * np.array([[-n / (m * L), -1.0 / (m * L)], [-n / m, 0.0]])
        self.F_grav = np.array([7.0 / 9.0, 17.0 * L / 36.0]) * g
        Minv = np.linalg.inv(self.M)
        self.a = Minv @ self.A2
        self.b = Minv @ self.B2
        self.e = Minv @ np.array([1.0, L])
        self.u_trim = np.linalg.solve(self.B2, -self.F_grav)
        self.b_inv = np.linalg.inv(self.b)
        self.tau = L / V
        self.cav = cavity(V, L, Rn, sigma, Cx0, k_Rc)

    # -- LPV matrices -------------------------------------------------------------------

    @classmethod
    def of(cls, vehicle) -> "DesignModel":
        """The design model of a vehicle settings group
        (:class:`~scv_qmm.setting_groups.VehicleSettings`; its fields are this constructor's
        arguments)."""
        return cls(**{f: getattr(vehicle, f) for f in vehicle.__dataclass_fields__})
    def A(self, pi1: float, pi3: float) -> np.ndarray:
        """Current-state matrix ``A(pi)``, shape (4, 4) [SI]."""
        e1, e2 = self.e
        a, V, L = self.a, self.V, self.L
        return np.array([[0.0, 1.0, -V, 0.0],
                         [-e1 * pi3, a[0, 0], -e1 * (pi1 + L * pi3), a[0, 1]],
                         [0.0, 0.0, 0.0, 1.0],
                         [-e2 * pi3, a[1, 0], -e2 * (pi1 + L * pi3), a[1, 1]]])

    def A_d(self, pi1: float, pi3: float) -> np.ndarray:
        """Delayed-state matrix ``A_d(pi)``, shape (4, 4) [SI]; its q column is zero."""
        row = np.array([pi3, -pi1 / self.V, pi1, 0.0])
        Ad = np.zeros((4, 4))
        Ad[1] = self.e[0] * row
        Ad[3] = self.e[1] * row
        return Ad

    @property
    def B(self) -> np.ndarray:
        """Input matrix ``B``, shape (4, 2) [SI]."""
        Bm = np.zeros((4, 2))
        Bm[1] = self.b[0]
        Bm[3] = self.b[1]
        return Bm

    def planing_force(self, pi1: float, pi3: float, x: np.ndarray, xd: np.ndarray) -> float:
        """Normalised planing force of the LPV form [m/s^2] (for checks and tests)."""
        return float(-pi1 * (x[2] - xd[2] + xd[1] / self.V) - pi3 * (x[0] + self.L * x[2] - xd[0]))

    def pi_from_states(self, x: np.ndarray, x_delayed: np.ndarray) -> tuple[float, float]:
        """Scheduling parameters from the state and the state ``tau`` earlier.

        Parameters
        ----------
        x, x_delayed : ndarray, shape (4,)
            ``[z, w, theta, q]`` now and ``tau`` earlier (absolute, not deviations).

        Returns
        -------
        tuple of float
            ``(pi1, pi3)`` of the controller's cavity model, unclipped.
        """
        delta = x[0] + self.L * x[2] - x_delayed[0]
        return scheduling_parameters(delta, self.V, self.L, self.R, self.m, self.cav)

    def feed_forward(self, q_r: float, dq_r: float) -> np.ndarray:
        """Planing-free feed-forward for a reference with ``w_r = 0``, ``q_r``, ``dq_r``.

        ``u_ff = u_trim + (M^-1 B2)^-1 [-a12 q_r; dq_r - a22 q_r]`` (qmm-controller.md).

        Parameters
        ----------
        q_r : float or ndarray
            Reference pitch rate [rad/s].
        dq_r : float or ndarray
            Reference pitch acceleration [rad/s^2] (same shape as ``q_r``).

        Returns
        -------
        ndarray, shape (2,) + shape(q_r)
            Absolute feed-forward deflections [rad] (includes the trim).
        """
        q_r, dq_r = np.asarray(q_r, dtype=float), np.asarray(dq_r, dtype=float)
        rhs = np.array([-self.a[0, 1] * q_r, dq_r - self.a[1, 1] * q_r])
        ut = self.u_trim.reshape((2,) + (1,) * q_r.ndim)
        return ut + np.tensordot(self.b_inv, rhs, 1)
