"""A C host whose PYTHONFMU_PYTHON is of another minor version than libpython (issue 13).

The interpreter looks for ``<env>/lib/python3.X`` with the X of the loaded libpython; an
environment of another minor version contributes no packages, which used to read only as
``No module named 'numpy'``. The shim now says what is wrong, as a warning of fmi2Instantiate.
"""
from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.fmu


def _c_host(folder: Path) -> Path:
    from buildtools.shim import fmi_headers

    exe = folder / "c_host"
    proc = subprocess.run(["gcc", "-O1", f"-I{fmi_headers()}", "-o", str(exe),
                           str(ROOT / "buildtools" / "c_host.c"), "-ldl"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return exe


def _environment(root: Path, minor: str) -> Path:
    """A virtual environment layout (pyvenv.cfg, bin/python) whose lib/ is of Python ``minor``."""
    base = Path(getattr(sys, "_base_executable", sys.executable))
    (root / "bin").mkdir(parents=True)
    (root / "lib" / f"python{minor}" / "site-packages").mkdir(parents=True)
    (root / "pyvenv.cfg").write_text(f"home = {base.parent}\ninclude-system-site-packages = false\n")
    (root / "bin" / "python").symlink_to(base)
    return root / "bin" / "python"


def _run(tmp_path: Path, fmu_dir: Path, python: Path) -> subprocess.CompletedProcess:
    folder = tmp_path / "plant"
    if not folder.exists():
        with zipfile.ZipFile(fmu_dir / "SupercavPlant.fmu") as z:
            z.extractall(folder)
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "LD_PRELOAD", "VIRTUAL_ENV")}
    env["PYTHONFMU_PYTHON"] = str(python)
    exe = tmp_path / "c_host" if (tmp_path / "c_host").exists() else _c_host(tmp_path)
    return subprocess.run([str(exe), str(folder), "SupercavPlant", "2", "0.008"],
                          capture_output=True, text=True, timeout=600, env=env)


def test_an_environment_of_another_minor_version_is_named_as_the_problem(fmu_dir, tmp_path):
    here = sysconfig.get_python_version()                      # the build's libpython, 3.X
    other = "3.99"
    proc = _run(tmp_path, fmu_dir, _environment(tmp_path / "env", other))
    out = proc.stdout + proc.stderr
    assert "status=1" in out and f"has no lib/python{here}" in out, out    # the warning
    assert f"the loaded libpython is {here}" in out
    # ... and what it explains: no numpy, so no instance; the host ends normally (no abort)
    assert "No module named 'numpy'" in out and "fmi2Instantiate -> NULL" in out
    assert proc.returncode not in (134, 139) and proc.returncode >= 0, out


def test_an_environment_of_the_same_minor_version_gives_no_warning(fmu_dir, tmp_path):
    proc = _run(tmp_path, fmu_dir, Path(sys.executable))      # the project's own environment
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert "has no lib/python" not in out and "status=1" not in out, out
    assert "fmi2DoStep" in out and "host exits with 0" in out
