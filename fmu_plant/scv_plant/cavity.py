"""Cavity shape at the planing location (Logvinovich independence principle).

The cavity radius ``Rc`` and its contraction rate ``dRc`` are evaluated at the transom, a
distance ``L`` behind the cavitator, from plain floats (this module imports nothing of the
package).  :func:`scv_plant.params.cavity` scales both by ``k_Rc`` for the paper's +-20 % cavity
perturbations.

References
----------
.. [1] J. Dzielski and A. Kurdila, "A benchmark control problem for supercavitating vehicles and
   an initial investigation of solutions", Journal of Vibration and Control 9 (2003) 791-804.
.. [2] B. Vanek, J. Bokor, G. Balas and R. Arndt, "Longitudinal motion control of a high-speed
   supercavitation vehicle", Journal of Vibration and Control 13 (2007) 159-184.
"""

from __future__ import annotations

import math
from typing import NamedTuple

__all__ = ["CavityShape", "logvinovich"]


class CavityShape(NamedTuple):
    """Intermediate and final cavity quantities at ``x = L`` (unscaled by ``k_Rc``).

    Attributes
    ----------
    Rk : float
        Maximum cavity radius [m].
    Lc : float
        Cavity half-length [m] (the cavity is widest at ``x = Lc``).
    X : float
        Normalised position ``1 - L/Lc`` [-].
    a : float
        Logvinovich shape coefficient ``1 - 4.5 sigma/(1+sigma)`` [-].
    radicand : float
        ``1 - a |X|^(40/17)``; negative means the cavity has closed before ``x = L``.
    Rc : float
        Cavity radius at ``x = L`` [m] (``nan`` if ``radicand <= 0``).
    dRc : float
        Rate of change of the cavity radius at ``x = L`` [m/s] (negative: contracting).
    """

    Rk: float
    Lc: float
    X: float
    a: float
    radicand: float
    Rc: float
    dRc: float


def logvinovich(Rn: float, sigma: float, Cx0: float, V: float, L: float) -> CavityShape:
    """Logvinovich cavity radius and contraction rate at distance ``L`` behind the cavitator.

    Parameters
    ----------
    Rn : float
        Cavitator radius [m], > 0.
    sigma : float
        Cavitation number [-], in (0, 0.64) for a positive cavity length.
    Cx0 : float
        Cavitator drag coefficient at ``sigma = 0`` [-], > 0.
    V : float
        Forward speed [m/s], > 0.
    L : float
        Distance cavitator-transom (vehicle length) [m], > 0.

    Returns
    -------
    CavityShape
        All intermediate quantities; ``Rc``/``dRc`` are ``nan`` when the cavity is closed at
        ``L`` (callers validate through :meth:`VehicleParams.problems`).

    Notes
    -----
    ::

        Rk  = Rn sqrt(Cx0 (1+sigma)/sigma)        Lc = Rn (1.92/sigma - 3)
        X   = 1 - L/Lc                            a  = 1 - 4.5 sigma/(1+sigma)
        Rc  = Rk sqrt(1 - a |X|^(40/17))
        dRc = -(20/17) (Cx0 (1+sigma)/sigma) V a Rn^2/(Lc Rc) |X|^(23/17)

    References
    ----------
    .. [1] Dzielski & Kurdila (2003), cavity model of the benchmark.
    """
    ratio = Cx0 * (1.0 + sigma) / sigma
    Rk = Rn * math.sqrt(ratio)
    Lc = Rn * (1.92 / sigma - 3.0)
    X = 1.0 - L / Lc
    a = 1.0 - 4.5 * sigma / (1.0 + sigma)
    radicand = 1.0 - a * abs(X) ** (40.0 / 17.0)
    if radicand <= 0.0 or Lc <= 0.0:
        return CavityShape(Rk, Lc, X, a, radicand, math.nan, math.nan)
    Rc = Rk * math.sqrt(radicand)
    dRc = -(20.0 / 17.0) * ratio * V * a * (Rn * Rn / (Lc * Rc)) * abs(X) ** (23.0 / 17.0)
    return CavityShape(Rk, Lc, X, a, radicand, Rc, dRc)
