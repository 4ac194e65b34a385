"""Recording as an observer of the loop, and the result CSV (FMI cross-check style).

The recorder samples every ``decimation``-th communication point plus the last one, and keeps
what it has when the run stops early (nothing is sampled after a failure: the instances that had
already stepped would show values of a later time). Integer and Boolean columns are stored as
floats and written as integers.

Memory does not grow with the run: rows go into one preallocated float64 chunk of
:data:`CHUNK_ROWS` rows (time, then the signals; written per point by index from the master's
point, no Python object per row), and a full chunk is appended as raw float64 to a *spool*, an
unnamed temporary file (``tempfile.TemporaryFile``, in the output folder for a run: nothing is
left behind by any kind of exit). :meth:`Recorder.table` maps the spool read-only
(``numpy.memmap``), so a 10 h run at 8 ms (4.5 million rows) is written and summarised with the
resident memory of a short one. A run of at most one chunk never touches the disk.

CSV format: first column ``time``, then ``instance.variable`` columns, names double-quoted,
numbers unquoted with 17 significant digits (exact round trip), ``,`` separated, ``\\n`` lines.
"""

from __future__ import annotations

import csv
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .master import Observer
from .plan import VarRef

if TYPE_CHECKING:
    from .master import Master, Sampler  # noqa: F401

#: Rows per chunk of a recorder (a full chunk is appended to the spool file).
CHUNK_ROWS = 4096


@dataclass(frozen=True)
class Table:
    """Recorded signals.

    Attributes
    ----------
    names : tuple of str
        Column names after ``time`` (``instance.variable``).
    time : numpy.ndarray
        Shape (n,), [s].
    values : numpy.ndarray
        Shape (n, len(names)).
    integer : tuple of bool
        Per column, whether the values are integers (Integer/Boolean variables).
    """

    names: tuple[str, ...]
    time: np.ndarray
    values: np.ndarray
    integer: tuple[bool, ...] = ()

    def column(self, name: str) -> np.ndarray:
        """Values of one column, shape (n,); KeyError with the known names if absent."""
        try:
            return self.values[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"no column {name!r}; columns: {', '.join(self.names)}") from None

    def get(self, name: str) -> np.ndarray | None:
        """Like :meth:`column` but None when absent."""
        return self.values[:, self.names.index(name)] if name in self.names else None


