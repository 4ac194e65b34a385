"""Vehicle parameters of the supercavitating-vehicle benchmark, their validation and the
constants derived from them (cavity at the transom, matrices, gains).

Everything here depends on the parameters alone; the sub-models (:mod:`.planing`,
:mod:`.dynamics`, :mod:`.lpv`) import this module and none of them is imported by it.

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
from dataclasses import dataclass, field, fields
from functools import cached_property

import numpy as np

from .cavity import logvinovich
from .errors import ParameterError

__all__ = [
    "VehicleParams", "PlantConstants", "build_constants", "cavity", "mass_matrix",
    "damping_matrix", "input_matrix", "gravity_force",
]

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


def _param(default, unit: str | None, description: str, vmin: float | None = None):
    """A vehicle parameter with the FMU parameter it becomes (``metadata["fmu"]``: unit,
    description, minimum): the plant FMU declares its vehicle parameters from these fields."""
    return field(default=default, metadata={"fmu": (unit, description, vmin)})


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

    g: float = _param(9.81, "m/s2", "gravitational acceleration")
    """Gravitational acceleration [m/s^2], >= 0."""
    m: float = _param(2.0, "1", "vehicle/water density ratio", 0.0)
    """Vehicle/water density ratio [-], > 0."""
    n: float = _param(0.5, "1", "fin effectiveness", 0.0)
    """Fin effectiveness relative to the cavitator [-], >= 0 (> 0 for a trim to exist)."""
    Rn: float = _param(0.0191, "m", "cavitator radius", 0.0)
    """Cavitator radius [m], > 0."""
    R: float = _param(0.0508, "m", "vehicle radius", 0.0)
    """Vehicle (transom) radius [m], > 0 and < Rc(L)."""
    L: float = _param(1.8, "m", "vehicle length", 0.0)
    """Vehicle length, cavitator to transom [m], > 0."""
    V: float = _param(75.0, "m/s", "forward speed (constant)", 0.0)
    """Forward speed, constant [m/s], > 0."""
    sigma: float = _param(0.03, "1", "cavitation number", 0.0)
    """Cavitation number [-], in (0, 0.64)."""
    Cx0: float = _param(0.82, "1", "cavitator drag coefficient at sigma = 0", 0.0)
    """Cavitator drag coefficient at sigma = 0 [-], > 0."""
    k_Rc: float = _param(1.0, "1", "cavity-radius scale (0.8 / 1.2 = the paper's -20 % / +20 %)",
                         0.0)
    """Cavity-radius scale applied to Rc and dRc/dt [-], > 0 (0.8/1.2: paper's -/+20 %)."""
    cavitator_in_a11: bool = _param(True, None, "include the cavitator's angle of attack in A(1,1) "
                                    "(false: fins-only variant)")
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
    def constants(self) -> PlantConstants:
        """All derived constants (cavity, matrices, gains), computed once per instance.

        Raises
        ------
        ParameterError
            If :meth:`problems` is not empty.
        """
        self.validate()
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

    def validate(self) -> VehicleParams:
        """Raise :class:`ParameterError` listing every problem; return ``self`` if none."""
        probs = self.problems()
        if probs:
            raise ParameterError("invalid vehicle parameters: " + "; ".join(probs))
        return self

    def as_dict(self) -> dict[str, float | bool]:
        """Field values by name (for logging and serialisation)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


# ---------------------------------------------------------------------- derived constants
def cavity(p: VehicleParams) -> tuple[float, float]:
    """Cavity radius and its rate at the transom, scaled by ``p.k_Rc``.

    Parameters
    ----------
    p : VehicleParams
        Vehicle parameters.

    Returns
    -------
    Rc : float
        ``k_Rc * Rc(L)`` [m]; nominal 0.090175 m.
    dRc : float
        ``k_Rc * dRc(L)`` [m/s]; nominal -3.2965 m/s.

    References
    ----------
    .. [1] Dzielski & Kurdila (2003); perturbation ``k_Rc`` as in the time-delay LPV paper.
    """
    shape = logvinovich(p.Rn, p.sigma, p.Cx0, p.V, p.L)
    return p.k_Rc * shape.Rc, p.k_Rc * shape.dRc


def mass_matrix(p: VehicleParams) -> np.ndarray:
    """Normalised mass matrix ``M`` (2, 2) [-, m; m, m^2] (uses the corrected 11 R^2/60).

    References
    ----------
    .. [1] Dzielski & Kurdila (2003); the paper's 11/16 R^2 is a typo.
    """
    L, R = p.L, p.R
    return np.array([[7.0 / 9.0, 17.0 * L / 36.0],
                     [17.0 * L / 36.0, 11.0 * R * R / 60.0 + 133.0 * L * L / 405.0]])


def damping_matrix(p: VehicleParams) -> np.ndarray:
    """State matrix ``A`` (2, 2) acting on ``[w, q]`` [1/s, m/s; 1/s, m/s].

    ``A(1,1) = -(1+n) C V/(m L)`` with ``p.cavitator_in_a11`` (default), else ``-n C V/(m L)``.
    """
    C, V, m, n, L = p.C, p.V, p.m, p.n, p.L
    a11 = -((1.0 + n) if p.cavitator_in_a11 else n) / (m * L)
    return C * V * np.array([[a11, -n / m + 7.0 / (9.0 * C)],
                             [-n / m, -n * L / m + 17.0 * L / (36.0 * C)]])


def input_matrix(p: VehicleParams) -> np.ndarray:
    """Input matrix ``B`` (2, 2) acting on ``[delta_f, delta_c]`` [m/s^2/rad; m^2/s^2/rad]."""
    C, V, m, n, L = p.C, p.V, p.m, p.n, p.L
    return C * V * V * np.array([[-n / (m * L), -1.0 / (m * L)], [-n / m, 0.0]])


def gravity_force(p: VehicleParams) -> np.ndarray:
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


def build_constants(p: VehicleParams) -> PlantConstants:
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
