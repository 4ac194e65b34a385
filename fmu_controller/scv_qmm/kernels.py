"""The compiled per-sample arithmetic (``_kernels.c``) and its loader.

The controller's per-sample arithmetic is chains of small products and element-wise operations
on arrays of a few dozen entries (the 48 shapes' closed-form QP and the (17) check, the sets'
selection and contraction, the latency test). In numpy each link of such a chain is a call of
about a microsecond; ``_kernels.c`` does each chain in one call, with the numpy form's
operations in the same order, so the numbers are bit for bit the same
(tests/unit/controller/test_qmm_kernels.py compares both on random cases and along closed
loops).

The library is optional. :func:`build` compiles it with the machine's C compiler (``cc``;
``scripts/setup.sh`` builds it for the source tree with ``python
fmu_controller/scv_qmm/kernels.py``, ``build_fmus.py`` into the controller FMU's resources).
When it is absent, does not load or was built from another source, :data:`LIB` is None and
the callers use their numpy forms, which stay the reference: the same results, slower.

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

__all__ = ["LIB", "LIB_NAME", "SOURCE", "build", "load", "describe", "source_hash", "mv",
           "dot", "RtContext", "SetsContext", "context"]

SOURCE = Path(__file__).with_name("_kernels.c")
LIB_NAME = "_kernels.so" if sys.platform != "win32" else "_kernels.dll"
_P, _D, _I = ctypes.c_void_p, ctypes.c_double, ctypes.c_int
_SIGNATURES = (("scv_shape_values", (_I, _P, _P, _D, _D, _D, _D, _P, _P, _P, _I, _P, _P), _I),
               ("scv_root", (_I, _P, _P), _D),
               ("scv_rt_values", (_P, _I), _I),
               ("scv_rt_quad", (_P, _I, _D, _D, _D, _D, _D, _D), _D),
               ("scv_rt_first", (_P,), _I),
               ("scv_sets_select", (_P, _D), _I),
               ("scv_sets_contracts", (_P, _D, _D), _I),
               ("scv_sets_refine", (_P, _D), _I),
               ("scv_vote", (_P, _P, _P, _P, _P), None))
"""The library's functions: ``(name, argtypes, restype)``."""


def source_hash(path: Path = SOURCE) -> str:
    """The first 16 hex digits of the SHA-256 of ``_kernels.c``: compiled into the library,
    compared by :func:`load` (a library built from another source is ignored)."""
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


CFLAGS = ("-O3", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math", "-std=c99")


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
    the one next to this module (a stale build)."""
    return _load(path)[0]


def _load(path: Path | None) -> tuple[ctypes.CDLL | None, str]:
    """:func:`load` and why it gives None ("" when it loads)."""
    path = Path(path) if path is not None else SOURCE.with_name(LIB_NAME)
    if not path.is_file():
        return None, f"no {path.name} (not built)"
    try:
        lib = ctypes.CDLL(str(path))
        lib.scv_kernels_hash.restype = ctypes.c_char_p
        if lib.scv_kernels_hash().decode("ascii") != source_hash():
            return None, f"{path.name} was built from another _kernels.c (rebuild it)"
        for name, args, res in _SIGNATURES:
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


class RtContext(_Context):
    """``rt_ctx`` of ``_kernels.c`` (the real-time strategy's sample)."""

    _fields_ = [(k, _I) for k in ("n", "d", "r")] + \
        [(k, _P) for k in ("Qi16", "Wi", "Kq", "Kw", "NbT", "Q1")] + \
        [(k, _D) for k in ("R00", "R11", "r01")] + \
        [(k, _P) for k in ("xs", "Phi", "Gd", "G", "box", "cmax", "f", "S", "q", "P", "wis",
                           "vals", "U", "X0d")] + \
        [(k, _D) for k in ("backoff", "gfloor", "tol", "tol_u", "C00", "C01", "C11")] + \
        [(k, _P) for k in ("tail", "first")]


class SetsContext(_Context):
    """``sets_ctx`` of ``_kernels.c`` (the augmented sets' sample)."""

    _fields_ = [(k, _I) for k in ("N", "n", "nv")] + \
        [(k, _P) for k in ("Pflat", "F", "T", "lam", "Z0", "Z1", "PlastT", "A", "B", "rho",
                           "xi", "u", "g", "out")]


def context(cls: type, **values) -> tuple[_Context, ctypes.c_void_p]:
    """A bound context of ``cls`` and its address (what the kernels take)."""
    ctx = cls().bind(**values)
    return ctx, ctypes.cast(ctypes.pointer(ctx), ctypes.c_void_p)


# LIB: the loaded library, or None (the numpy forms run)
LIB, _why = (None, "SCV_QMM_KERNELS=0") if os.environ.get("SCV_QMM_KERNELS", "1") == "0" \
    else _load(None)
_DESCRIPTION = (f"compiled kernels ({LIB_NAME}, source {LIB.scv_kernels_hash().decode()})"
                if LIB is not None else f"numpy forms, the same numbers, slower: {_why}")


if __name__ == "__main__":  # python fmu_controller/scv_qmm/kernels.py: build next to it
    try:
        print(f"scv_qmm kernels: built {build()}")
    except RuntimeError as exc:
        print(f"{exc}; the controller uses its numpy forms (same results, slower)")
