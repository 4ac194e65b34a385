"""Controller settings: one frozen dataclass, validated as a whole.

``ControllerSettings.problems()`` returns every problem found (each message names the field
and the fix); :class:`~scv_qmm.controller.QMMController` raises :class:`SettingsError` with
all of them.

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Union

import numpy as np

__all__ = ["ControllerSettings", "SettingsError"]

Vec = Union[float, tuple]

_CHOICES = {
    "polytope": ("box", "hull"),
    "reference": ("quintic", "rate_limit", "governor", "raw"),
    "scheduling": ("measured", "input"),
    "mode": ("exact", "realtime", "augmented", "exact_augmented", "realtime_augmented"),
    "delay_weight": ("subspace", "bounded"),
    "command_latency": ("auto", "0", "1"),
}


_MAY_BE_ZERO = ("eps",)

MAX_DELAY_SAMPLES = 64
"""Largest cavity delay ``d = round(L / V / Ts)`` in samples: the delayed-state history and
the augmented model grow with d, so ``Ts`` is bounded below by ``L / V / 64.5`` (0.37 ms with
the defaults L = 1.8 m, V = 75 m/s; the default Ts = 8 ms gives d = 3)."""


MODES = _CHOICES["mode"]
"""Online modes of the controller (``ControllerSettings.mode``)."""


class SettingsError(ValueError):
    """Invalid controller settings or an unusable saved controller state."""


@dataclass(frozen=True)
class ControllerSettings:
    """Settings of the QMM controller (SI units, angles in rad)."""

    Ts: float = 0.008
    """Sample time [s]; the command is held over ``[t_k, t_k + Ts)``."""
    u_max: Vec = float(np.deg2rad(20.0))
    """Absolute deflection bound [rad], scalar or ``(delta_f, delta_c)``; includes the trim."""
    q1: tuple = (1.0, 1.0, 1.0, 1.0)
    """State weight Q1: 4 diagonal entries or a symmetric PSD 4x4 nested tuple [SI]."""
    r: tuple = (1.0, 1.0)
    """Input weight R: 2 diagonal entries or a symmetric PSD 2x2 nested tuple [1/rad^2]."""
    polytope: str = "box"
    """Vertex set: ``"box"`` (paper, 4 vertices) or ``"hull"`` (5-vertex hull, k_Rc 0.8..1.2)."""
    reference: str = "quintic"
    """Reference shaping: ``"quintic"`` (default), ``"rate_limit"``, ``"governor"``, ``"raw"``."""
    Tm: float = 1.0
    """Shortest duration of the quintic depth transition [s]."""
    ff_fraction: float = 0.25
    """Largest share of the input margin ``u_max - |u_trim|`` the quintic feed-forward may
    take: a larger step gets a longer transition (1 m: 1 s, 2 m: 1.36 s, 5 m: 2.13 s), leaving
    the rest of the margin to the feedback [-]."""
    rate: float = 0.1
    """Depth-reference rate limit of ``reference="rate_limit"`` [m/s]."""
    governor_iters: int = 8
    """Bisection steps of ``reference="governor"`` after the full reference failed [-]."""
    scheduling: str = "measured"
    """``"measured"``: pi from the measured state history; ``"input"``: pi passed to step()."""
    mode: str = "realtime_augmented"
    """Online mode (the latency-0 law; see ``command_latency`` for latency 1):
    ``"realtime_augmented"`` (default) and ``"realtime"`` take the best certified precomputed
    ``(Q, W, Y, X)`` shape of the shipped table with a closed-form gamma and first move, every
    command certified against (17)-(20) of its sample (docs/realtime.md, ~0.2 ms per sample);
    ``"exact"`` solves (17)-(20) every sample (cvxpy + Clarabel, ~30 ms per sample).
    ``"augmented"``: no online solve; the smallest of the stored nested augmented-state
    ellipsoids containing the state and its gain (docs/augmented.md); ``"exact_augmented"`` /
    ``"realtime_augmented"``: ``"exact"`` / ``"realtime"`` backed by those sets (inside them the
    online command is applied only when it contracts the current set, else the set's law; when
    the online step is not certified, the set's law replaces the fallback). Certified far from
    the reference (e.g. a 1 m step from w0 = 1 m/s, where the plain LK fallback diverges)."""
    command_latency: str = "auto"
    """Samples between the measurement and the command taking effect (command-latency.md):
    ``"0"`` the command computed at ``t_k`` acts over ``[t_k, t_k + Ts)`` (Gauss-Seidel
    masters, the paper's assumption); ``"1"`` it acts one sample later (Jacobi masters,
    targets that latch their output at the next tick); ``"auto"`` (default) detects it from
    the measurements (the controller knows the commands it sent) and runs the design
    certified for it (docs/latency.md)."""
    fallback: str = "last_gain"
    """Fallback when a sample is not certified: ``"last_gain"`` (saturated F x) or ``"trim"``."""
    initial_gain: bool = True
    """Certify a fallback gain at construction (QMM problem at rest with a 1 mm depth error)
    so that ``last_gain`` has a gain from k = 0; with False, status 4 (trim/feed-forward,
    open-loop unstable vehicle) applies until the first certified sample."""
    V: float = 75.0
    """Forward speed [m/s]."""
    L: float = 1.8
    """Vehicle length [m]."""
    R: float = 0.0508
    """Vehicle radius [m]."""
    Rn: float = 0.0191
    """Cavitator radius [m]."""
    m: float = 2.0
    """Vehicle/water density ratio [-]."""
    n: float = 0.5
    """Fin effectiveness [-]."""
    sigma: float = 0.03
    """Cavitation number [-]."""
    Cx0: float = 0.82
    """Cavitator drag coefficient at sigma = 0 [-]."""
    g: float = 9.81
    """Gravity [m/s^2]."""
    k_Rc: float = 1.0
    """Cavity-radius scale assumed by the design model [-] (the plant's may differ)."""
    cavitator_in_A: bool = True
    """Include the cavitator angle of attack in A(1,1) (vehicle-model.md default)."""
    scaling: tuple = (100.0, 10.0, 1000.0, 100.0)
    """Fixed diagonal state scaling of the LMI problem [1/m, s/m, 1/rad, s/rad] (exact)."""
    norm_floor: float = 1e-9
    """Floor of the per-solve normalisation by the scaled error size [-]."""
    delay_weight: str = "subspace"
    """``"subspace"``: W acts on the range of the A_d vertices (exact supremum of W);
    ``"bounded"``: the paper's 4x4 W with ``W <= w_max I`` in scaled, normalised coordinates."""
    w_max: float = 1e8
    """Bound on W of ``delay_weight="bounded"`` (scaled, normalised coordinates) [-]."""
    eps: float = 1e-6
    """Margins ``Q >= eps I``, ``W >= eps I`` in scaled, normalised coordinates [-]."""
    cert_tol: float = 1e-6
    """Certificate tolerance: smallest eigenvalue of each diagonally normalised LMI >= -tol."""
    solver_tol: float = 1e-8
    """Clarabel feasibility and gap tolerances [-]."""
    max_iter: int = 100
    """Clarabel iteration limit [-]."""

    # -- derived ------------------------------------------------------------------------
    @property
    def u_max_vec(self) -> np.ndarray:
        """Absolute deflection bounds per channel, shape (2,) [rad]."""
        return np.broadcast_to(np.asarray(self.u_max, dtype=float), (2,)).copy()

    @property
    def Q1(self) -> np.ndarray:
        """State weight as a 4x4 matrix."""
        return _as_matrix(self.q1, 4)

    @property
    def Rw(self) -> np.ndarray:
        """Input weight as a 2x2 matrix."""
        return _as_matrix(self.r, 2)

    @property
    def latency_fixed(self) -> int | None:
        """``command_latency`` as samples (0 or 1), or None for ``"auto"``."""
        return None if self.command_latency == "auto" else int(self.command_latency)

    @property
    def delay(self) -> int:
        """Delay in samples ``d = round(tau / Ts)`` with ``tau = L / V``."""
        return max(1, int(round((self.L / self.V) / self.Ts)))

    # -- validation ---------------------------------------------------------------------
    def problems(self) -> list[str]:
        """All problems with these settings, each naming the field; empty when valid."""
        out: list[str] = []
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "command_latency" and not isinstance(v, bool) and v in (0, 1):
                continue                          # 0 / 1 as integers are fine too
            if f.name in _CHOICES:
                if v not in _CHOICES[f.name]:
                    out.append(f"{f.name}: unknown option {v!r}; choose one of "
                               f"{', '.join(map(repr, _CHOICES[f.name]))}")
            elif f.name == "fallback":
                if v not in ("last_gain", "trim"):
                    out.append(f"fallback: unknown option {v!r}; choose 'last_gain' or 'trim'")
            elif isinstance(f.default, bool):
                if not isinstance(v, (bool, np.bool_)):
                    out.append(f"{f.name}: must be True or False, got {v!r}")
            elif isinstance(f.default, float) and f.name not in ("u_max",):
                if not _is_real(v) or not math.isfinite(float(v)):
                    out.append(f"{f.name}: must be a finite number, got {v!r}")
                elif float(v) < 0.0 or (float(v) == 0.0 and f.name not in _MAY_BE_ZERO):
                    out.append(f"{f.name}: must be > 0, got {v!r}")
            elif isinstance(f.default, int):
                if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                    out.append(f"{f.name}: must be an integer >= 1, got {v!r}")
        out += self._vector_problems()
        if not out and self.Ts > (self.L / self.V):
            out.append(f"Ts: {self.Ts} s exceeds the cavity delay L/V = {self.L / self.V} s; "
                       "the delayed-state model needs d >= 1 samples")
        elif not out and not (self.L / self.V) / self.Ts < MAX_DELAY_SAMPLES + 0.5:
            out.append(f"Ts: {self.Ts} s makes the cavity delay L/V = {self.L / self.V:.4g} s "
                       f"more than {MAX_DELAY_SAMPLES} samples (d = round(L/V/Ts)); use Ts >= "
                       f"{(self.L / self.V) / (MAX_DELAY_SAMPLES + 0.5):.4g} s")
        if not out and not self._Rc() > self.R:
            out.append(f"R: the vehicle radius {self.R} m must be smaller than the design "
                       f"model's cavity radius at L ({self._Rc():.4g} m); check R, Rn, sigma, "
                       "Cx0, L, k_Rc")
        return out

    def _vector_problems(self) -> list[str]:
        out: list[str] = []
        try:
            um = np.asarray(self.u_max, dtype=float)
            if um.shape not in ((), (2,)) or not np.all(np.isfinite(um)) or np.any(um <= 0):
                out.append(f"u_max: must be a positive finite number or a pair, got {self.u_max!r}")
            elif np.any(um >= np.pi / 2):
                out.append(f"u_max: {self.u_max!r} rad is not a deflection bound (>= pi/2)")
        except (TypeError, ValueError):
            out.append(f"u_max: must be a positive finite number or a pair, got {self.u_max!r}")
        for name, n in (("q1", 4), ("r", 2)):
            try:
                M = _as_matrix(getattr(self, name), n)
            except (TypeError, ValueError) as exc:
                out.append(f"{name}: {exc}")
                continue
            if not np.all(np.isfinite(M)):
                out.append(f"{name}: entries must be finite")
            elif not np.allclose(M, M.T, rtol=0, atol=1e-12 * max(1.0, np.abs(M).max())):
                out.append(f"{name}: weight matrix must be symmetric")
            elif np.linalg.eigvalsh(M)[0] < -1e-12 * max(1.0, np.abs(M).max()):
                out.append(f"{name}: weight must be positive semidefinite (negative entry or "
                           f"eigenvalue {np.linalg.eigvalsh(M)[0]:.3g})")
        try:
            D = np.asarray(self.scaling, dtype=float)
            if D.shape != (4,) or not np.all(np.isfinite(D)) or np.any(D <= 0):
                out.append(f"scaling: must be 4 positive finite numbers, got {self.scaling!r}")
        except (TypeError, ValueError):
            out.append(f"scaling: must be 4 positive finite numbers, got {self.scaling!r}")
        return out

    def _Rc(self) -> float:
        from .model import cavity
        try:
            with np.errstate(all="ignore"):
                Rc = cavity(self.V, self.L, self.Rn, self.sigma, self.Cx0, self.k_Rc).Rc
        except (ValueError, ZeroDivisionError, FloatingPointError, OverflowError):
            return float("nan")
        return Rc if math.isfinite(Rc) else float("nan")


def _is_real(v: object) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _as_matrix(v: object, n: int) -> np.ndarray:
    """Diagonal entries (n,) or a full (n, n) matrix from a tuple-like weight."""
    a = np.asarray(v, dtype=float)
    if a.shape == (n,):
        return np.diag(a)
    if a.shape == (n, n):
        return a.copy()
    raise ValueError(f"expected {n} diagonal entries or an {n}x{n} matrix, got shape {a.shape}")
