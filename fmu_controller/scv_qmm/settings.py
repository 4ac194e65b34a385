"""Controller settings: nested frozen groups (:mod:`scv_qmm.setting_groups`), validated as a
whole, with fingerprints of what shipped artefacts depend on.

``ControllerSettings.problems()`` returns every problem found (each message names the field
and the fix); :func:`scv_qmm.factory.from_settings` raises :class:`SettingsError` with all of
them.

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, fields, replace
import numpy as np

from .setting_groups import (MAX_DELAY_SAMPLES, MODES, LMISettings, LoopSettings,
                             ShapingSettings, VehicleSettings, WeightSettings)

__all__ = ["ControllerSettings", "SettingsError", "LoopSettings", "WeightSettings",
           "ShapingSettings", "VehicleSettings", "LMISettings", "GROUPS", "MODES",
           "MAX_DELAY_SAMPLES", "setting_fields"]

_MAY_BE_ZERO = ("eps",)

class SettingsError(ValueError):
    """Invalid controller settings or an unusable saved controller state."""


GROUPS = {"loop": LoopSettings, "weights": WeightSettings, "shaping": ShapingSettings,
          "vehicle": VehicleSettings, "lmi": LMISettings}
"""The settings groups, in order: attribute of :class:`ControllerSettings` -> class."""
_OWNER = {f.name: g for g, c in GROUPS.items() for f in fields(c)}


@dataclass(frozen=True, init=False)
class ControllerSettings:
    """Settings of the QMM controller (SI units, angles in rad), as nested frozen groups.

    ``ControllerSettings(mode="exact", V=76.0)`` sets single values by their names (each name
    belongs to one group: :data:`GROUPS`), ``ControllerSettings(vehicle=VehicleSettings(...))``
    whole groups; both may be combined. Every setting reads flat as well (``s.V`` is
    ``s.vehicle.V``). :meth:`replace` returns a copy with other values, :meth:`fingerprint` the
    hash of the values a shipped artefact depends on.
    """

    loop: LoopSettings
    """Sampling, vertex set, scheduling, mode and latency, fallback."""
    weights: WeightSettings
    """Input bounds and the QMM weights."""
    shaping: ShapingSettings
    """Reference shaping."""
    vehicle: VehicleSettings
    """The design model's vehicle."""
    lmi: LMISettings
    """LMI numerics, certificate and solver tolerances."""

    def __init__(self, loop: LoopSettings | None = None, weights: WeightSettings | None = None,
                 shaping: ShapingSettings | None = None, vehicle: VehicleSettings | None = None,
                 lmi: LMISettings | None = None, **values: object) -> None:
        given = {"loop": loop, "weights": weights, "shaping": shaping, "vehicle": vehicle,
                 "lmi": lmi}
        unknown = sorted(k for k in values if k not in _OWNER)
        if unknown:
            raise TypeError(f"ControllerSettings: unknown setting(s) {', '.join(unknown)}")
        for name, cls in GROUPS.items():
            group = cls() if given[name] is None else given[name]
            if not isinstance(group, cls):
                raise TypeError(f"ControllerSettings: {name} must be {cls.__name__}, got "
                                f"{type(group).__name__}")
            mine = {k: v for k, v in values.items() if _OWNER[k] == name}
            object.__setattr__(self, name, replace(group, **mine) if mine else group)
        for name, owner in _OWNER.items():    # flat reads as plain attributes (s.V: 40 ns,
            object.__setattr__(self, name, getattr(getattr(self, owner), name))  # not 0.9 us)

    def __reduce__(self):
        return (_rebuild, (tuple(getattr(self, g) for g in GROUPS),))

    def replace(self, **values: object) -> "ControllerSettings":
        """A copy with the named settings (flat names or whole groups) changed."""
        groups = {g: getattr(self, g) for g in GROUPS}
        groups.update({k: values.pop(k) for k in list(values) if k in GROUPS})
        return ControllerSettings(**groups, **values)

    def items(self) -> list[tuple[str, object]]:
        """Every setting as ``(name, value)``, group by group in declaration order."""
        return [(f.name, getattr(getattr(self, g), f.name))
                for g, c in GROUPS.items() for f in fields(c)]

    @staticmethod
    def names(used_by: str) -> tuple[str, ...]:
        """Names of the settings a shipped artefact depends on (``"vertices"``, ``"shapes"``)."""
        return tuple(f.name for c in GROUPS.values() for f in fields(c)
                     if used_by in f.metadata["used_by"])

    def fingerprint(self, used_by: str, **extra: object) -> str:
        """SHA-256 of the settings ``used_by`` an artefact, plus ``extra`` derived values
        (e.g. ``delay``, ``latency``): equal fingerprints, same artefact."""
        rec = {k: _plain(getattr(self, k)) for k in self.names(used_by)}
        rec.update({k: _plain(v) for k, v in extra.items()})
        return hashlib.sha256(json.dumps(rec, sort_keys=True).encode()).hexdigest()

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
        for f in setting_fields():
            v = getattr(self, f.name)
            if f.name == "command_latency" and not isinstance(v, bool) and v in (0, 1):
                continue                          # 0 / 1 as integers are fine too
            choices = f.metadata["choices"]
            if f.name == "fallback":
                if v not in choices:
                    out.append(f"fallback: unknown option {v!r}; choose 'last_gain' or 'trim'")
            elif choices:
                if v not in choices:
                    out.append(f"{f.name}: unknown option {v!r}; choose one of "
                               f"{', '.join(map(repr, choices))}")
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


def _rebuild(groups: tuple) -> ControllerSettings:
    return ControllerSettings(*groups)


def _plain(v: object) -> object:
    """JSON-friendly copy of a settings value (tuples to lists, numpy scalars to Python)."""
    if isinstance(v, (tuple, list, np.ndarray)):
        return [_plain(x) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    return v


def setting_fields() -> list:
    """The :class:`dataclasses.Field` of every setting, group by group (with its metadata)."""
    return [f for c in GROUPS.values() for f in fields(c)]
