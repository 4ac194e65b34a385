"""The precompiled bytecode build_fmus.py ships in the FMUs (buildtools.bytecode, issue 15).

An extracted FMU must import its modules from the shipped ``.pyc`` without compiling, and a
source changed after the build must still be compiled from source, never run from stale
bytecode; the files are what ``py_compile`` writes with ``CHECKED_HASH``.
"""
from __future__ import annotations

import py_compile
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from buildtools.bytecode import bytecode_entries, cache_name, hash_pyc

TAG = sys.implementation.cache_tag


def test_cache_name_of_shipped_modules_only():
    assert cache_name("resources/pkg/mod.py") == f"resources/pkg/__pycache__/mod.{TAG}.pyc"
    assert cache_name("resources/top.py") == f"resources/__pycache__/top.{TAG}.pyc"
    assert cache_name("resources/pkg/data.json") is None
    assert cache_name("binaries/linux64/x.py") is None
    assert cache_name("resources/pkg/mod.py", tag="cpython-312").endswith("mod.cpython-312.pyc")


def test_same_bytes_as_py_compile_checked_hash(tmp_path):
    source = b"import math\nX = {'a', 'b'}\n\ndef f(x):\n    return math.sqrt(x)\n"
    src = tmp_path / "mod.py"
    src.write_bytes(source)
    out = tmp_path / "mod.pyc"
    py_compile.compile(str(src), cfile=str(out), dfile="resources/mod.py", doraise=True,
                       optimize=0, invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
    assert hash_pyc(source, "resources/mod.py") == out.read_bytes()


def test_a_syntax_error_fails_the_build():
    with pytest.raises(SyntaxError):
        hash_pyc(b"def f(:\n", "resources/bad.py")


def _fmu(path: Path, files: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        for name, data in files.items():
            z.writestr(name, data)
        z.writestr("modelDescription.xml", b"<x/>")
    with zipfile.ZipFile(path) as src:
        extra = bytecode_entries(src)
    with zipfile.ZipFile(path, "a") as z:
        for info, data in extra:
            z.writestr(info, data)
    return path


IMPORT = """
import sys
sys.path.insert(0, sys.argv[1])
import pkg.mod, top
print(pkg.mod.VALUE, top.VALUE, pkg.mod.__file__ == pkg.mod.f.__code__.co_filename)
"""


def test_an_extracted_fmu_imports_the_bytecode_and_recompiles_a_changed_source(tmp_path):
    fmu = _fmu(tmp_path / "t.fmu", {"resources/pkg/__init__.py": b"",
                                    "resources/pkg/mod.py": b"VALUE = 1\ndef f():\n    pass\n",
                                    "resources/top.py": b"VALUE = 'top'\n"})
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
        assert {f"resources/pkg/__pycache__/__init__.{TAG}.pyc",
                f"resources/pkg/__pycache__/mod.{TAG}.pyc",
                f"resources/__pycache__/top.{TAG}.pyc"} <= names
        assert not [n for n in names if n.endswith(".pyc") and not n.startswith("resources/")]
        z.extractall(tmp_path / "x")
        again = bytecode_entries(z)
    assert again == []                                   # nothing added twice
    res = tmp_path / "x" / "resources"

    def run(*flags):
        proc = subprocess.run([sys.executable, *flags, "-c", IMPORT, str(res)],
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, proc.stderr
        return proc

    proc = run("-v", "-B")           # -B: nothing written, so the shipped files are what is read
    assert proc.stdout.split() == ["1", "top", "True"]     # code objects name the real file
    for mod in ("pkg/mod", "top"):
        path = res / Path(mod).parent / "__pycache__" / f"{Path(mod).name}.{TAG}.pyc"
        assert f"code object from '{path}'" in proc.stderr, proc.stderr
    (res / "pkg" / "mod.py").write_bytes(b"VALUE = 2\ndef f():\n    pass\n")  # same size, mtime
    proc = run("-B")
    assert proc.stdout.split() == ["2", "top", "True"]
