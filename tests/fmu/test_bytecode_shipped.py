"""The built FMUs ship checked hash-based bytecode of every module (issue 15, start-up).

Each ``resources/**.py`` has its ``__pycache__/<stem>.<tag>.pyc``, compiled from exactly the
shipped bytes (the hash in the file is that source's), so an importer compiles nothing.
"""
from __future__ import annotations

import importlib.util
import sys
import zipfile

import pytest

from buildtools.bytecode import cache_name

pytestmark = pytest.mark.fmu

FLAGS_CHECKED_HASH = 0b11   # PEP 552: hash-based, check_source


@pytest.mark.parametrize("name", ["SupercavPlant.fmu", "QMMController.fmu"])
def test_every_module_has_its_checked_hash_pyc(fmu_dir, name):
    with zipfile.ZipFile(fmu_dir / name) as z:
        names = set(z.namelist())
        sources = sorted(n for n in names if n.startswith("resources/") and n.endswith(".py"))
        assert len(sources) > 10
        pycs = {n for n in names if n.endswith(".pyc")}
        assert pycs == {cache_name(n) for n in sources}
        for src in sources:
            data = z.read(cache_name(src))
            assert data[:4] == importlib.util.MAGIC_NUMBER, src
            assert int.from_bytes(data[4:8], "little") == FLAGS_CHECKED_HASH, src
            assert data[8:16] == importlib.util.source_hash(z.read(src)), src
    assert all(f".{sys.implementation.cache_tag}.pyc" in n for n in pycs)
