"""Shape tables of the real-time mode: file format, design inputs, loading and checks.

A *shape* is a solution of the exact online problem divided by its ``gamma``:
``S = (Q0, W0, Y0, X0) = (Q, W, Y, X) / gamma``. (18') and (19) are homogeneous and do not
depend on the state, so ``c S`` (with ``gamma = c``) satisfies them for every ``c > 0`` as soon
as ``S`` does; only (17), (19)'s bound ``c X0_jj <= tail_j^2`` and (20) depend on the sample
(see ``realtime.py``). A table is a small JSON file in ``scv_qmm/data/`` (shipped inside the
FMU, no pickle)::

    {"format": FORMAT, "version": TABLE_VERSION, "design": {...}, "vertices": [...],
     "Nb": [[...]], "shapes": [{"Q": .., "W": .., "Y": .., "X": .., "origin": ..}, ...],
     "seeds": [...], "provenance": {...}}

``design`` holds the settings the table was built for (:data:`DESIGN_FIELDS`), ``vertices``
the discrete vertex models ``(Phi_i, Gd_i, G_i)`` it was certified against, ``Nb`` the delay
basis ``W0`` acts on, ``seeds`` the problem data of the shapes' origins (used to recompute a
table for other settings). Floats are written by ``json`` (shortest repr, exact round trip).

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
.. [2] M. V. Kothare, V. Balakrishnan, M. Morari, "Robust constrained model predictive
   control using linear matrix inequalities", Automatica 32 (1996).
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .datafiles import data_dir
from .settings import ControllerSettings, SettingsError

__all__ = ["FORMAT", "TABLE_VERSION", "DESIGN_FIELDS", "DATA_DIR", "RealtimeTableError",
           "ShapeTable", "design_inputs", "design_mismatch", "table_path", "load_table",
           "save_table"]

FORMAT = "scv_qmm realtime shape table"
TABLE_VERSION = 1
"""Version of the file format and of its meaning; a file with another version is refused."""

DESIGN_FIELDS = ControllerSettings.names("vertices") + ControllerSettings.names("shapes")
"""Settings that change the vertex models, the weights, the W form or the input bounds, i.e.
what a table's shapes are certified for or optimised against (declared by ``used_by`` in
:mod:`scv_qmm.setting_groups`; ``k_Rc`` only enters the scheduling ``pi(x)``, the polytope's
vertices do not depend on it)."""

DATA_DIR = Path(__file__).resolve().parent / "data"

REGENERATE = ".venv/bin/python fmu_controller/tools/make_realtime_table.py"


class RealtimeTableError(SettingsError):
    """Missing, unreadable or wrong-version shape table of the real-time mode."""


@dataclass(frozen=True)
class ShapeTable:
    """Shapes and their provenance (original coordinates, ``gamma`` normalised to 1).

    Attributes
    ----------
    Q, W, Y, X : ndarray
        Stacked shapes, shapes (N, 4, 4), (N, r, r), (N, 2, 4), (N, 2, 2).
    Nb : ndarray, shape (4, r)
        Delay basis the ``W`` act on.
    design : dict
        Settings the table was built for (:data:`DESIGN_FIELDS`).
    vertices : list of tuple of ndarray
        Vertex models the table was certified against.
    origins : list of str
        Where each shape came from (scenario and sample).
    seeds : list of dict
        Problem data of the origins (``xs``, ``eta``, ``u_lo``, ``u_hi``, ``tail``).
    provenance : dict
        Command, date, machine, statistics of the design run.
    source : str
        File it was read from, or how it was made.
    """

    Q: np.ndarray
    W: np.ndarray
    Y: np.ndarray
    X: np.ndarray
    Nb: np.ndarray
    design: dict
    vertices: list
    origins: list
    seeds: list
    provenance: dict
    source: str

    def __len__(self) -> int:
        return int(self.Q.shape[0])

    @property
    def fingerprint(self) -> str:
        """:func:`table_fingerprint` of the design inputs (stored in the file as well)."""
        return table_fingerprint(self.design)


def _plain(v: object) -> object:
    """JSON-friendly copy of a settings value (tuples to lists, numpy to float)."""
    if isinstance(v, (tuple, list, np.ndarray)):
        return [_plain(x) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, float, np.integer, np.floating)):
        return float(v)
    return v


def design_inputs(settings) -> dict:
    """The design inputs of ``settings`` as stored in a table (JSON-friendly values)."""
    return {f: _plain(getattr(settings, f)) for f in DESIGN_FIELDS}


def table_fingerprint(design: dict) -> str:
    """SHA-256 of the :data:`DESIGN_FIELDS` of a table's design inputs (stored in the table)."""
    rec = {k: design.get(k) for k in DESIGN_FIELDS}
    return hashlib.sha256(json.dumps(rec, sort_keys=True).encode()).hexdigest()


