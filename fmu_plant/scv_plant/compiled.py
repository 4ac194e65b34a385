"""The compiled contact-free chunk (``_kernels.c``), its numpy twin and its loader.

A contact-free chunk of the step (:class:`scv_plant.kernels.LinearChunk`) is a few small
products and element-wise operations: the linear map, the screening against the cavity wall,
the knots written into the delay buffer. In numpy each is a call of about a microsecond, and
they were most of the plant's doStep (issue 15); ``_kernels.c`` does the chunk in one call.
:func:`linear_chunk_numpy` is the same computation in numpy, operation for operation, so both
give the same bits (tests/unit/plant/test_plant_compiled.py compares them on random cases and
along trajectories, contact and non-finite states included); it runs when the library is
absent. The contact path (:func:`scv_plant.kernels.contact_loop`) stays Python in both.

**The deterministic form.** A BLAS product sums in the order of the BLAS kernel the machine
dispatches to, which no second implementation can follow. The chunk's products are therefore
:func:`mv`: element-wise products added one column at a time from 0.0 (numpy's reduction over
the first axis of a C-contiguous product array), which the C code does in the same order: the
same bits on every machine and BLAS build. (Summing each row instead, numpy's pairwise order,
is as deterministic but about twice as slow in numpy for these shapes: many short rows.) The
step's trajectories differ from the BLAS products' in the last bits only
(docs/plant.md, *Compiled chunk*).

The library is optional. :func:`build` compiles it with the machine's C compiler (``cc``;
``scripts/setup.sh`` builds it for the source tree with ``python
fmu_plant/scv_plant/compiled.py``, ``build_fmus.py`` into the plant FMU's resources). When it
is absent, does not load or was built from another source, :data:`LIB` is None and the numpy
form runs: the same numbers, slower. (The controller has its own loader of the same shape,
``scv_qmm.kernels``: the two FMUs share no module.)

Environment: ``SCV_PLANT_KERNELS=0`` ignores the library (the numpy form runs).

This module imports only the standard library and numpy (``build_fmus.py`` loads it alone to
build the library).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

__all__ = ["LIB", "LIB_NAME", "SOURCE", "build", "load", "describe", "source_hash", "mv",
           "ChunkContext", "linear_chunk_numpy", "address"]

SOURCE = Path(__file__).with_name("_kernels.c")
LIB_NAME = "_kernels.so" if sys.platform != "win32" else "_kernels.dll"
_P, _L, _I = ctypes.c_void_p, ctypes.c_long, ctypes.c_int
_SIGNATURES = (("scv_linear_chunk", (_P, _P, _P, _L, _P, _P, _P, _L, _L, _I), _L),)
"""The library's functions: ``(name, argtypes, restype)``."""

CFLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math", "-std=c99")

fmax_reduce = np.fmax.reduce


def source_hash(path: Path = SOURCE) -> str:
    """The first 16 hex digits of the SHA-256 of ``_kernels.c``: compiled into the library,
    compared by :func:`load` (a library built from another source is ignored)."""
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def build(dest: Path | None = None, cc: str | None = None) -> Path:
    """Compile ``_kernels.c`` into ``dest`` (default: next to it); returns the library path.

    Raises
    ------
    RuntimeError
        No C compiler, or the compilation failed (its output in the message).
    """
    dest = Path(dest) if dest is not None else SOURCE.parent
    cc = cc or os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise RuntimeError("scv_plant kernels: no C compiler (cc) found")
    out = dest / LIB_NAME
    tmp = dest / (LIB_NAME + ".tmp")
    # run in the source's folder with its bare name: no build path ends up in the library
    proc = subprocess.run([cc, *CFLAGS, f'-DSCV_KERNELS_HASH="{source_hash()}"', "-o",
                           str(tmp.resolve()), SOURCE.name, "-lm"],
                          cwd=SOURCE.parent, capture_output=True, text=True)
    if proc.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise RuntimeError(f"scv_plant kernels: {cc} failed:\n{proc.stderr.strip()}")
    os.replace(tmp, out)
    return out


def load(path: Path | None = None) -> ctypes.CDLL | None:
    """The library at ``path`` (default: next to this module) with its signatures declared,
    or None when it is absent, does not load, or was built from another ``_kernels.c`` than
    the one next to this module (a stale build)."""
    return _load(path)[0]


def _load(path: Path | None) -> tuple[ctypes.CDLL | None, str]:
    """:func:`load` and why it gives None ("" when it loads)."""
    path = Path(path) if path is not None else SOURCE.with_name(LIB_NAME)
    if not path.is_file():
        return None, f"no {path.name} (not built)"
    try:
        lib = ctypes.CDLL(str(path))
        lib.scv_plant_kernels_hash.restype = ctypes.c_char_p
        if lib.scv_plant_kernels_hash().decode("ascii") != source_hash():
            return None, f"{path.name} was built from another _kernels.c (rebuild it)"
        for name, args, res in _SIGNATURES:
            fn = getattr(lib, name)
            fn.argtypes, fn.restype = args, res
    except (OSError, AttributeError, UnicodeDecodeError) as exc:
        return None, f"{path.name} does not load ({exc})"
    return lib, ""


