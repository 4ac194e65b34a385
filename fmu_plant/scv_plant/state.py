"""Binary serialisation of the full simulator state (time, state, delay buffer, counters).

Layout (little endian)::

    magic  b"SCVPLNT\\0"  | uint32 version | uint32 n_config | n_config float64 configuration
    float64 t_anchor, h | int64 k | float64 x[4] | int64 n_linear, n_contact
    float64 uniform-grid start time, spacing | int64 N
    float64 T[N] | Y[N,3] | DR[N,3] | DL[N,3]

The configuration (parameters, ``dt``, ``t0``, ``x0``, ``u_limit``, see :func:`config_vector`)
must equal the target simulator's bit for bit, so a state can only be restored into the same
plant.  This module knows the layout and its checks only: the simulator hands it a
:class:`Snapshot` and loads the one it gets back.  Restoring a state
replays subsequent steps bit-exactly: the state holds every knot that later steps can read
(knots older than ``time - tau - dt``, which no later query reaches, are left out).

References
----------
.. [1] Modelica Association, FMI 2.0 standard, "fmi2GetFMUstate / fmi2SerializeFMUstate".
"""

from __future__ import annotations

import math
import struct
from dataclasses import fields
from typing import NamedTuple, Sequence

import numpy as np

from .errors import StateError
from .params import VehicleParams

__all__ = ["VERSION", "Snapshot", "config_vector", "pack", "unpack"]

MAGIC = b"SCVPLNT\x00"
VERSION = 1
_HEAD = struct.Struct("<8sII")
_MID = struct.Struct("<ddq4dqqddq")
_FIELDS = tuple(f.name for f in fields(VehicleParams)) + (
    "dt", "t0", "x0[0]", "x0[1]", "x0[2]", "x0[3]", "u_limit[0]", "u_limit[1]")


class Snapshot(NamedTuple):
    """A simulator's dynamic state: time, state, counters and the delay-buffer knots it needs.

    ``T`` (N,) are the knot times [s]; ``Y``, ``DR``, ``DL`` (N, 3) the knot values of
    ``(z, w, theta)`` and their right/left derivatives (see :mod:`scv_plant.history`).
    """

    t_anchor: float
    h: float
    k: int
    x: tuple[float, float, float, float]
    n_linear: int
    n_contact: int
    uni_t: float
    uni_dts: float
    T: np.ndarray
    Y: np.ndarray
    DR: np.ndarray
    DL: np.ndarray


def config_vector(p: VehicleParams, dt: float, t0: float, x0: Sequence[float],
                  u_limit: tuple[float, float] | None) -> np.ndarray:
    """The configuration block (``_FIELDS``) of a simulator, little-endian float64."""
    lim = u_limit if u_limit is not None else (0.0, 0.0)  # 0: no limit (never valid)
    vals = [float(getattr(p, f.name)) for f in fields(p)] + [dt, t0, *x0, *lim]
    return np.array(vals, dtype="<f8")


def pack(cfg: np.ndarray, s: Snapshot) -> bytes:
    """Serialise ``s`` of the simulator configured by ``cfg`` (layout: module docstring)."""
    head = _HEAD.pack(MAGIC, VERSION, cfg.shape[0])
    mid = _MID.pack(s.t_anchor, s.h, s.k, *s.x, s.n_linear, s.n_contact, s.uni_t, s.uni_dts,
                    s.T.shape[0])
    arrays = [np.ascontiguousarray(a, dtype="<f8").tobytes() for a in (s.T, s.Y, s.DR, s.DL)]
    return b"".join([head, cfg.tobytes(), mid, *arrays])


def unpack(b: bytes, cfg_ref: np.ndarray, t0: float, dt: float) -> Snapshot:
    """Validate ``b`` against the target's configuration ``cfg_ref``, start time ``t0`` [s] and
    internal step ``dt`` [s]; return its snapshot or raise :class:`StateError`."""
    if not isinstance(b, (bytes, bytearray, memoryview)):
        raise StateError(f"state must be bytes, got {type(b).__name__}")
    b = bytes(b)
    if len(b) < _HEAD.size:
        raise StateError(f"state: {len(b)} bytes is too short for a plant state")
    magic, version, ncfg = _HEAD.unpack_from(b, 0)
    if magic != MAGIC:
        raise StateError("state: bad magic, not a scv_plant state")
    if version != VERSION:
        raise StateError(f"state: version {version} unsupported (expected {VERSION})")
    off = _HEAD.size
    if ncfg != cfg_ref.shape[0] or len(b) < off + 8 * ncfg + _MID.size:
        raise StateError("state: truncated or wrong configuration block")
    cfg = np.frombuffer(b, dtype="<f8", count=ncfg, offset=off)
    if cfg.tobytes() != cfg_ref.tobytes():
        diff = [f for f, a, r in zip(_FIELDS, cfg, cfg_ref) if a.tobytes() != r.tobytes()]
        raise StateError("state belongs to a plant with different " + ", ".join(diff))
    off += 8 * ncfg
    t_anchor, h, k, z, w, th, q, n_lin, n_con, uni_t, uni_dts, N = _MID.unpack_from(b, off)
    off += _MID.size
    if N < 1 or len(b) != off + 8 * 10 * N:
        raise StateError(f"state: buffer of {N} knots does not match the {len(b)} bytes given")
    data = np.frombuffer(b, dtype="<f8", offset=off)
    T = data[:N]
    Y, DR, DL = (data[N + 3 * N * i:N + 3 * N * (i + 1)].reshape(N, 3) for i in range(3))
    x = (z, w, th, q)
    if (not all(math.isfinite(v) for v in (t_anchor, h, *x, uni_t, uni_dts)) or h < 0.0
            or k < 0 or uni_dts < 0.0 or uni_dts > dt * (1 + 1e-9)):
        raise StateError("state: time (t_anchor, h, k, grid) or x is not finite/valid")
    if not np.isfinite(data).all():
        raise StateError("state: delay buffer contains nonfinite values")
    if N > 1 and not (np.diff(T) > 0.0).all():
        raise StateError("state: delay buffer times are not strictly increasing")
    t = t_anchor + k * h
    if T[-1] != t or not (Y[-1] == np.array(x[:3])).all() or T[0] < t0:
        raise StateError("state: delay buffer does not end at the state's time and (z, w, theta)")
    if n_lin < 0 or n_con < 0:
        raise StateError("state: negative step counters")
    return Snapshot(t_anchor, h, k, x, n_lin, n_con, uni_t, uni_dts, T, Y, DR, DL)