class Recorder(Observer):
    """Samples a fixed list of signals at every ``decimation``-th point and the last one.

    Parameters
    ----------
    refs : sequence of VarRef
        Signals, in column order.
    n_steps : int
        Planned number of base steps (which points are the last, and the chunk of a short run).
    decimation : int
        Keep the points k with k % decimation == 0, plus the final point.
    spool_dir : path or None
        Folder of the spool file (None: the system's temporary folder).
    chunk_rows : int
        Rows held in memory before they are appended to the spool.
    """

    def __init__(self, refs: tuple[VarRef, ...] | list[VarRef], n_steps: int,
                 decimation: int = 1, spool_dir: str | Path | None = None,
                 chunk_rows: int = CHUNK_ROWS) -> None:
        if decimation < 1:
            raise ValueError("decimation must be >= 1")
        self.refs = tuple(refs)
        self.n_steps = n_steps
        self.decimation = decimation
        self.spool_dir = spool_dir
        rows = min(max(chunk_rows, 1), n_steps // decimation + 2)
        self._chunk = np.empty((rows, 1 + len(self.refs)))    # column 0: time
        self._rows = [self._chunk[i, 1:] for i in range(rows)]  # views, built once
        self._fill = 0            # rows in the chunk
        self._spooled = 0         # rows in the spool file
        self._spool: Any = None
        self._last_k = -1
        self._sampler: Sampler | None = None

    def on_start(self, master: Master) -> None:
        self._sampler = master.sampler(self.refs)

    def on_sample(self, k: int, time: float) -> None:
        """Write the point into the next row of the chunk (no FMI call: the master read it)."""
        if k % self.decimation == 0 or k == self.n_steps:
            if self._sampler is None:
                raise RuntimeError("Recorder used before on_start")
            i = self._fill
            self._sampler.read(self._rows[i])
            self._chunk[i, 0] = time
            self._fill = i + 1
            self._last_k = k
            if i + 1 == len(self._rows) and k < self.n_steps:
                self._flush()

    def _flush(self) -> None:
        """Append the chunk's rows to the spool file (created at the first full chunk)."""
        if self._fill == 0:
            return
        if self._spool is None:
            self._spool = tempfile.TemporaryFile(prefix=".orchestrator-rows-",
                                                 dir=self.spool_dir)
        self._spool.write(memoryview(self._chunk[:self._fill]).cast("B"))
        self._spooled += self._fill
        self._fill = 0

    @property
    def rows(self) -> int:
        """Rows recorded so far."""
        return self._spooled + self._fill

    def table(self) -> Table:
        """The rows recorded so far: a copy for a run that fits one chunk, else read-only
        arrays over the spool file (recording may go on afterwards)."""
        integer = tuple(r.type in ("Integer", "Boolean") for r in self.refs)
        names = tuple(r.key for r in self.refs)
        if self._spool is None:
            data = self._chunk[:self._fill].copy()
        else:
            self._flush()
            self._spool.flush()
            data = np.memmap(self._spool, dtype=np.float64, mode="r",
                             shape=(self._spooled, 1 + len(self.refs)))
        return Table(names, data[:, 0], data[:, 1:], integer)


#: Rows formatted per block by :func:`write_csv` (bounds the text held in memory).
CSV_BLOCK_ROWS = 20_000


def _float_text(values: np.ndarray) -> list[str]:
    """``repr`` of each value of a float64 column, each distinct bit pattern formatted once.

    ``repr`` was the cost of writing ``result.csv`` (20 of its 25 ms for the paper scenario,
    issue 15, start-up), and a recorded column mostly repeats a few values: a parameter, a
    flag, a settled signal (13 of that scenario's 26 columns hold one value, most others
    about 160 distinct of 1251). Keyed by the bits, not the value, so ``-0.0`` and ``0.0``
    keep their own text; the text is the same as ``repr`` of every cell (a column of another
    dtype, in a table not made by a recorder, is formatted cell by cell as it comes).
    """
    if values.dtype != np.float64:
        return list(map(repr, values.tolist()))
    bits = np.ascontiguousarray(values).view(np.uint64)
    distinct, index = np.unique(bits, return_inverse=True)
    if 2 * len(distinct) > len(bits):       # mostly distinct (time, states): format each
        return list(map(repr, values.tolist()))
    text = list(map(repr, distinct.view(np.float64).tolist()))
    return list(map(text.__getitem__, index.tolist()))


def _column_text(values: np.ndarray, integer: bool) -> list[str]:
    """Cells of one column: ``repr`` of the float (shortest exact round trip; ``nan``,
    ``inf``, ``-inf``), integer columns as integers where finite."""
    if not integer:
        return _float_text(values)
    finite = np.isfinite(values)
    if finite.all():
        return list(map(str, np.rint(values).astype(np.int64).tolist()))
    return [str(int(round(v))) if ok else repr(v)
            for v, ok in zip(values.tolist(), finite.tolist())]


def write_csv(table: Table, path: str | Path) -> None:
    """Write a :class:`Table` as a cross-check style CSV (see the module docstring).

    Formatted column by column in blocks of :data:`CSV_BLOCK_ROWS` rows (``map(repr, ...)``
    over each column instead of one Python call per cell, each distinct value of a column
    formatted once: :func:`_float_text`).
    """
    integer = table.integer or (False,) * len(table.names)
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(f'"{n}"' for n in ("time", *table.names)) + "\n")
        for start in range(0, len(table.time), CSV_BLOCK_ROWS):
            stop = start + CSV_BLOCK_ROWS
            columns = [_float_text(table.time[start:stop])]
            columns += [_column_text(table.values[start:stop, j], integer[j])
                        for j in range(len(table.names))]
            fh.write("\n".join(map(",".join, zip(*columns))) + "\n")


def read_csv(path: str | Path) -> Table:
    """Read a CSV written by :func:`write_csv` (or any cross-check style CSV).

    Raises
    ------
    ValueError
        When the first column is not ``time`` or a row has the wrong length or a non-number.
    """
    with open(path, encoding="utf-8", newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows or not rows[0] or rows[0][0].strip() != "time":
        raise ValueError(f"{path}: the first column must be 'time'")
    header = [h.strip() for h in rows[0]]
    data = np.empty((len(rows) - 1, len(header)))
    integer = [True] * (len(header) - 1)
    for i, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise ValueError(f"{path}: row {i + 2} has {len(row)} cells, expected {len(header)}")
        try:
            data[i] = [float(c) for c in row]
        except ValueError:
            raise ValueError(f"{path}: row {i + 2} holds a non-number") from None
        for j, cell in enumerate(row[1:]):
            if integer[j] and not cell.strip().lstrip("-").isdigit():
                integer[j] = False
    if len(rows) == 1:
        integer = [False] * (len(header) - 1)
    return Table(tuple(header[1:]), data[:, 0].copy(), data[:, 1:].copy(), tuple(integer))
