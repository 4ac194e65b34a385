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

Environment: ``SCV_QMM_KERNELS=0`` ignores the library (the numpy forms run).
"""
from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys
from pathlib import Path

__all__ = ["LIB", "LIB_NAME", "SOURCE", "VERSION", "build", "load"]

SOURCE = Path(__file__).with_name("_kernels.c")
LIB_NAME = "_kernels.so" if sys.platform != "win32" else "_kernels.dll"
VERSION = 2
"""``scv_kernels_version()`` this loader expects (a stale library is ignored); raised with
every change of ``_kernels.c``'s functions."""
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
    proc = subprocess.run([cc, *CFLAGS, "-o", str(tmp.resolve()), SOURCE.name, "-lm"],
                          cwd=SOURCE.parent, capture_output=True, text=True)
    if proc.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise RuntimeError(f"scv_qmm kernels: {cc} failed:\n{proc.stderr.strip()}")
    os.replace(tmp, out)
    return out


def load(path: Path | None = None) -> ctypes.CDLL | None:
    """The library at ``path`` (default: next to this module) with its signatures declared,
    or None when it is absent, does not load, or is of another version."""
    path = Path(path) if path is not None else SOURCE.with_name(LIB_NAME)
    if not path.is_file():
        return None
    p, d, i = ctypes.c_void_p, ctypes.c_double, ctypes.c_int
    try:
        lib = ctypes.CDLL(str(path))
        lib.scv_kernels_version.restype = i
        if lib.scv_kernels_version() != VERSION:
            return None
        for name, args, res in (("scv_shape_values", (i, p, p, d, d, d, d, p, p, p, i, p, p), i),
                                ("scv_root", (i, p, p), d),
                                ("scv_member_values", (i, i, p, p, d, p), None),
                                ("scv_row_dots", (i, i, p, p, p), None)):
            fn = getattr(lib, name)
            fn.argtypes, fn.restype = args, res
    except (OSError, AttributeError):
        return None
    return lib


LIB = None if os.environ.get("SCV_QMM_KERNELS", "1") == "0" else load()
"""The loaded library, or None (the numpy forms run)."""


if __name__ == "__main__":  # python fmu_controller/scv_qmm/kernels.py: build next to it
    try:
        print(f"scv_qmm kernels: built {build()}")
    except RuntimeError as exc:
        print(f"{exc}; the controller uses its numpy forms (same results, slower)")
