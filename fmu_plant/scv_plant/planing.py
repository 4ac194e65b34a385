"""Planing force of the transom on the cavity wall, with the cavity's memory effect.

The cavity at the transom was formed by the cavitator ``tau = L/V`` seconds earlier, so its axis
sits at the delayed depth ``z(t - tau)``.  All quantities are evaluated from the current state and
the delayed ``(z, w, theta)``.

The force is written once, in :func:`planing_force` (a plain-float function built from the
constants, so that every RK4 stage of the fast path can call it); :func:`planing`, the pure
right-hand side, the integrator kernels and the LPV scheduling all evaluate it through that
function.

References
----------
.. [1] J. Dzielski and A. Kurdila, "A benchmark control problem for supercavitating vehicles and
   an initial investigation of solutions", Journal of Vibration and Control 9 (2003) 791-804.
.. [2] B. Vanek, J. Bokor, G. Balas and R. Arndt, "Longitudinal motion control of a high-speed
   supercavitation vehicle", Journal of Vibration and Control 13 (2007) 159-184 (memory-effect
   form of the planing force used here).
"""

from __future__ import annotations

from typing import Callable, NamedTuple, Sequence, TypeVar

from .params import PlantConstants, VehicleParams

__all__ = [
    "Planing", "PlaningForce", "gamma1", "planing", "planing_force", "delayed_angles", "BOTTOM",
    "TOP", "INSIDE",
]

BOTTOM = 1
"""Contact flag: transom touches the lower cavity wall (``Delta > Rc - R``)."""
TOP = -1
"""Contact flag: transom touches the upper cavity wall (``Delta < -(Rc - R)``)."""
INSIDE = 0
"""Contact flag: transom inside the cavity, no planing force."""

PlaningForce = Callable[[float, float, float, float], tuple[float, int]]
"""``force(Delta, theta, a_bottom, a_top) -> (F_p, contact)``, see :func:`planing_force`."""

_T = TypeVar("_T")


class Planing(NamedTuple):
    """Planing-force evaluation.

    Attributes
    ----------
    F_p : float
        Planing force per mass unit ``m rho pi R^2 L`` [m/s^2], positive down.
    contact : int
        ``BOTTOM`` (+1), ``TOP`` (-1) or ``INSIDE`` (0).
    h_imm : float
        Normalised immersion ``h'`` [-] (0 inside the cavity).
    alpha : float
        Planing angle [rad] (0 inside the cavity).
    Delta : float
        Transom offset from the delayed cavity axis ``z + L theta - z(t-tau)`` [m].
    """

    F_p: float
    contact: int
    h_imm: float
    alpha: float
    Delta: float


def gamma1(h_imm: float, R_rel: float) -> float:
    """Planing-force shape factor ``(1+h')/(1+2h') [1 - (R'/(h'+R'))^2]`` [-] (spec form).

    The analysis form of the factor (its maximum bounds the LPV parameter ``pi1``); the force
    itself evaluates the same factor in ``|Delta|`` inside :func:`planing_force`.

    Parameters
    ----------
    h_imm : float
        Immersion ``h' >= 0`` [-].
    R_rel : float
        ``R' = (Rc - R)/R > 0`` [-].

    Returns
    -------
    float
        0 at ``h' = 0``; nominal maximum 0.55355 at ``h' = 1.79``.
    """
    r = R_rel / (h_imm + R_rel)
    return (1.0 + h_imm) / (1.0 + 2.0 * h_imm) * (1.0 - r * r)


def delayed_angles(w_delayed: _T, theta_delayed: _T, k: PlantConstants) -> tuple[_T, _T]:
    """The delayed parts of the planing angle, for bottom and top contact.

    Parameters
    ----------
    w_delayed, theta_delayed : float or numpy.ndarray
        ``w(t-tau)`` [m/s] and ``theta(t-tau)`` [rad] (floats, or arrays of stage values).
    k : PlantConstants

    Returns
    -------
    a_bottom, a_top : float or numpy.ndarray
        ``(w(t-tau) - dRc)/V - theta(t-tau)`` and ``(w(t-tau) + dRc)/V - theta(t-tau)`` [rad]:
        the planing angle is ``alpha = theta + a_bottom`` (bottom) or ``theta + a_top`` (top).
    """
    return ((w_delayed - k.dRc) * k.inv_V - theta_delayed,
            (w_delayed + k.dRc) * k.inv_V - theta_delayed)


