"""The co-simulation master: fixed-step Gauss-Seidel or Jacobi over FMI 2.0 slaves.

Semantics (pinned by ``tests/unit/orchestrator/test_orch_master.py``):

- time is an integer step count, t_k = t0 + k h, never accumulated;
- initialisation: fmi2SetupExperiment(t0, t_stop) for all, ``pre_init`` values (initial="approx"),
  fmi2EnterInitializationMode for all, ``init`` values (parameters, input starts),
  fmi2ExitInitializationMode for all, then every connection is propagated once so each input
  holds its source's initial output;
- step k (t_k = t0 + k h): (1) the timed events with step k are applied, (2) the point k is read
  (one get per instance and FMI type, :mod:`orchestrator.exchange`; a slice read fresh after
  its instance's doStep in step k-1 is not read again unless an event came between) and the
  observers sample it,
  (3) inputs are transferred (one set per instance and type) and the instances step over
  [t_k, t_k + m h) (m = the instance's multiple; an instance steps when k % m == 0). After the last step the point
  k = n_steps is sampled. Gauss-Seidel: instance by instance in ``order``, each reading its
  inputs right before its own doStep, so with the order controller then plant the command
  computed from y(t_k) acts on the plant over [t_k, t_k + h). Jacobi: all inputs are read from
  the outputs as they are at t_k, then every instance steps; a plant after a controller thus
  gets the command of the previous step (one-step delay);
- so a sampled row at t_k holds the outputs at t_k and the values set by the events of t_k (an
  event at t_e shows in the row t_e); a *connected* input still holds the value of its last
  transfer (the previous step's), so record its source output instead;
- Discard (doStep) or an Error/Fatal status anywhere stops the loop cleanly: the rows sampled so
  far (up to t_k of the failing step) are kept, the outcome says which instance, which call and
  at which time; fmi2Terminate is then called on every slave that is still healthy. SIGINT and
  SIGTERM stop the same way, between two steps (:mod:`orchestrator.signals` holds them off
  during FMI calls).
"""

from __future__ import annotations

import logging
import time as _time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from . import signals
from .errors import FmuCallError, status_name
from .exchange import Exchange, Sampler
from .plan import Assignment, MasterConfig, Value, VarRef
from .slave import Slave, SlaveState, StepStatus

log = logging.getLogger("orchestrator.master")


@dataclass(frozen=True)
class StopInfo:
    """Why a run ended early.

    Attributes
    ----------
    time : float
        Communication point [s] of the failing call (t_k of the step that was not completed).
    instance : str or None
        Instance that failed (None when interrupted).
    status : str
        ``discard``, ``error``, ``fatal``, ``interrupted`` or ``condition`` (a scenario stop
        condition was met: a requested end, not a failure).
    function : str
        FMI function (``fmi2DoStep``...) or empty.
    phase : str
        ``initialisation`` or ``step``.
    message : str
        Readable description.
    """

    time: float
    instance: str | None
    status: str
    function: str
    phase: str
    message: str
    signum: int | None = None
    """The signal that interrupted the run (SIGINT, SIGTERM), when ``status`` is interrupted."""


def interrupted(time: float, phase: str, signum: int | None) -> StopInfo:
    """The stop of a run interrupted by ``signum`` (None: a KeyboardInterrupt of unknown
    origin, counted as SIGINT)."""
    how = "interrupted by the user (SIGINT)" if signum in (None, signals.signal.SIGINT) else \
        f"interrupted by {signals.name(signum)}"
    return StopInfo(time, None, "interrupted", "", phase, how, signum)


@dataclass(frozen=True)
class RunOutcome:
    """Result of :meth:`Master.run`.

    Attributes
    ----------
    completed : bool
        True when every planned step was done.
    steps_done : int
        Completed base steps; the last sampled point is t0 + steps_done h.
    final_time : float
        t0 + steps_done h [s].
    stop : StopInfo or None
        Set when the run ended early.
    wall_time : float
        Wall time of the stepping loop [s] (initialisation excluded).
    init_wall_time : float
        Wall time of instantiation-to-first-sample [s].
    """

    completed: bool
    steps_done: int
    final_time: float
    stop: StopInfo | None
    wall_time: float
    init_wall_time: float


class Observer:
    """Watches the loop without taking part in it (recorder, progress bar, pacing)."""

    def on_start(self, master: Master) -> None:
        """Called once after initialisation (before the events of t0 and the first sample)."""

    def on_sample(self, k: int, time: float) -> None:
        """Called at each point k = 0..n_steps, time t_k = t0 + k h [s], after its events."""

    def on_finish(self, outcome: RunOutcome) -> None:
        """Called once at the end, also after a failure."""


