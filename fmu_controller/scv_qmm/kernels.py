"""The compiled inner loops (``_kernels.c``) and their loader.

The controller's per-sample arithmetic is a few BLAS products followed by chains of
element-wise operations on arrays of a few dozen entries (the 48 shapes' closed-form QP, the
sets' Newton root and member values). In numpy each link of such a chain is a call of about a
microsecond; ``_kernels.c`` does the chains in one call each, with exactly numpy's operations
in numpy's order, so the numbers are bit for bit the same (tests/unit/controller/
test_qmm_kernels.py compares both on random cases and along a closed-loop run).

The library is optional. :func:`build` compiles it with the machine's C compiler (``cc``;
``scripts/setup.sh`` builds it for the source tree with ``python
fmu_controller/scv_qmm/kernels.py``, ``build_fmus.py`` into the controller FMU's resources). When it is absent or does not load, :data:`LIB` is None and the callers use
their numpy forms, which stay the reference: the same results, slower.

**The deterministic forms.** A BLAS product sums in the order of the BLAS kernel the machine
dispatches to, which no second implementation can follow. The per-sample products of the
real-time strategy and of the sets are therefore written as :func:`mv` and :func:`dot`
(element-wise products summed along a contiguous last axis, numpy's pairwise summation), which
the C code does in the same order. Both forms give the same bits, on every machine and BLAS
build. Construction-time work (designs, certificates of the stored shapes and sets) stays with
numpy and LAPACK.

Environment: ``SCV_QMM_KERNELS=0`` ignores the library (the numpy forms run).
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

__all__ = ["LIB", "LIB_NAME", "SOURCE", "build", "load", "why_not", "describe",
           "source_hash", "mv", "dot",
           "RtContext", "SetsContext", "context"]

SOURCE = Path(__file__).with_name("_kernels.c")
LIB_NAME = "_kernels.so" if sys.platform != "win32" else "_kernels.dll"
def source_hash(path: Path = SOURCE) -> str:
    """The first 16 hex digits of the SHA-256 of ``_kernels.c``: compiled into the library,
    compared by :func:`load` (a library built from another source is ignored)."""
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


CFLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math", "-std=c99")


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
        raise RuntimeError("scv_qmm kernels: no C compiler (cc) found")
    out = dest / LIB_NAME
    tmp = dest / (LIB_NAME + ".tmp")
    # run in the source's folder with its bare name: no build path ends up in the library
    proc = subprocess.run([cc, *CFLAGS, f'-DSCV_KERNELS_HASH="{source_hash()}"', "-o",
                           str(tmp.resolve()), SOURCE.name, "-lm"],
                          cwd=SOURCE.parent, capture_output=True, text=True)
    if proc.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise RuntimeError(f"scv_qmm kernels: {cc} failed:\n{proc.stderr.strip()}")
    os.replace(tmp, out)
    return out


def load(path: Path | None = None) -> ctypes.CDLL | None:
    """The library at ``path`` (default: next to this module) with its signatures declared,
    or None when it is absent, does not load, or was built from another ``_kernels.c`` than
    the one next to this module (a stale build); :func:`why_not` says which."""
    lib, _ = _load(path)
    return lib


def why_not(path: Path | None = None) -> str:
    """Why :func:`load` gives None for ``path`` ("" when it loads)."""
    return _load(path)[1]


def _load(path: Path | None) -> tuple[ctypes.CDLL | None, str]:
    path = Path(path) if path is not None else SOURCE.with_name(LIB_NAME)
    if not path.is_file():
        return None, f"no {path.name} (not built)"
    p, d, i = ctypes.c_void_p, ctypes.c_double, ctypes.c_int
    try:
        lib = ctypes.CDLL(str(path))
        lib.scv_kernels_hash.restype = ctypes.c_char_p
        if lib.scv_kernels_hash().decode("ascii") != source_hash():
            return None, f"{path.name} was built from another _kernels.c (rebuild it)"
        for name, args, res in (("scv_shape_values", (i, p, p, d, d, d, d, p, p, p, i, p, p), i),
                                ("scv_root", (i, p, p), d),
                                ("scv_rt_values", (p, i), i),
                                ("scv_rt_quad", (p, i, d, d, d, d, d, d), d),
                                ("scv_sets_select", (p, d), i),
                                ("scv_sets_contracts", (p, d, d), i),
                                ("scv_vote", (p, p, p, p, p), None)):
            fn = getattr(lib, name)
            fn.argtypes, fn.restype = args, res
    except (OSError, AttributeError, UnicodeDecodeError) as exc:
        return None, f"{path.name} does not load ({exc})"
    return lib, ""


def describe() -> str:
    """One line on which form the controller runs (for logs); reads no file (the module's
    folder may be gone: an importer that loads an FMU again removes the earlier extraction)."""
    return _DESCRIPTION


def mv(M: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``M @ x`` in the kernels' order: ``(M * x).sum(-1)`` (``M`` C-contiguous, any leading
    dimensions; pairwise sums along each row)."""
    return (M * x).sum(axis=-1)


