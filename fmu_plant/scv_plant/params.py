"""Vehicle parameters of the supercavitating-vehicle benchmark and their validation.

References
----------
.. [1] J. Dzielski and A. Kurdila, "A benchmark control problem for supercavitating vehicles and
   an initial investigation of solutions", Journal of Vibration and Control 9 (2003) 791-804.
.. [2] B. Vanek, J. Bokor, G. Balas and R. Arndt, "Longitudinal motion control of a high-speed
   supercavitation vehicle", Journal of Vibration and Control 13 (2007) 159-184.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from functools import cached_property
from typing import TYPE_CHECKING

from .cavity import logvinovich
from .errors import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from .dynamics import PlantConstants

__all__ = ["VehicleParams"]

# (field, must be > 0 (True) or >= 0 (False), unit, meaning) of the float parameters
_FLOAT_RULES: tuple[tuple[str, bool, str, str], ...] = (
    ("g", False, "m/s^2", "gravity"),
    ("m", True, "-", "vehicle/water density ratio"),
    ("n", False, "-", "fin effectiveness"),
    ("Rn", True, "m", "cavitator radius"),
    ("R", True, "m", "vehicle radius"),
    ("L", True, "m", "vehicle length"),
    ("V", True, "m/s", "forward speed"),
    ("sigma", True, "-", "cavitation number"),
    ("Cx0", True, "-", "cavitator drag coefficient"),
    ("k_Rc", True, "-", "cavity-radius scale"),
)


@dataclass(frozen=True)
class VehicleParams:
    """Parameters of the longitudinal supercavitating-vehicle model (defaults = benchmark).

    Construction never raises; call :meth:`problems` (list of messages) or :meth:`validate`
    (raises :class:`ParameterError`).  Derived quantities are in :attr:`constants`.

    References
    ----------
    .. [1] Dzielski & Kurdila (2003), benchmark parameters.
    .. [2] Vanek, Bokor & Balas (2007), memory-effect planing model.
    """

    g: float = 9.81
    """Gravitational acceleration [m/s^2], >= 0."""
    m: float = 2.0
    """Vehicle/water density ratio [-], > 0."""
    n: float = 0.5
    """Fin effectiveness relative to the cavitator [-], >= 0 (> 0 for a trim to exist)."""
    Rn: float = 0.0191
    """Cavitator radius [m], > 0."""
    R: float = 0.0508
    """Vehicle (transom) radius [m], > 0 and < Rc(L)."""
    L: float = 1.8
    """Vehicle length, cavitator to transom [m], > 0."""
    V: float = 75.0
    """Forward speed, constant [m/s], > 0."""
    sigma: float = 0.03
    """Cavitation number [-], in (0, 0.64)."""
    Cx0: float = 0.82
    """Cavitator drag coefficient at sigma = 0 [-], > 0."""
    k_Rc: float = 1.0
    """Cavity-radius scale applied to Rc and dRc/dt [-], > 0 (0.8/1.2: paper's -/+20 %)."""
    cavitator_in_a11: bool = True
    """Include the cavitator's angle-of-attack term in A(1,1) (-(1+n)CV/(mL)); False gives the
    fins-only variant -nCV/(mL)."""

    # ------------------------------------------------------------------ derived, cheap
    @property
    def tau(self) -> float:
        """Memory-effect delay ``L/V`` [s] (nominal 0.024 s)."""
        return self.L / self.V

    @property
    def Cx(self) -> float:
        """Cavitator drag coefficient ``Cx0 (1+sigma)`` [-]."""
        return self.Cx0 * (1.0 + self.sigma)

    @property
    def C(self) -> float:
        """Lift coefficient ``0.5 Cx (Rn/R)^2`` [-] (nominal 0.0596981)."""
        return 0.5 * self.Cx * (self.Rn / self.R) ** 2

    @cached_property
    def constants(self) -> "PlantConstants":
        """All derived constants (cavity, matrices, gains), computed once per instance.

        Raises
        ------
        ParameterError
            If :meth:`problems` is not empty.
        """
        self.validate()
        from .dynamics import build_constants

        return build_constants(self)

    # ------------------------------------------------------------------ validation
    def problems(self) -> list[str]:
        """All parameter problems at once, each message naming the parameter.

        Returns
        -------
        list of str
            Empty when the parameters are physical.
        """
        out: list[str] = []
        for name, strict, unit, meaning in _FLOAT_RULES:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real):
                out.append(f"{name} ({meaning}) = {v!r}: must be a real number [{unit}]")
            elif not math.isfinite(v):
                out.append(f"{name} ({meaning}) = {v!r}: must be finite [{unit}]")
            elif strict and v <= 0.0:
                out.append(f"{name} ({meaning}) = {v!r} {unit}: must be > 0")
            elif not strict and v < 0.0:
                out.append(f"{name} ({meaning}) = {v!r} {unit}: must be >= 0")
        if not isinstance(self.cavitator_in_a11, bool):
            out.append(f"cavitator_in_a11 = {self.cavitator_in_a11!r}: must be True or False")
        if out:
            return out  # the cavity check needs sane inputs
        cav = logvinovich(self.Rn, self.sigma, self.Cx0, self.V, self.L)
        if cav.Lc <= 0.0:
            out.append(
                f"sigma = {self.sigma!r}: cavity half-length Lc = Rn (1.92/sigma - 3) = "
                f"{cav.Lc:.6g} m must be > 0 (needs sigma < 0.64)"
            )
        elif cav.radicand <= 0.0:
            out.append(
                f"L = {self.L!r} m: the cavity (half-length Lc = {cav.Lc:.6g} m, closes at "
                f"~{2 * cav.Lc:.6g} m) has closed before the transom; reduce L or sigma"
            )
        else:
            Rc = self.k_Rc * cav.Rc
            dRc = self.k_Rc * cav.dRc
            if not (math.isfinite(Rc) and math.isfinite(dRc)):
                out.append(
                    f"k_Rc = {self.k_Rc!r}: the scaled cavity radius {Rc!r} m or its rate "
                    f"{dRc!r} m/s is not a finite number; use a cavity-radius scale of order 1 "
                    f"(0.8 / 1.2 are the paper's -20 % / +20 %)")
            elif self.R >= Rc:
                out.append(
                    f"R = {self.R!r} m: vehicle radius must be smaller than the cavity radius "
                    f"at the transom, k_Rc*Rc(L) = {Rc:.6g} m (k_Rc = {self.k_Rc!r}, "
                    f"L = {self.L!r} m, sigma = {self.sigma!r}): the vehicle does not fit its "
                    f"cavity"
                )
        return out

    def validate(self) -> "VehicleParams":
        """Raise :class:`ParameterError` listing every problem; return ``self`` if none."""
        probs = self.problems()
        if probs:
            raise ParameterError("invalid vehicle parameters: " + "; ".join(probs))
        return self

    def as_dict(self) -> dict[str, float | bool]:
        """Field values by name (for logging and serialisation)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}
