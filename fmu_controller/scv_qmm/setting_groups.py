"""The groups of the controller settings, each setting declared once with its metadata.

Every field carries, in ``metadata`` (:func:`_setting`), what its users need: the FMU parameter
it becomes (unit, description, minimum; the adapter declares its variables from it), which
shipped artefacts depend on it (``used_by``: their fingerprints hash exactly these), and its
choices. A new setting is added here and nowhere else.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union

import numpy as np

__all__ = ["LoopSettings", "WeightSettings", "ShapingSettings", "VehicleSettings",
           "LMISettings", "MODES", "CHOICES"]

Vec = Union[float, tuple]

CHOICES = {
    "polytope": ("box", "hull"),
    "reference": ("quintic", "rate_limit", "governor", "raw"),
    "scheduling": ("measured", "input"),
    "mode": ("exact", "realtime", "augmented", "exact_augmented", "realtime_augmented"),
    "delay_weight": ("subspace", "bounded"),
    "command_latency": ("auto", "0", "1"),
    "fallback": ("last_gain", "trim"),
}


MAX_DELAY_SAMPLES = 64
"""Largest cavity delay ``d = round(L / V / Ts)`` in samples: the delayed-state history and
the augmented model grow with d, so ``Ts`` is bounded below by ``L / V / 64.5`` (0.37 ms with
the defaults L = 1.8 m, V = 75 m/s; the default Ts = 8 ms gives d = 3)."""


MODES = CHOICES["mode"]
"""Online modes of the controller (``ControllerSettings.mode``)."""


def _setting(default, fmu=None, entries=None, used_by=(), choices=None):
    """A settings field with its metadata, declared once for every user of it.

    ``fmu``: ``(unit, description[, min])`` of the FMU parameter (None: not an FMU parameter);
    ``entries``: names of the scalar FMU parameters of a vector setting (``q1`` -> ``q1_z``...);
    ``used_by``: shipped artefacts whose validity depends on the value (``"vertices"``: the
    discrete vertex models, so every stored design and table; ``"shapes"``: the real-time
    shape tables); ``choices``: the allowed values of an option.
    """
    return field(default=default, metadata={"fmu": fmu, "entries": entries, "used_by": used_by,
                                            "choices": choices})


def _vehicle(default: float, unit: str, what: str):
    """A positive design-model vehicle parameter: FMU parameter ``design-model <what>`` (min 0),
    on which the vertex models depend."""
    return _setting(default, fmu=(unit, f"design-model {what}", 0.0), used_by=("vertices",))


@dataclass(frozen=True)
class LoopSettings:
    """Sampling, vertex set, scheduling, mode and latency, fallback."""

    Ts: float = _setting(0.008,
        fmu=("s", "sample time (the communication step must equal it)", 0.0),
        used_by=("vertices",))
    """Sample time [s]; the command is held over ``[t_k, t_k + Ts)``."""
    polytope: str = _setting("box",
        fmu=(None, "vertex set of the LPV model: 'box' (the paper's) or 'hull'"),
        used_by=("vertices",),
        choices=CHOICES["polytope"])
    """Vertex set: ``"box"`` (paper, 4 vertices) or ``"hull"`` (5-vertex hull, k_Rc 0.8..1.2)."""
    scheduling: str = _setting("measured",
        fmu=(None, "where pi1/pi3 come from: 'measured' (own cavity model) or 'input'"),
        choices=CHOICES["scheduling"])
    """``"measured"``: pi from the measured state history; ``"input"``: pi passed to step()."""
    mode: str = _setting("realtime_augmented",
        fmu=(None, "online mode: 'realtime_augmented' (default: certified precomputed shapes "
             "backed by the augmented-state sets; latency 0 and 1), 'realtime' (the shapes alone), "
             "'exact' (LMIs solved every sample), 'augmented' (offline nested augmented-state "
             "sets), 'exact_augmented' (exact backed by the sets); realtime and exact certify "
             "latency 0 only"),
        choices=CHOICES["mode"])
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
    command_latency: str = _setting("auto",
        fmu=(None, "samples between the measurement and the command taking effect: 'auto' "
             "(detected; the design certified for it runs), '0' (Gauss-Seidel masters) or "
             "'1' (Jacobi masters, targets that latch at the next tick)"),
        choices=CHOICES["command_latency"])
    """Samples between the measurement and the command taking effect (command-latency.md):
    ``"0"`` the command computed at ``t_k`` acts over ``[t_k, t_k + Ts)`` (Gauss-Seidel
    masters, the paper's assumption); ``"1"`` it acts one sample later (Jacobi masters,
    targets that latch their output at the next tick); ``"auto"`` (default) detects it from
    the measurements (the controller knows the commands it sent) and runs the design
    certified for it (docs/latency.md)."""
    fallback: str = _setting("last_gain",
        fmu=(None, "law when a sample is not certified: last_gain (saturated F x) or trim"),
        choices=CHOICES["fallback"])
    """Fallback when a sample is not certified: ``"last_gain"`` (saturated F x) or ``"trim"``."""
    initial_gain: bool = _setting(True,
        fmu=(None, "certify a fallback gain at initialisation so 'last_gain' has one from k = 0"))
    """Certify a fallback gain at construction (QMM problem at rest with a 1 mm depth error)
    so that ``last_gain`` has a gain from k = 0; with False, status 4 (trim/feed-forward,
    open-loop unstable vehicle) applies until the first certified sample."""


@dataclass(frozen=True)
class WeightSettings:
    """Input bounds and the QMM weights."""

    u_max: Vec = _setting(float(np.deg2rad(20.0)),
        fmu=("rad", "absolute input bound |delta| <= u_max (both channels)", 0.0),
        used_by=("shapes",))
    """Absolute deflection bound [rad], scalar or ``(delta_f, delta_c)``; includes the trim."""
    q1: tuple = _setting((1.0, 1.0, 1.0, 1.0),
        fmu=("1", "state weight Q1 on {}", 0.0),
        entries=("z", "w", "theta", "q"),
        used_by=("shapes",))
    """State weight Q1: 4 diagonal entries or a symmetric PSD 4x4 nested tuple [SI]."""
    r: tuple = _setting((1.0, 1.0),
        fmu=("1", "input weight R on delta_{}", 0.0),
        entries=("f", "c"),
        used_by=("shapes",))
    """Input weight R: 2 diagonal entries or a symmetric PSD 2x2 nested tuple [1/rad^2]."""


@dataclass(frozen=True)
class ShapingSettings:
    """Reference shaping (quintic, rate limit, governor)."""

    reference: str = _setting("quintic",
        fmu=(None, "reference shaping: quintic, rate_limit, governor or raw"),
        choices=CHOICES["reference"])
    """Reference shaping: ``"quintic"`` (default), ``"rate_limit"``, ``"governor"``, ``"raw"``."""
    Tm: float = _setting(1.0, fmu=("s", "shortest manoeuvre time of the quintic reference", 0.0))
    """Shortest duration of the quintic depth transition [s]."""
    ff_fraction: float = _setting(0.25,
        fmu=("1", "largest share of the input margin the quintic feed-forward may take (larger "
             "steps get longer manoeuvres)", 0.0))
    """Largest share of the input margin ``u_max - |u_trim|`` the quintic feed-forward may
    take: a larger step gets a longer transition (1 m: 1 s, 2 m: 1.36 s, 5 m: 2.13 s), leaving
    the rest of the margin to the feedback [-]."""
    rate: float = _setting(0.1, fmu=("m/s", "rate limit of the rate-limited reference", 0.0))
    """Depth-reference rate limit of ``reference="rate_limit"`` [m/s]."""
    governor_iters: int = _setting(8, fmu=(None, "bisection steps of the reference governor"))
    """Bisection steps of ``reference="governor"`` after the full reference failed [-]."""


@dataclass(frozen=True)
class VehicleSettings:
    """The design model's vehicle (nominal parameters, vehicle-model.md)."""

    V: float = _vehicle(75.0, "m/s", "forward speed")
    """Forward speed [m/s]."""
    L: float = _vehicle(1.8, "m", "vehicle length")
    """Vehicle length [m]."""
    R: float = _vehicle(0.0508, "m", "vehicle radius")
    """Vehicle radius [m]."""
    Rn: float = _vehicle(0.0191, "m", "cavitator radius")
    """Cavitator radius [m]."""
    m: float = _vehicle(2.0, "1", "density ratio")
    """Vehicle/water density ratio [-]."""
    n: float = _vehicle(0.5, "1", "fin effectiveness")
    """Fin effectiveness [-]."""
    sigma: float = _vehicle(0.03, "1", "cavitation number")
    """Cavitation number [-]."""
    Cx0: float = _vehicle(0.82, "1", "cavitator drag coefficient")
    """Cavitator drag coefficient at sigma = 0 [-]."""
    g: float = _setting(9.81,
        fmu=("m/s2", "design-model gravitational acceleration"),
        used_by=("shapes",))
    """Gravity [m/s^2]."""
    k_Rc: float = _setting(1.0, fmu=("1", "cavity-radius scale assumed by the design model", 0.0))
    """Cavity-radius scale assumed by the design model [-] (the plant's may differ)."""
    cavitator_in_A: bool = _setting(True, used_by=("vertices",))
    """Include the cavitator angle of attack in A(1,1) (vehicle-model.md default)."""