def planing_force(k: PlantConstants) -> PlaningForce:
    """The planing force of the constants ``k`` as a plain-float function (the one definition).

    Parameters
    ----------
    k : PlantConstants

    Returns
    -------
    force : callable
        ``force(Delta, theta, a_bottom, a_top) -> (F_p, contact)`` with ``Delta = z + L theta -
        z(t-tau)`` [m], ``theta`` [rad] and the delayed angles of :func:`delayed_angles` [rad];
        ``F_p`` [m/s^2] and the contact flag.  Pure; floats in, floats out, the constants bound
        once (the RK4 kernels call it at every stage).

    Notes
    -----
    ::

        bottom  Delta >  Rc-R : h' = (Delta-(Rc-R))/R,  alpha = theta-theta(t-tau)+(w(t-tau)-dRc)/V
        top     Delta < -(Rc-R): h' = (-Delta-(Rc-R))/R, alpha = theta-theta(t-tau)+(w(t-tau)+dRc)/V
        F_p = -(V^2/(m L)) gamma1(h') alpha,  0 inside

    ``gamma1`` is evaluated in ``a = |Delta|``: ``h' + R' = a/R`` and ``R'/(h'+R') = (Rc-R)/a``,
    so ``gamma1 = (a + R - gap)/(2a + R - 2 gap) (1 - gap^2/a^2)`` with ``gap = Rc - R``.
    ``F_p`` is linear in ``alpha``: the LPV parameter ``pi1`` is ``-F_p`` at unit angle
    (:func:`scv_plant.lpv.scheduling`).  The paper's condition (5) swaps ``R`` and ``Rc`` and its
    force (6) prints ``Rc^2`` for ``R^2``; this is the corrected form.

    References
    ----------
    .. [1] Dzielski & Kurdila (2003); .. [2] Vanek, Bokor & Balas (2007).
    """
    gap = k.gap
    mgap, R = -gap, gap / k.R_rel
    c1, c2, g2, mK = R - gap, R - 2.0 * gap, gap * gap, -k.K
    bottom, top, inside = BOTTOM, TOP, INSIDE

    def force(d: float, theta: float, a_bottom: float, a_top: float) -> tuple[float, int]:
        if d > gap:
            return mK * (d + c1) / (d + d + c2) * (1.0 - g2 / (d * d)) * (theta + a_bottom), bottom
        if d < mgap:
            return mK * (c1 - d) / (c2 - d - d) * (1.0 - g2 / (d * d)) * (theta + a_top), top
        return 0.0, inside

    return force


def planing(x: Sequence[float], x_delayed: Sequence[float], p: VehicleParams,
            force: PlaningForce | None = None) -> Planing:
    """Planing force with memory effect, with its contact flag, immersion and angle.

    Parameters
    ----------
    x : sequence of float, shape (4,) or (3,)
        Current ``[z [m], w [m/s], theta [rad], (q [rad/s])]``; ``w`` and ``q`` are unused.
    x_delayed : sequence of float, shape (3,)
        ``[z(t-tau) [m], w(t-tau) [m/s], theta(t-tau) [rad]]``.
    p : VehicleParams
        Vehicle parameters (``Rc``, ``dRc`` include ``k_Rc``).
    force : callable, optional
        ``planing_force(p.constants)``, if the caller keeps one (saves building it).

    Returns
    -------
    Planing
        Force, contact flag, immersion, planing angle and offset.

    References
    ----------
    .. [1] Dzielski & Kurdila (2003); .. [2] Vanek, Bokor & Balas (2007).
    """
    k = p.constants
    z, theta = float(x[0]), float(x[2])
    zd, wd, thd = float(x_delayed[0]), float(x_delayed[1]), float(x_delayed[2])
    delta = z + k.L * theta - zd
    a_bottom, a_top = delayed_angles(wd, thd, k)
    F_p, contact = (force or planing_force(k))(delta, theta, a_bottom, a_top)
    if contact == BOTTOM:
        return Planing(F_p, contact, (delta - k.gap) * k.inv_R, theta + a_bottom, delta)
    if contact == TOP:
        return Planing(F_p, contact, (-delta - k.gap) * k.inv_R, theta + a_top, delta)
    return Planing(0.0, INSIDE, 0.0, 0.0, delta)