class Master:
    """Fixed-step co-simulation master.

    Parameters
    ----------
    slaves : mapping of str to Slave
        Instance name -> instantiated slave (not yet set up).
    config : MasterConfig
        Time grid, order, scheme, connections, values, events.
    observers : iterable of Observer
        Called at each sampled point, in the given order.
    """

    def __init__(self, slaves: Mapping[str, Slave], config: MasterConfig,
                 observers: Iterable[Observer] = ()) -> None:
        missing = [n for n in config.order if n not in slaves]
        if missing or set(slaves) != set(config.order):
            raise ValueError(f"order {config.order} does not match the slaves {sorted(slaves)}")
        self.slaves = dict(slaves)
        self.config = config
        self.observers = list(observers)
        self._k = 0                      # index of the current communication point
        self._now = config.start_time    # its time t_k (for error reports)
        self._samplers: list[Sampler] = []
        self.exchange: Exchange | None = None

    def sampler(self, refs: Sequence[VarRef]) -> Sampler:
        """A :class:`Sampler` of these variables, for an observer's ``on_start``: the master
        reads them with the rest of the point (one get per instance and type), before it calls
        the observers' ``on_sample``."""
        if self.exchange is not None:
            raise RuntimeError("Master.sampler is for on_start, before the first point")
        sampler = Sampler(refs)
        self._samplers.append(sampler)
        return sampler

    def _propagate(self) -> None:
        """Every connection once, all read before any is written (after initialisation)."""
        values: list[tuple[Slave, str, list[int], list[Value]]] = []
        for link in self.config.links:
            src, dst = link.source, link.target
            values.append((self.slaves[dst.instance], dst.type, [dst.vr],
                           self.slaves[src.instance].get(src.type, [src.vr])))
        for name in self.config.order:   # per target and type, in the order of the links
            grouped: dict[str, tuple[list[int], list[Value]]] = {}
            for slave, vtype, vrs, got in values:
                if slave is self.slaves[name]:
                    entry = grouped.setdefault(vtype, ([], []))
                    entry[0].extend(vrs)
                    entry[1].extend(got)
            for vtype, (vrs, got) in grouped.items():
                self.slaves[name].set(vtype, vrs, got)  # type: ignore[arg-type]

    def _assign(self, assignments: Sequence[Assignment]) -> None:
        for a in assignments:
            self.slaves[a.ref.instance].set(a.ref.type, [a.ref.vr], [a.value])

    def _each(self, method: str, state: SlaveState | None = None, *args: float | None) -> None:
        for name in self.config.order:
            slave = self.slaves[name]
            getattr(slave, method)(*args)
            if state is not None:
                slave.state = state

    def _initialise(self) -> None:
        cfg = self.config
        self._each("setup_experiment", None, cfg.start_time, cfg.stop_time)
        self._assign(cfg.pre_init)
        self._each("enter_initialization_mode", SlaveState.INITIALISING)
        self._assign(cfg.init)
        self._each("exit_initialization_mode", SlaveState.RUNNING)
        self._propagate()
        log.debug("initialised %s at t0 = %g s", ", ".join(cfg.order), cfg.start_time)

    def _prepare_loop(self) -> Exchange:
        """The bank, reads and transfer schedules, built once after the observers' on_start."""
        cfg = self.config
        watched = [r for smp in self._samplers for r in smp.refs] + \
                  [c.ref for c in cfg.stop_when]
        ex = self.exchange = Exchange(self.slaves, cfg, watched)
        for smp in self._samplers:
            smp.bind(ex.bank, ex.columns(smp.refs))
        self._stop_cols = ex.columns([c.ref for c in cfg.stop_when]).tolist()
        return ex

    def _check_stop(self, bank: np.ndarray) -> StopInfo | None:
        for cond, col in zip(self.config.stop_when, self._stop_cols):
            value = float(bank[col])
            if cond.violated(value):
                return StopInfo(self._now, cond.ref.instance, "condition", "", "step",
                                cond.describe(value))
        return None

    def _discard(self, name: str, t: float, h: float) -> StopInfo:
        self.slaves[name].state = SlaveState.DISCARDED
        said = self.slaves[name].last_message()
        return StopInfo(t, name, "discard", "fmi2DoStep", "step",
                        f"{name} discarded the step [{t:.6g}, {t + h:.6g}) s"
                        + (f" ({said})" if said else ""))

    def _loop(self, max_steps: int | None = None) -> tuple[int, StopInfo | None]:
        cfg = self.config
        ex = self._prepare_loop()
        events = list(cfg.events)
        next_event = events[0].step if events else -1
        t0, h, order = cfg.start_time, cfg.step_size, cfg.order
        multiples = [cfg.multiple(n) for n in order]
        single = ex.schedule(order) if all(m == 1 for m in multiples) else None
        observers, bank = self.observers, ex.bank
        reads = ex.point_reads               # the next point's get calls (all at t0)
        stopping = bool(cfg.stop_when)
        limit = cfg.n_steps if max_steps is None else min(max_steps, cfg.n_steps)
        for k in range(limit):
            t = t0 + k * h                   # t_k = t0 + k h, never accumulated
            self._k, self._now = k, t
            if k == next_event:
                while events and events[0].step <= k:
                    self._assign(events.pop(0).assignments)
                next_event = events[0].step if events else -1
                reads = ex.point_reads       # a set may change outputs: read the whole point
            for read in reads:
                read()
            for obs in observers:
                obs.on_sample(k, t)
            if stopping:
                stop = self._check_stop(bank)
                if stop is not None:
                    return k, stop
            if signals.pending() is not None:   # a signal is delivered here, between steps
                return k, interrupted(t, "step", signals.consume())  # t_k sampled, not stepped
            schedule = single or ex.schedule(tuple(n for n, m in zip(order, multiples)
                                                   if k % m == 0))
            for action in schedule.pre:
                action()
            for entry in schedule.steps:
                for action in entry.prepare:
                    action()
                if entry.slave.do_step(t, entry.step_size) is StepStatus.DISCARD:
                    return k, self._discard(entry.name, t, entry.step_size)
            reads = schedule.next_reads
        if limit < cfg.n_steps:
            self._k, self._now = limit, cfg.time_at(limit)
            return limit, None
        self._k, self._now = cfg.n_steps, cfg.time_at(cfg.n_steps)
        for read in reads:
            read()
        for obs in observers:
            obs.on_sample(cfg.n_steps, self._now)
        return cfg.n_steps, None

    def run(self, max_steps: int | None = None) -> RunOutcome:
        """Initialise, step to the stop time (or the first failure), terminate.

        Parameters
        ----------
        max_steps : int or None
            Stop after this many base steps (``--check``'s probe does one); the experiment is
            still set up with the scenario's stop time. The outcome is then not completed and
            has no ``stop``; the point after the last step is not sampled.

        Returns
        -------
        RunOutcome
            Never raises for an FMU failure or Ctrl-C; those end in ``outcome.stop``.
        """
        t_wall0 = _time.perf_counter()
        loop_start = t_wall0
        done, stop, phase = 0, None, "initialisation"
        try:
            signum = signals.consume()
            if signum is not None:           # came while the FMUs were instantiated
                raise signals.Interrupted(signum)
            self._initialise()
            signum = signals.consume()
            if signum is not None:           # came during initialisation: no first sample
                raise signals.Interrupted(signum)
            for obs in self.observers:
                obs.on_start(self)
            phase = "step"
            loop_start = _time.perf_counter()
            done, stop = self._loop(max_steps)
        except FmuCallError as exc:
            if exc.instance in self.slaves:
                self.slaves[exc.instance].state = SlaveState.FAILED
            stop = StopInfo(self._now, exc.instance, status_name(exc.status), exc.function,
                            phase, str(exc))
            done = self._k
        except KeyboardInterrupt as exc:
            stop = interrupted(self._now, phase, getattr(exc, "signum", None))
            done = self._k
        finally:
            self._terminate()
        t_end = _time.perf_counter()
        outcome = RunOutcome(
            completed=stop is None and done == self.config.n_steps, steps_done=done,
            final_time=self.config.time_at(done), stop=stop,
            wall_time=t_end - loop_start if phase == "step" else 0.0,
            init_wall_time=loop_start - t_wall0 if phase == "step" else t_end - t_wall0)
        if stop is not None:
            log.info("run stopped at t = %.6g s: %s", stop.time, stop.message)
        for obs in self.observers:
            obs.on_finish(outcome)
        return outcome

    def _terminate(self) -> None:
        """fmi2Terminate every slave still in a state that allows it; never raises."""
        for name in self.config.order:
            slave = self.slaves[name]
            if slave.state not in (SlaveState.RUNNING, SlaveState.DISCARDED):
                continue
            try:
                slave.terminate()
                slave.state = SlaveState.TERMINATED
            except FmuCallError as exc:
                slave.state = SlaveState.FAILED
                log.warning("fmi2Terminate of %s failed: %s", name, exc)
