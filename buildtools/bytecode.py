"""Precompiled bytecode for the Python modules an FMU ships (start-up cost, issue 15).

An importer extracts an FMU to a fresh folder (fmpy: a new temporary folder per run), so the
modules under ``resources/`` have no ``__pycache__`` and every instantiation compiled each of
them from source (about 80 ms for the two FMUs on the project VM). :func:`bytecode_entries`
gives, for each ``resources/**.py`` of an FMU, its bytecode as the importing interpreter would
write it, ``resources/<dir>/__pycache__/<stem>.<cache tag>.pyc``:

* **checked hash-based** (PEP 552, ``PycInvalidationMode.CHECKED_HASH``): the import compares a
  hash of the source beside it with the one in the ``.pyc``, never a timestamp (an extracted
  file's mtime says nothing); a source changed after the build is compiled from source as
  before, never run from stale bytecode;
* named with the build interpreter's cache tag (``cpython-311``) and its magic number: another
  Python (version or implementation) does not read it and compiles from source as before;
  ``-O``/``-OO`` look for ``.opt-1``/``.opt-2`` names and do the same;
* compiled from the exact bytes the FMU ships (``compile`` as ``py_compile`` does, optimisation
  level 0), so the two cannot differ.
"""
from __future__ import annotations

import importlib.util
import sys
import zipfile
from pathlib import PurePosixPath

RESOURCES = "resources/"


def cache_name(arcname: str, tag: str | None = None) -> str | None:
    """The ``__pycache__`` member name of the module ``arcname`` (None: not a shipped module,
    or an interpreter without bytecode caching)."""
    tag = sys.implementation.cache_tag if tag is None else tag
    path = PurePosixPath(arcname)
    if tag is None or not arcname.startswith(RESOURCES) or path.suffix != ".py":
        return None
    return str(path.parent / "__pycache__" / f"{path.stem}.{tag}.pyc")


def hash_pyc(source: bytes, arcname: str) -> bytes:
    """Checked hash-based ``.pyc`` of ``source`` (raises SyntaxError as the import would)."""
    # the file name recorded in the code objects; the import replaces it by the real path
    code = compile(source, arcname, "exec", dont_inherit=True, optimize=0)
    from importlib._bootstrap_external import _code_to_hash_pyc   # what py_compile uses
    return bytes(_code_to_hash_pyc(code, importlib.util.source_hash(source), checked=True))


def bytecode_entries(fmu: zipfile.ZipFile) -> list[tuple[zipfile.ZipInfo, bytes]]:
    """``(member, data)`` of the ``.pyc`` of every ``resources/**.py`` in ``fmu`` that has none
    yet; each member keeps its source's date and mode, compressed."""
    names = set(fmu.namelist())
    out = []
    for item in fmu.infolist():
        target = cache_name(item.filename)
        if target is None or target in names:
            continue
        info = zipfile.ZipInfo(target, date_time=item.date_time)
        info.compress_type = zipfile.ZIP_DEFLATED   # half the size; inflating: ~3 ms per FMU
        info.external_attr = item.external_attr
        out.append((info, hash_pyc(fmu.read(item), item.filename)))
    return out
