"""Augmented-state robust sets: the model, the shipped design file, its certificate, the online law.

The delay is written into the state (qmm-controller.md, "Beyond millimetres")::

    xi(k) = [x(k); x(k-1); ...; x(k-d)]                     (4 (d+1) = 16 states)
    A_a,i = [[Phi_i, 0, ..., Gd_i], [I, 0, ..., 0], ..., [0, ..., I, 0]],  B_a,i = [G_i; 0; ...]

An offline design (:mod:`scv_qmm.augmented_design`, command ``fmu_controller/tools/
design_augmented.py``) stores ``N`` nested ellipsoids ``E_j = {xi' P_j xi <= 1}``,
``P_j = Q_j^-1``, outermost first (``E_0 ⊃ E_1 ⊃ ... ⊃ E_{N-1}``), with gains
``F_j = Y_j Q_j^-1`` such that at every vertex ``i``

* decay:  ``[[rho_j^2 Q_j, (A_a,i Q_j + B_a,i Y_j)'], [A_a,i Q_j + B_a,i Y_j, Q_j]] >= 0``, i.e.
  ``(A_a,i + B_a,i F_j)' P_j (A_a,i + B_a,i F_j) <= rho_j^2 P_j``, ``rho_j = exp(-Ts / tau_c,j)``;
* input:  ``[[X_j, Y_j], [Y_j', Q_j]] >= 0`` with ``X_j,cc <= m_c^2``, so ``|F_j xi|_c <= m_c`` on
  ``E_j`` (``m = u_max - |u_trim|``, the deviation margin around the trim);
* nesting: ``Q_{j+1} <= Q_j``.

**Online law** (:class:`NestedSets`). Every LMI above is jointly affine in ``(Q, Y, X)`` for a
fixed ``rho``, and the decay LMI only gets looser for a larger ``rho``. So for neighbours ``j``
(outer) and ``j+1`` the whole segment ``Q(mu) = Q_{j+1} + mu (Q_j - Q_{j+1})``, ``Y(mu)``,
``X(mu)``, ``mu in [0, 1]``, satisfies them with ``rho_j``: a continuum of certified, nested
ellipsoids. For the measured ``xi`` (and a margin scale ``a <= 1``, see below) the law takes the
*smallest* member that contains ``xi``: the innermost stored set if it does, else the smallest
``mu`` with ``xi' Q(mu)^-1 xi <= a^2`` on the pair whose outer set contains ``xi``, and applies
``u = F(mu) xi``, ``F(mu) = Y(mu) Q(mu)^-1``. ``level = j + 1 - mu`` in ``[0, N-1]`` reports it
(integer: a stored set). With the offline simultaneous diagonalisation of each pair the root is a
scalar Newton iteration on 16 terms, ``O(16^2)`` flops per sample.

**Guarantee** (for the polytope of discretised vertex models, ``pi`` held over a sample). If
``xi(0)`` lies in ``a E_0`` and the margin scale stays ``>= a``: the selected member ``E(s)`` is
invariant with contraction ``rho`` under its own gain, so ``xi(k+1)`` lies in ``E(s(k))`` and
the level ``s(k)`` never decreases; every command respects the input bounds; each sample off the
innermost set moves the level inward by a positive amount bounded below on the compact set, so
the innermost set is reached in finitely many samples, after which ``xi`` decays at
``rho_{N-1}``. While on member ``s``, ``xi' P(s) xi`` contracts by ``rho^2`` per sample (time
constant ``tau_c`` of that segment's outer set).

**Margin scale.** The sets assume the input margin ``m`` around the trim. When the available
symmetric margin is smaller (``tail``: the feed-forward of a shaped reference, or a smaller
``u_max``), the scaled sets ``a E_j`` with ``a = min(1, min_c tail_c / m_c)`` are certified with
the same gains (everything is homogeneous), so the selection uses ``xi / a``.

References
----------
.. [1] Z. Wan, M. V. Kothare, "An efficient off-line formulation of robust model predictive
   control using linear matrix inequalities", Automatica 39 (2003) (nested invariant ellipsoids,
   online selection and interpolation).
.. [2] M. V. Kothare, V. Balakrishnan, M. Morari, "Robust constrained model predictive control
   using linear matrix inequalities", Automatica 32 (1996).
.. [3] Predictive control of supercavitating vehicles based on time-delay LPV model.
"""
from __future__ import annotations

