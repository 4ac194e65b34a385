"""Helpers for tests: FMU code in a fresh interpreter, the repository's command-line tools, the
cores' compiled libraries."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HAVE_CC = shutil.which("cc") is not None or shutil.which("gcc") is not None
"""A C compiler for the cores' optional libraries (``scv_qmm.kernels``, ``scv_plant.compiled``)."""


def load_tool(relpath: str):
    """Import a script of the repository (e.g. ``fmu_controller/tools/x.py``) as a module."""
    import importlib.util
    path = ROOT / relpath
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def run_python(code: str, *args: str, timeout: float = 600, cwd: Path | None = None,
               env: dict | None = None) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter (with the repo on sys.path); return the process."""
    full_env = dict(os.environ)
    full_env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "tests")] + [p for p in [full_env.get("PYTHONPATH")] if p])
    if env:
        full_env.update(env)
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *args],
                          capture_output=True, text=True, timeout=timeout, cwd=cwd or ROOT,
                          env=full_env)


def run_json(code: str, *args: str, **kw):
    """Run ``code`` (which prints one JSON document last) in a fresh interpreter; parse it."""
    proc = run_python(code, *args, **kw)
    if proc.returncode != 0:
        raise AssertionError(f"subprocess failed ({proc.returncode}):\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}")
    lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    return json.loads(lines[-1])


def fresh_library(loader, folder: Path):
    """The library of ``loader`` (``scv_qmm.kernels`` or ``scv_plant.compiled``) compiled from
    the current source into ``folder`` and loaded, so a stale build next to the sources cannot
    hide a change."""
    out = loader.load(loader.build(folder))
    assert out is not None, "the freshly built library did not load"
    return out


def float_bits(a):
    """The int64 bit patterns of float64 values (comparisons bit for bit, NaN included)."""
    import numpy as np
    return np.asarray(a, dtype=np.float64).view(np.int64)


def assert_bad_libraries_ignored(loader, hash_symbol: str, folder: Path) -> None:
    """``loader.load`` gives None for an absent file, a file that is no library and a library
    built from another source (its ``hash_symbol`` returns another hash), and loads one built
    from the current source."""
    assert loader.load(folder / "absent.so") is None
    junk = folder / loader.LIB_NAME
    junk.write_bytes(b"not a shared library")
    assert loader.load(junk) is None
    stale = folder / "stale.c"          # an edited _kernels.c not rebuilt: its hash differs
    stale.write_text(f'const char *{hash_symbol}(void) {{ return "0123456789abcdef"; }}\n')
    out = folder / "stale.so"
    subprocess.run([shutil.which("cc") or shutil.which("gcc"), "-shared", "-fPIC", "-o",
                    str(out), str(stale)], check=True)
    assert loader.load(out) is None
    assert loader.load(loader.build(folder)) is not None     # the current source: loads
