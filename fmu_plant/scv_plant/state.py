"""Binary serialisation of the full simulator state (time, state, delay buffer, counters).

Layout (little endian)::

    magic  b"SCVPLNT\\0"  | uint32 version | uint32 n_config | n_config float64 configuration
    float64 t_anchor, h | int64 k | float64 x[4] | int64 n_linear, n_contact
    float64 uniform-grid start time, spacing | int64 N
    float64 T[N] | Y[N,3] | DR[N,3] | DL[N,3]

The configuration (parameters, ``dt``, ``t0``, ``x0``, ``u_limit``) must equal the target
simulator's bit for bit, so a state can only be restored into the same plant.  Restoring a state
replays subsequent steps bit-exactly: the state holds every knot that later steps can read
(knots older than ``time - tau - dt``, which no later query reaches, are left out).

References
----------
.. [1] Modelica Association, FMI 2.0 standard, "fmi2GetFMUstate / fmi2SerializeFMUstate".
"""

from __future__ import annotations

import math
import struct
from typing import TYPE_CHECKING

import numpy as np

from .errors import StateError

if TYPE_CHECKING:  # pragma: no cover
    from .simulator import PlantSimulator

__all__ = ["VERSION", "pack", "unpack_into"]

MAGIC = b"SCVPLNT\x00"
VERSION = 1
_HEAD = struct.Struct("<8sII")
_MID = struct.Struct("<ddq4dqqddq")
_FIELDS = ("g", "m", "n", "Rn", "R", "L", "V", "sigma", "Cx0", "k_Rc", "cavitator_in_a11",
           "dt", "t0", "x0[0]", "x0[1]", "x0[2]", "x0[3]", "u_limit[0]", "u_limit[1]")


def _config(sim: "PlantSimulator") -> np.ndarray:
    p = sim.p
    lim = sim.u_limit if sim.u_limit is not None else (0.0, 0.0)  # 0: no limit (never valid)
    vals = [p.g, p.m, p.n, p.Rn, p.R, p.L, p.V, p.sigma, p.Cx0, p.k_Rc,
            1.0 if p.cavitator_in_a11 else 0.0, sim.dt, sim.t0, *sim.x0.tolist(), *lim]
    return np.array(vals, dtype="<f8")


def pack(sim: "PlantSimulator") -> bytes:
    """Serialise ``sim`` (see the module docstring for the layout)."""
    cfg = _config(sim)
    buf = sim._buf
    s, e = buf.first_needed(sim.time - sim._tau - sim.dt), buf.end  # older knots: never read
    T, Y, DR, DL = buf.T[s:e], buf.H[s:e, 0:3], buf.H[s:e, 3:6], buf.H[s:e, 6:9]
    head = _HEAD.pack(MAGIC, VERSION, cfg.shape[0])
    mid = _MID.pack(sim._t_anchor, sim._h, sim._k, *sim._x, sim.n_linear, sim.n_contact,
                    sim._uni_t, sim._uni_dts, T.shape[0])
    arrays = [np.ascontiguousarray(a, dtype="<f8").tobytes() for a in (T, Y, DR, DL)]
    return b"".join([head, cfg.tobytes(), mid, *arrays])


def unpack_into(sim: "PlantSimulator", b: bytes) -> None:
    """Validate ``b`` and load it into ``sim``; raises :class:`StateError` on any problem."""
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
    cfg_ref = _config(sim)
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
            or k < 0 or uni_dts < 0.0 or uni_dts > sim.dt * (1 + 1e-9)):
        raise StateError("state: time (t_anchor, h, k, grid) or x is not finite/valid")
    if not np.isfinite(data).all():
        raise StateError("state: delay buffer contains nonfinite values")
    if N > 1 and not (np.diff(T) > 0.0).all():
        raise StateError("state: delay buffer times are not strictly increasing")
    t = t_anchor + k * h
    if T[-1] != t or not (Y[-1] == np.array(x[:3])).all() or T[0] < sim.t0:
        raise StateError("state: delay buffer does not end at the state's time and (z, w, theta)")
    if n_lin < 0 or n_con < 0:
        raise StateError("state: negative step counters")
    sim._buf.load(T, Y, DR, DL)
    sim._t_anchor, sim._h, sim._k = t_anchor, h, k
    sim._x = x
    sim.n_linear, sim.n_contact = n_lin, n_con
    sim._uni_t, sim._uni_dts = uni_t, uni_dts