import hashlib
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .augmented_sets import NestedSets, Selection
from .certificate import normalised_min_eig
from .datafiles import data_dir
from .memo import pure
from .settings import ControllerSettings

__all__ = ["FORMAT", "VERSION", "DATA_DIR", "augment", "AugmentedDesign", "load_design",
           "save_design", "design_path", "set_eigs", "NestedSets", "Selection",
           "design_fingerprint", "settings_fingerprint"]

FORMAT = "scv_qmm.augmented"
VERSION = 1
DATA_DIR = Path(__file__).resolve().with_name("data")
LATENCY1_DECAYS = (10.0, 5.0, 2.0, 1.0, 0.7, 0.5, 0.35, 0.25, 0.18, 0.13, 0.1)
"""Decay time constants of the shipped latency-1 sets [s], outermost first."""
LATENCY1_SHAPE = (1.0, 0.5)
"""Joint direction of the latency-1 sets: depth r / 1 m and w r / 0.5 m/s (the velocity
direction is the harder one at one sample of latency, command-latency.md)."""
MODEL_FIELDS = tuple(n for n in ControllerSettings.names("vertices")
                     if n not in ("Ts", "polytope"))
"""Vehicle settings that determine the vertex models (``k_Rc`` and ``g`` do not: the vertices
are fixed ``pi`` values, gravity only moves the trim, which enters through the margin scale);
declared by ``used_by=("vertices",)`` in :mod:`scv_qmm.setting_groups`."""
FINGERPRINT_FIELDS = ControllerSettings.names("vertices") + ("delay", "latency")
"""What a stored design depends on; their hash is the design's ``meta["fingerprint"]``."""


def design_fingerprint(inputs: dict) -> str:
    """SHA-256 of the :data:`FINGERPRINT_FIELDS` of a design's inputs (``latency`` 0 if absent).

    A stored design fits a controller exactly when this equals :func:`settings_fingerprint`
    of its settings: a stale file is detected by the hash, not by lists of names.
    """
    rec = {k: inputs.get(k, 0 if k == "latency" else None) for k in FINGERPRINT_FIELDS}
    return hashlib.sha256(json.dumps(rec, sort_keys=True).encode()).hexdigest()


def settings_fingerprint(s: ControllerSettings, polytope: str, latency: int) -> str:
    """:func:`design_fingerprint` of the design that settings ``s`` need (``polytope``,
    ``latency``): :meth:`ControllerSettings.fingerprint` of the ``"vertices"`` settings."""
    return s.fingerprint("vertices", polytope=polytope, delay=s.delay, latency=latency)


def augment(Phi: np.ndarray, Gd: np.ndarray, G: np.ndarray, d: int, latency: int = 0
            ) -> tuple[np.ndarray, np.ndarray]:
    """Augmented-state model ``xi(k+1) = A_a xi(k) + B_a u(k)`` of one vertex.

    ``latency = 0``: the command computed at ``t_k`` acts over ``[t_k, t_k+1)``,
    ``xi = [x(k); ...; x(k-d)]`` (``4 (d+1)`` states). ``latency = 1``: it acts one sample
    later (Jacobi masters, targets that latch at the next tick, command-latency.md),
    ``x(k+1) = Phi x(k) + Gd x(k-d) + G u(k-1)`` and ``xi = [x(k); ...; x(k-d); u(k-1)]``
    (``4 (d+1) + 2`` states, the last command the controller sent is part of the state).

    Parameters
    ----------
    Phi, Gd : ndarray, shape (4, 4)
        Discrete current- and delayed-state matrices.
    G : ndarray, shape (4, 2)
        Discrete input matrix.
    d : int
        Delay in samples.
    latency : {0, 1}
        Command latency in samples.

    Returns
    -------
    A_a : ndarray, shape (n, n)
    B_a : ndarray, shape (n, 2)
    """
    nx = 4 * (d + 1)
    nu = G.shape[1]
    n = nx + nu * latency
    A = np.zeros((n, n))
    A[:4, :4] = Phi
    A[:4, 4 * d:nx] += Gd
    A[4:nx, :nx - 4] = np.eye(nx - 4)
    B = np.zeros((n, nu))
    if latency:
        A[:4, nx:] = G
        B[nx:] = np.eye(nu)
    else:
        B[:4] = G
    return A, B