@dataclass(frozen=True)
class LMISettings:
    """Numerics of the LMI problem, its certificate and the exact solver."""

    scaling: tuple = _setting((100.0, 10.0, 1000.0, 100.0))
    """Fixed diagonal state scaling of the LMI problem [1/m, s/m, 1/rad, s/rad] (exact)."""
    norm_floor: float = _setting(1e-9)
    """Floor of the per-solve normalisation by the scaled error size [-]."""
    delay_weight: str = _setting("subspace", used_by=("shapes",), choices=CHOICES["delay_weight"])
    """``"subspace"``: W acts on the range of the A_d vertices (exact supremum of W);
    ``"bounded"``: the paper's 4x4 W with ``W <= w_max I`` in scaled, normalised coordinates."""
    w_max: float = _setting(1e8, used_by=("shapes",))
    """Bound on W of ``delay_weight="bounded"`` (scaled, normalised coordinates) [-]."""
    eps: float = _setting(1e-6)
    """Margins ``Q >= eps I``, ``W >= eps I`` in scaled, normalised coordinates [-]."""
    cert_tol: float = _setting(1e-6)
    """Certificate tolerance: smallest eigenvalue of each diagonally normalised LMI >= -tol."""
    solver_tol: float = _setting(1e-8)
    """Clarabel feasibility and gap tolerances [-]."""
    max_iter: int = _setting(100)
    """Clarabel iteration limit [-]."""