def design_mismatch(table: ShapeTable, settings, vertices: list) -> list[str]:
    """Why a table does not fit ``settings`` / ``vertices`` (empty when it fits).

    The table's stored fingerprint is compared with the settings' (:func:`table_fingerprint`
    of :func:`design_inputs`); when they differ, the differing fields are named. The vertex
    models are compared as well (``rtol = 1e-9``), so a change of the model code is detected
    too.
    """
    want = design_inputs(settings)
    out = []
    if table.fingerprint != table_fingerprint(want):
        out = [f"{k}: table {table.design.get(k)!r}, settings {v!r}"
               for k, v in want.items() if table.design.get(k) != v] or \
            [f"fingerprint: table {table.fingerprint[:12]}, settings "
             f"{table_fingerprint(want)[:12]}"]
    if not out:
        same = len(table.vertices) == len(vertices) and all(
            np.allclose(a, b, rtol=1e-9, atol=1e-12 * max(1.0, float(np.abs(b).max())))
            for va, vb in zip(table.vertices, vertices) for a, b in zip(va, vb))
        if not same:
            out.append("vertex models: differ from the ones the table was certified against")
    return out


def table_path(polytope: str) -> Path:
    """Shipped table for a vertex set (``data/realtime_<polytope>.json``).

    The folder is :data:`DATA_DIR` unless the caller runs inside
    :func:`scv_qmm.datafiles.using_data_dir` (an FMU instance reading its own resources).
    """
    return data_dir(DATA_DIR) / f"realtime_{polytope}.json"


def _hint() -> str:
    return f"regenerate it with `{REGENERATE}` or use mode='exact'"


def _arr(doc: dict, key: str, shape: tuple, where: str) -> np.ndarray:
    a = np.array(doc[key], dtype=float)
    if a.shape != shape or not np.all(np.isfinite(a)):
        got = f"shape {a.shape}" if a.shape != shape else "non-finite entries"
        raise RealtimeTableError(f"{where}: '{key}' must be finite with shape {shape}, "
                                 f"got {got}; {_hint()}")
    return a


def load_table(path: Path) -> ShapeTable:
    """Read and structurally check a table (no certificate here, see ``realtime.py``).

    Raises
    ------
    RealtimeTableError
        Missing or unreadable file, other format or version, malformed entries; the message
        names the file and the regeneration command.
    """
    hint = _hint()
    try:
        doc = json.loads(Path(path).read_text())
    except FileNotFoundError as exc:
        raise RealtimeTableError(f"realtime shape table {path} not found; {hint}") from exc
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RealtimeTableError(f"realtime shape table {path} is unreadable ({exc}); "
                                 f"{hint}") from exc
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise RealtimeTableError(f"{path} is not a realtime shape table; {hint}")
    if doc.get("version") != TABLE_VERSION:
        raise RealtimeTableError(f"{path} has table version {doc.get('version')!r}, this code "
                                 f"reads version {TABLE_VERSION}; {hint}")
    try:
        Nb = np.array(doc["Nb"], dtype=float)
        if Nb.ndim != 2 or Nb.shape[0] != 4 or not np.all(np.isfinite(Nb)):
            raise RealtimeTableError(f"{path}: 'Nb' must be a finite 4 x r matrix; {hint}")
        r = Nb.shape[1]
        shapes = doc["shapes"]
        if not isinstance(shapes, list) or not shapes:
            raise RealtimeTableError(f"{path}: no shapes; {hint}")
        mats = {k: [] for k in ("Q", "W", "Y", "X")}
        want = {"Q": (4, 4), "W": (r, r), "Y": (2, 4), "X": (2, 2)}
        for i, s in enumerate(shapes):
            for k in mats:
                mats[k].append(_arr(s, k, want[k], f"{path} shape {i}"))
        vertices = [tuple(_arr(v, k, sh, f"{path} vertex {i}")
                          for k, sh in (("Phi", (4, 4)), ("Gd", (4, 4)), ("G", (4, 2))))
                    for i, v in enumerate(doc["vertices"])]
        design = dict(doc["design"])
        if doc.get("fingerprint") != table_fingerprint(design):
            got = str(doc.get("fingerprint"))[:12]
            raise RealtimeTableError(f"{path}: stored fingerprint {got} does not match its "
                                     f"design inputs (edited or from an older version); {hint}")
        return ShapeTable(*(np.stack(mats[k]) for k in ("Q", "W", "Y", "X")), Nb, design,
                          vertices,
                          [str(s.get("origin", "")) for s in shapes], list(doc.get("seeds", [])),
                          dict(doc.get("provenance", {})), str(path))
    except RealtimeTableError:
        raise
    except (KeyError, TypeError, ValueError) as exc:
        raise RealtimeTableError(f"{path}: malformed table ({exc!r}); {hint}") from exc


def save_table(path: Path, table: ShapeTable) -> None:
    """Write ``table`` as JSON (see the module docstring for the layout)."""
    L = lambda a: np.asarray(a, dtype=float).tolist()  # noqa: E731
    doc = {
        "format": FORMAT, "version": TABLE_VERSION, "design": table.design,
        "fingerprint": table.fingerprint,
        "vertices": [{"Phi": L(P), "Gd": L(D), "G": L(G)} for P, D, G in table.vertices],
        "Nb": L(table.Nb),
        "shapes": [{"Q": L(table.Q[i]), "W": L(table.W[i]), "Y": L(table.Y[i]),
                    "X": L(table.X[i]), "origin": table.origins[i]} for i in range(len(table))],
        "seeds": table.seeds, "provenance": table.provenance,
    }
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(doc, indent=1) + "\n")