@dataclass(frozen=True)
class AugmentedDesign:
    """A stored nested-set design (arrays in original coordinates, outermost set first).

    Attributes
    ----------
    Q, P : ndarray, shape (N, n, n)
        Ellipsoid matrices ``E_j = {xi' P_j xi <= 1}``, ``P_j = Q_j^-1`` [SI].
    Y, F : ndarray, shape (N, 2, n)
        ``Y_j = F_j Q_j``; gains ``u = F_j xi`` [rad per SI unit].
    X : ndarray, shape (N, 2, 2)
        Input-bound certificates ``[[X, Y], [Y', Q]] >= 0``.
    rho : ndarray, shape (N,)
        Guaranteed contraction per sample ``exp(-Ts / tau_c)``.
    tau_c : ndarray, shape (N,)
        Decay time constants [s].
    margins : ndarray, shape (2,)
        Deviation input margins ``u_max - |u_trim|`` the sets were designed for [rad].
    vertices : ndarray, shape (nv, 2)
        ``(pi1, pi3)`` of the vertex models.
    Phi, Gd, G : ndarray
        Discrete vertex models, shapes (nv, 4, 4), (nv, 4, 4), (nv, 4, 2).
    meta : dict
        Design inputs (``meta["inputs"]``), version, per-set report, region table, timings.
    """

    Q: np.ndarray
    P: np.ndarray
    Y: np.ndarray
    F: np.ndarray
    X: np.ndarray
    rho: np.ndarray
    tau_c: np.ndarray
    margins: np.ndarray
    vertices: np.ndarray
    Phi: np.ndarray
    Gd: np.ndarray
    G: np.ndarray
    meta: dict

    @property
    def latency(self) -> int:
        """Command latency in samples the sets are certified for (``meta["inputs"]``)."""
        return int(self.meta.get("inputs", {}).get("latency", 0))

    @property
    def d(self) -> int:
        """Delay in samples."""
        return (self.Q.shape[1] - 2 * self.latency) // 4 - 1

    def vertex_models(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Augmented ``(A_a, B_a)`` of every stored vertex."""
        return [augment(self.Phi[i], self.Gd[i], self.G[i], self.d, self.latency)
                for i in range(len(self.vertices))]


_ARRAYS = ("Q", "P", "Y", "F", "X", "rho", "tau_c", "margins", "vertices", "Phi", "Gd", "G")


def design_path(polytope: str, folder: Path | None = None, latency: int = 0) -> Path:
    """Shipped design file of a vertex set: ``data/augmented_<polytope>.npz`` (latency 0) or
    ``data/augmented_<polytope>_lat1.npz`` (one sample of command latency).

    ``folder`` defaults to :data:`DATA_DIR`, or to the folder of an enclosing
    :func:`scv_qmm.datafiles.using_data_dir` (an FMU instance reading its own resources).
    """
    tag = f"_lat{latency}" if latency else ""
    base = data_dir(DATA_DIR) if folder is None else Path(folder)
    return base / f"augmented_{polytope}{tag}.npz"


def save_design(des: AugmentedDesign, path: Path) -> None:
    """Write a design as ``.npz`` (numeric arrays + the JSON ``meta`` string; no pickle)."""
    meta = {**des.meta, "format": FORMAT, "version": VERSION}
    meta["fingerprint"] = design_fingerprint(meta.get("inputs", {}))
    arrays = {k: np.asarray(getattr(des, k), dtype=float) for k in _ARRAYS}
    np.savez(Path(path), meta=np.array(json.dumps(meta, indent=1, sort_keys=True)), **arrays)


def load_design(path: Path) -> AugmentedDesign:
    """Read a design written by :func:`save_design` (``allow_pickle=False``).

    Raises
    ------
    FileNotFoundError
        When the file does not exist.
    ValueError
        When the file is not a design of this format and version, or its arrays are
        inconsistent (the message names the problem).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such design file")
    try:
        with np.load(path, allow_pickle=False) as z:
            files = set(z.files)
            if "meta" not in files:
                raise ValueError(f"{path}: not an augmented design file (no 'meta')")
            meta = json.loads(str(z["meta"]))
            if not isinstance(meta, dict):
                raise ValueError(f"{path}: 'meta' is not a JSON object")
            if meta.get("format") != FORMAT or meta.get("version") != VERSION:
                raise ValueError(f"{path}: format {meta.get('format')!r} version "
                                 f"{meta.get('version')!r}, expected {FORMAT!r} version "
                                 f"{VERSION}")
            missing = [k for k in _ARRAYS if k not in files]
            if missing:
                raise ValueError(f"{path}: missing arrays {missing}")
            arr = {k: np.array(z[k], dtype=float) for k in _ARRAYS}
    except ValueError as exc:
        if str(exc).startswith(str(path)):
            raise
        raise ValueError(f"{path}: not a readable design file ({exc})") from exc
    except (zipfile.BadZipFile, EOFError, OSError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: corrupt or truncated design file ({exc!r})") from exc
    N, n = arr["Q"].shape[:2]
    shapes = {"Q": (N, n, n), "P": (N, n, n), "Y": (N, 2, n), "F": (N, 2, n), "X": (N, 2, 2),
              "rho": (N,), "tau_c": (N,), "margins": (2,)}
    bad = [k for k, s in shapes.items() if arr[k].shape != s]
    inputs = meta.get("inputs")
    nx = n - 2 * int(inputs.get("latency", 0)) if isinstance(inputs, dict) else n
    if N < 1 or nx % 4 or nx < 8 or bad or \
            not all(np.all(np.isfinite(a)) for a in arr.values()):
        raise ValueError(f"{path}: inconsistent or non-finite arrays {bad or ''}")
    return AugmentedDesign(**arr, meta=meta)


@pure(dict)   # the same answer per process: scv_qmm.memo
def set_eigs(P: np.ndarray, F: np.ndarray, rho: float, models: list[tuple],
             margins: np.ndarray) -> dict:
    """Normalised smallest eigenvalues of the LMIs of one set, rebuilt from ``(P, F)``.

    ``decay.i``: ``[[rho^2 P, Acl_i' P], [P Acl_i, P]]`` (congruent to the decay LMI, ``Acl_i =
    A_a,i + B_a,i F``); ``input.c``: ``[[m_c^2, F_c], [F_c', P]]`` (``|F_c xi| <= m_c`` on the
    set); ``P``: ``P`` itself. Each is ``lambda_min(D^-1/2 M D^-1/2)``, ``D = diag(M)``
    (:func:`~scv_qmm.certificate.normalised_min_eig`): the set is certified when all are >= 0.
    """
    out = {"P": normalised_min_eig(P)}
    for i, (A, B) in enumerate(models):
        Acl = A + B @ F
        PA = P @ Acl
        out[f"decay.{i}"] = normalised_min_eig(np.block([[rho**2 * P, PA.T], [PA, P]]))
    for c in range(F.shape[0]):
        Fc = F[c:c + 1]
        out[f"input.{c}"] = normalised_min_eig(np.block([[np.array([[margins[c]**2]]), Fc],
                                                         [Fc.T, P]]))
    return out


def nesting_margin(Q_outer: np.ndarray, Q_inner: np.ndarray) -> float:
    """``1 - lambda_max(Q_inner, Q_outer)``: >= 0 iff ``Q_inner <= Q_outer`` (inner set inside).
    Design time only (scipy is not imported by a run)."""
    import scipy.linalg as sla
    return float(1.0 - sla.eigh(Q_inner, Q_outer, eigvals_only=True)[-1])