def describe() -> str:
    """One line on which form the plant runs (for logs); reads no file."""
    return _DESCRIPTION


def address(a: np.ndarray) -> int:
    """The data address of a C-contiguous float64 array (for the kernel's pointers)."""
    if a.dtype != np.float64 or not a.flags.c_contiguous:
        raise ValueError("scv_plant kernels: arrays must be C-contiguous float64")
    return a.ctypes.data


def mv(MT: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``M @ x`` in the kernel's order from ``MT = M.T`` (K, R) C-contiguous and ``x`` (K,):
    ``(MT * x[:, None]).sum(0)``, i.e. ``((0.0 + M[:, 0] x[0]) + M[:, 1] x[1]) + ...``."""
    return (MT * x[:, None]).sum(axis=0)


class ChunkContext(ctypes.Structure):
    """``chunk_ctx`` of ``_kernels.c``: one LinearChunk's constants and work arrays (kept
    alive by the context)."""

    _fields_ = [("m", _L), ("GT", _P), ("Wz", _P), ("Iz", _P), ("limit", ctypes.c_double),
                ("out", _P), ("zd", _P)]

    @classmethod
    def of(cls, lc, limit: float) -> ctypes.c_void_p:
        """The context of LinearChunk ``lc`` with the contact threshold ``limit`` [m], as the
        address the kernel takes."""
        Iz = lc.Iz.astype(np.int64)
        keep = (lc.GT, lc.Wz, Iz, np.empty(lc.GT.shape[1]), np.empty(lc.Wz.shape[1]))
        ctx = cls(lc.m, address(lc.GT), address(lc.Wz), Iz.ctypes.data, limit,
                  *(address(a) for a in keep[3:]))
        ctx._arrays = keep
        return ctypes.cast(ctypes.pointer(ctx), ctypes.c_void_p)


def linear_chunk_numpy(lc, limit: float, io: np.ndarray, offsets: np.ndarray, n_rest: int,
                       zd: np.ndarray | None, T: np.ndarray, H: np.ndarray, e: int, i0: int,
                       inner: bool) -> int:
    """The numpy form of ``scv_linear_chunk`` (``_kernels.c``), which documents the arguments:
    the linear map of LinearChunk ``lc`` from ``io[0:6]``, screened against ``limit``; writes
    the knots before the first substep that touches into ``T``/``H`` from ``e``; ``io[8:12]``
    the state at the last knot written, ``io[12]`` 1.0 when every value written is finite.
    Returns the substeps written."""
    with np.errstate(all="ignore"):
        out = lc.run(io[:6])           # mv(lc.GT, .): the kernel's order
        if zd is None:
            zd = (lc.Wz * H.reshape(-1).take(lc.Iz + 9 * i0)).sum(axis=0)
        absS = np.abs(out[lc.screen] - zd)
        ks = (lc.m if not fmax_reduce(absS) >= limit    # fmax skips NaN, as >= does
              else int((absS >= limit).argmax()) // 4)
        if ks:
            H[e - 1, 3:6] = out[0:3]
            if inner:
                H[e - 1, 6:9] = out[0:3]
            times = io[6] + offsets[:ks]
            if ks >= n_rest:
                times[n_rest - 1] = io[7]
            rows = lc.knot_rows(out)[:ks]
            T[e:e + ks], H[e:e + ks] = times, rows
            io[8:11] = rows[-1, 0:3]
            io[11] = out[lc.q][ks - 1]
            io[12] = 1.0 if np.isfinite(out[:3 + 9 * ks]).all() else 0.0   # what was written
        else:
            io[8:12], io[12] = io[0:4], 1.0
    return ks


# LIB: the loaded library, or None (the numpy form runs)
LIB, _why = (None, "SCV_PLANT_KERNELS=0") if os.environ.get("SCV_PLANT_KERNELS", "1") == "0" \
    else _load(None)
_DESCRIPTION = (f"compiled kernel ({LIB_NAME}, source {LIB.scv_plant_kernels_hash().decode()})"
                if LIB is not None else f"numpy form, the same numbers, slower: {_why}")


if __name__ == "__main__":  # python fmu_plant/scv_plant/compiled.py: build next to it
    try:
        print(f"scv_plant kernels: built {build()}")
    except RuntimeError as exc:
        print(f"{exc}; the plant uses its numpy form (same results, slower)")