def dot(x: np.ndarray, y: np.ndarray) -> float:
    """``x @ y`` in the kernels' order: ``(x * y).sum()``."""
    return float((x * y).sum())


class _Context(ctypes.Structure):
    """A C context: numbers and the addresses of arrays it keeps alive (``_arrays``)."""

    def bind(self, **values) -> "_Context":
        self._arrays = getattr(self, "_arrays", {})
        for name, v in values.items():
            if isinstance(v, np.ndarray):
                if v.dtype != np.float64 or not v.flags.c_contiguous:
                    raise ValueError(f"kernels: {name} must be C-contiguous float64")
                self._arrays[name] = v
                v = v.ctypes.data
            setattr(self, name, v)
        return self


_P, _D, _I = ctypes.c_void_p, ctypes.c_double, ctypes.c_int


class RtContext(_Context):
    """``rt_ctx`` of ``_kernels.c`` (the real-time strategy's sample)."""

    _fields_ = [(k, _I) for k in ("n", "d", "r")] + \
        [(k, _P) for k in ("Qi16", "Wi", "Kq", "Kw", "NbT", "Q1")] + \
        [(k, _D) for k in ("R00", "R11", "r01")] + \
        [(k, _P) for k in ("xs", "Phi", "Gd", "G", "box", "cmax", "f", "S", "q", "P", "wis",
                           "vals", "U")]


class SetsContext(_Context):
    """``sets_ctx`` of ``_kernels.c`` (the augmented sets' sample)."""

    _fields_ = [(k, _I) for k in ("N", "n", "nv")] + \
        [(k, _P) for k in ("Pflat", "F", "T", "lam", "Z0", "Z1", "PlastT", "A", "B", "rho",
                           "xi", "u", "g", "out")]


def context(cls: type, **values) -> tuple[_Context, ctypes.c_void_p]:
    """A bound context of ``cls`` and its address (what the kernels take)."""
    ctx = cls().bind(**values)
    return ctx, ctypes.cast(ctypes.pointer(ctx), ctypes.c_void_p)


if os.environ.get("SCV_QMM_KERNELS", "1") == "0":
    LIB, _DESCRIPTION = None, "numpy forms, the same numbers, slower: SCV_QMM_KERNELS=0"
else:
    LIB, _why = _load(None)
    _DESCRIPTION = (f"compiled kernels ({LIB_NAME}, source {source_hash()})" if LIB is not None
                    else f"numpy forms, the same numbers, slower: {_why}")
# LIB: the loaded library, or None (the numpy forms run)


if __name__ == "__main__":  # python fmu_controller/scv_qmm/kernels.py: build next to it
    try:
        print(f"scv_qmm kernels: built {build()}")
    except RuntimeError as exc:
        print(f"{exc}; the controller uses its numpy forms (same results, slower)")
