"""Where the controller reads its shipped data files (shape tables, augmented designs) from.

By default the ``data/`` folder beside this package. An FMU instance must read its *own* copy:
pythonfmu FMUs share the host's ``sys.modules``, so this package may have been imported from the
extraction folder of an earlier (possibly freed and deleted) instance, and a path computed from
``__file__`` would point there. The adapter therefore wraps each construction of the core in
:func:`using_data_dir` with the folder derived from that instance's ``fmuResourceLocation``;
:func:`data_dir` answers that folder for the duration of the call (a :mod:`contextvars`
variable: per thread and per call, never a module-level cache of a path).
"""
from __future__ import annotations

from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import Iterator

__all__ = ["data_dir", "using_data_dir"]

_FOLDER: ContextVar[Path | None] = ContextVar("scv_qmm_data_dir", default=None)


def data_dir(default: Path) -> Path:
    """The folder set by the innermost :func:`using_data_dir`, else ``default``."""
    folder = _FOLDER.get()
    return default if folder is None else folder


@contextmanager
def using_data_dir(folder: str | Path) -> Iterator[Path]:
    """Read the data files from ``folder`` while the block runs (e.g. an FMU's resources)."""
    token = _FOLDER.set(Path(folder))
    try:
        yield Path(folder)
    finally:
        _FOLDER.reset(token)
