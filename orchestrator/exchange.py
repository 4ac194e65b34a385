"""The data movement of the master loop, planned once before the first step.

Every value the loop moves lives in one float64 array, the **bank**: every variable read at a
communication point t_k (what the observers asked for, the stop conditions' signals, the
sources of the connections), one slice per (instance, FMI type), filled by **one** get call per
instance and type.

The inputs of an instance (per FMI type) are then one ``np.take`` from the bank into a
preallocated buffer and **one** set call. Which value a transfer reads is decided here, once:
the point value when the source has not been touched (no set, no doStep) since t_k was read;
when it already stepped in this step (Gauss-Seidel, source earlier in the order), its slice is
read again (*fresh*) after its doStep, all of it, and the transfer reads that. Jacobi reads
every input from the point.

A fresh slice holds the source's values at t_k+1 already: nothing is called on that instance
between its doStep and the next point (its inputs are set only before its own doStep), so the
next point does not read that slice again (:attr:`Schedule.next_reads`) unless a timed event
set a value first (the master then reads the whole point). So per step and instance there is
one get and one set per FMI type and direction, and nothing is built per step but the values
themselves.

String connections (no number to bank) keep the plain :meth:`Slave.get` / :meth:`Slave.set`
path with the same timing.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .plan import MasterConfig, VarRef, VarType
from .slave import Slave

Action = Callable[[], None]
#: numpy dtype of the buffers of each numeric FMI 2.0 type (fmi2Integer, fmi2Boolean are C int).
DTYPES = {"Real": np.float64, "Integer": np.intc, "Boolean": np.intc}


class Sampler:
    """The values of a fixed list of variables at the current communication point.

    Returned by :meth:`orchestrator.master.Master.sampler` during ``on_start``; usable from the
    first ``on_sample`` on (the master reads the point before it calls the observers).
    """

    def __init__(self, refs: Sequence[VarRef]) -> None:
        self.refs = tuple(refs)
        self._take = np.zeros(0).take
        self._cols = np.zeros(len(self.refs), dtype=np.intp)

    def bind(self, bank: np.ndarray, cols: np.ndarray) -> None:
        """Point the sampler at the bank columns of its variables (done by the master)."""
        self._take, self._cols = bank.take, cols

    def read(self, out: np.ndarray) -> None:
        """Fill ``out`` (shape (n_refs,), float) with the current values (no FMI call)."""
        self._take(self._cols, out=out)


def _bank_reader(slave: Slave, var_type: VarType, vrs: list[int],
                 dest: np.ndarray) -> Action:
    """One get call filling ``dest`` (a float64 bank slice), converting Integer/Boolean."""
    if var_type == "Real":
        return slave.reader(var_type, vrs, dest)
    scratch = np.zeros(len(vrs), dtype=DTYPES[var_type])
    read = slave.reader(var_type, vrs, scratch)

    copyto = np.copyto

    def read_converted() -> None:
        read()
        copyto(dest, scratch)
    return read_converted


def _bank_writer(slave: Slave, var_type: VarType, vrs: list[int], bank: np.ndarray,
                 cols: np.ndarray) -> Action:
    """One set call of the bank columns ``cols`` into the inputs ``vrs``."""
    values = np.zeros(len(vrs), dtype=DTYPES[var_type])
    write, take = slave.writer(var_type, vrs, values), bank.take
    if var_type == "Real":
        def transfer() -> None:
            take(cols, out=values)
            write()
        return transfer
    staged, copyto = np.zeros(len(vrs)), np.copyto

    def transfer_converted() -> None:
        take(cols, out=staged)
        copyto(values, staged, casting="unsafe")
        write()
    return transfer_converted


def _string_transfer(slaves: Mapping[str, Slave], target: str,
                     pairs: list[tuple[VarRef, VarRef]]) -> tuple[Action, Action]:
    """(read, write) of String connections into ``target`` through Slave.get/set."""
    held: list[str] = [""] * len(pairs)

    def read() -> None:
        for i, (src, _dst) in enumerate(pairs):
            held[i] = slaves[src.instance].get("String", [src.vr])[0]

    def write() -> None:
        slaves[target].set("String", [d.vr for _s, d in pairs], list(held))
    return read, write


@dataclass(frozen=True)
class StepEntry:
    """What the loop does for one stepping instance: ``prepare`` (its inputs), then its step."""

    name: str
    prepare: tuple[Action, ...]
    slave: Slave
    step_size: float


@dataclass(frozen=True)
class Schedule:
    """The actions of one base step for one set of stepping instances."""

    pre: tuple[Action, ...]
    """Jacobi: every input set from the point before any doStep (empty for Gauss-Seidel)."""
    steps: tuple[StepEntry, ...]
    next_reads: tuple[Action, ...]
    """The reads of the next point after this step (without an event in between): the point
    reads but those of the slices this step read fresh (:mod:`orchestrator.exchange`)."""


class Exchange:
    """The bank, the point reads and the transfer schedules of one master.

    Parameters
    ----------
    slaves : mapping of str to Slave
    config : MasterConfig
    watched : sequence of VarRef
        Variables read at every point besides the connection sources (observers' and stop
        conditions' signals; no String).
    """

    def __init__(self, slaves: Mapping[str, Slave], config: MasterConfig,
                 watched: Sequence[VarRef]) -> None:
        self.slaves, self.config = slaves, config
        numeric = [lk for lk in config.links if lk.source.type != "String"]
        self._strings = [lk for lk in config.links if lk.source.type == "String"]
        point_refs = list(dict.fromkeys([*watched, *(lk.source for lk in numeric)]))
        self.index: dict[VarRef, int] = {}
        layout = self._group(point_refs)
        self.bank = np.zeros(sum(len(refs) for refs in layout.values()))
        self.point_reads = tuple(self._readers(layout, self.index, 0))
        """One get per (instance, type) of the point variables, into the bank: the whole point
        (after an event), else the :attr:`Schedule.next_reads` of the step before."""
        self._slice_reads = dict(zip(layout, self.point_reads))   # (instance, type) -> read
        self._numeric = numeric
        self._cache: dict[tuple[str, ...], Schedule] = {}

    @staticmethod
    def _group(refs: list[VarRef]) -> dict[tuple[str, VarType], list[VarRef]]:
        groups: dict[tuple[str, VarType], list[VarRef]] = {}
        for ref in refs:
            groups.setdefault((ref.instance, ref.type), []).append(ref)
        return groups

    def _readers(self, groups: dict[tuple[str, VarType], list[VarRef]],
                 index: dict[VarRef, int], start: int) -> list[Action]:
        readers = []
        for (inst, vtype), refs in groups.items():
            stop = start + len(refs)
            index.update((ref, start + i) for i, ref in enumerate(refs))
            readers.append(_bank_reader(self.slaves[inst], vtype, [r.vr for r in refs],
                                        self.bank[start:stop]))
            start = stop
        return readers

    def columns(self, refs: Sequence[VarRef]) -> np.ndarray:
        """Bank columns of point variables (for a :class:`Sampler`)."""
        return np.array([self.index[r] for r in refs], dtype=np.intp)

    def schedule(self, stepping: tuple[str, ...]) -> Schedule:
        """The actions of a base step in which the instances ``stepping`` step (in order)."""
        found = self._cache.get(stepping)
        if found is None:
            found = self._cache[stepping] = self._build(stepping)
        return found

    def _build(self, stepping: tuple[str, ...]) -> Schedule:
        cfg, jacobi = self.config, self.config.scheme == "jacobi"
        pre: list[Action] = []
        entries = []
        done: set[str] = set()
        refreshed: set[tuple[str, VarType]] = set()
        string_reads: list[Action] = []   # Jacobi: read before any input is written
        for name in stepping:
            prepare: list[Action] = []
            by_type: dict[VarType, list[tuple[VarRef, VarRef]]] = {}
            for lk in self._numeric:
                if lk.target.instance == name:
                    by_type.setdefault(lk.target.type, []).append((lk.source, lk.target))
            for vtype, pairs in by_type.items():
                cols = []
                for src, _dst in pairs:
                    if not jacobi and src.instance in done:   # it stepped before: fresh slice
                        key = (src.instance, src.type)
                        if key not in refreshed:
                            refreshed.add(key)
                            prepare.append(self._slice_reads[key])
                    cols.append(self.index[src])
                prepare.append(_bank_writer(self.slaves[name], vtype, [d.vr for _s, d in pairs],
                                            self.bank, np.array(cols, dtype=np.intp)))
            strings = [(lk.source, lk.target) for lk in self._strings
                       if lk.target.instance == name]
            if strings:
                read, write = _string_transfer(self.slaves, name, strings)
                (string_reads if jacobi else prepare).append(read)
                prepare.append(write)
            if jacobi:
                pre.extend(prepare)
                prepare = []
            entries.append(StepEntry(name, tuple(prepare), self.slaves[name],
                                     cfg.multiple(name) * cfg.step_size))
            done.add(name)
        fresh = {self._slice_reads[key] for key in refreshed}
        return Schedule(tuple(string_reads + pre), tuple(entries),
                        tuple(r for r in self.point_reads if r not in fresh))
