"""Planing force of the transom on the cavity wall, with the cavity's memory effect.

The cavity at the transom was formed by the cavitator ``tau = L/V`` seconds earlier, so its axis
sits at the delayed depth ``z(t - tau)``.  All quantities are evaluated from the current state and
the delayed ``(z, w, theta)``.

References
----------
.. [1] J. Dzielski and A. Kurdila, "A benchmark control problem for supercavitating vehicles and
   an initial investigation of solutions", Journal of Vibration and Control 9 (2003) 791-804.
.. [2] B. Vanek, J. Bokor, G. Balas and R. Arndt, "Longitudinal motion control of a high-speed
   supercavitation vehicle", Journal of Vibration and Control 13 (2007) 159-184 (memory-effect
   form of the planing force used here).
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

from .params import VehicleParams

__all__ = ["Planing", "gamma1", "planing", "BOTTOM", "TOP", "INSIDE"]

BOTTOM = 1
"""Contact flag: transom touches the lower cavity wall (``Delta > Rc - R``)."""
TOP = -1
"""Contact flag: transom touches the upper cavity wall (``Delta < -(Rc - R)``)."""
INSIDE = 0
"""Contact flag: transom inside the cavity, no planing force."""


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
    """Planing-force shape factor ``(1+h')/(1+2h') [1 - (R'/(h'+R'))^2]`` [-].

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


def planing(x: Sequence[float], x_delayed: Sequence[float], p: VehicleParams) -> Planing:
    """Planing force with memory effect (corrected contact conditions and force).

    Parameters
    ----------
    x : sequence of float, shape (4,) or (3,)
        Current ``[z [m], w [m/s], theta [rad], (q [rad/s])]``; ``w`` and ``q`` are unused.
    x_delayed : sequence of float, shape (3,)
        ``[z(t-tau) [m], w(t-tau) [m/s], theta(t-tau) [rad]]``.
    p : VehicleParams
        Vehicle parameters (``Rc``, ``dRc`` include ``k_Rc``).

    Returns
    -------
    Planing
        Force, contact flag, immersion, planing angle and offset.

    Notes
    -----
    ::

        Delta = z + L theta - z(t-tau)
        bottom  Delta >  Rc-R : h' = (Delta-(Rc-R))/R,  alpha = theta-theta(t-tau)+(w(t-tau)-dRc)/V
        top     Delta < -(Rc-R): h' = (-Delta-(Rc-R))/R, alpha = theta-theta(t-tau)+(w(t-tau)+dRc)/V
        F_p = -(V^2/(m L)) gamma1(h') alpha,  0 inside

    The paper's condition (5) swaps ``R`` and ``Rc`` and its force (6) prints ``Rc^2`` for
    ``R^2``; this is the corrected form.  ``F_p`` is continuous at contact onset (``h' = 0``).

    References
    ----------
    .. [1] Dzielski & Kurdila (2003); .. [2] Vanek, Bokor & Balas (2007).
    """
    k = p.constants
    z, theta = float(x[0]), float(x[2])
    zd, wd, thd = float(x_delayed[0]), float(x_delayed[1]), float(x_delayed[2])
    delta = z + k.L * theta - zd
    if delta > k.gap:
        h = (delta - k.gap) * k.inv_R
        alpha = theta - thd + (wd - k.dRc) * k.inv_V
        contact = BOTTOM
    elif delta < -k.gap:
        h = (-delta - k.gap) * k.inv_R
        alpha = theta - thd + (wd + k.dRc) * k.inv_V
        contact = TOP
    else:
        return Planing(0.0, INSIDE, 0.0, 0.0, delta)
    return Planing(-k.K * gamma1(h, k.R_rel) * alpha, contact, h, alpha, delta)
