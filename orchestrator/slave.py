"""The small slave protocol the master drives.

The master only needs these calls, so an fmpy-backed FMU (:class:`orchestrator.fmu.FmpySlave`)
and a plain-Python mock in the unit tests are interchangeable. Conventions:

- every call that fails with FMI status Error or Fatal raises
  :class:`~orchestrator.errors.FmuCallError` (a Warning is not a failure);
- :meth:`Slave.do_step` *returns* :attr:`StepStatus.DISCARD` for fmi2Discard (the step was not
  done; the master stops cleanly) and raises for Error/Fatal;
- values are moved per FMI base type, ``type`` being one of ``"Real"``, ``"Integer"``,
  ``"Boolean"``, ``"String"``.
"""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from .plan import Value, VarType

if TYPE_CHECKING:
    import numpy as np


class StepStatus(enum.Enum):
    """Outcome of one doStep that did not raise."""

    OK = "ok"
    DISCARD = "discard"


class SlaveState(enum.Enum):
    """Life cycle of a slave as the master tracks it (FMI 2.0 Co-Simulation states)."""

    INSTANTIATED = "instantiated"
    INITIALISING = "initialisation mode"
    RUNNING = "stepping"
    DISCARDED = "stepping after a discard"
    FAILED = "error"
    TERMINATED = "terminated"
    FREED = "freed"


class Slave(ABC):
    """One co-simulation slave (an instantiated FMU).

    Attributes
    ----------
    name : str
        Instance name (as in the scenario).
    state : SlaveState
        Kept up to date by the implementation.
    """

    name: str
    state: SlaveState = SlaveState.INSTANTIATED

    @abstractmethod
    def setup_experiment(self, start_time: float, stop_time: float | None) -> None:
        """fmi2SetupExperiment (no tolerance)."""

    @abstractmethod
    def enter_initialization_mode(self) -> None:
        """fmi2EnterInitializationMode."""

    @abstractmethod
    def exit_initialization_mode(self) -> None:
        """fmi2ExitInitializationMode."""

    @abstractmethod
    def get(self, var_type: VarType, vrs: Sequence[int]) -> list[Value]:
        """fmi2Get<type> for the value references ``vrs``."""

    @abstractmethod
    def set(self, var_type: VarType, vrs: Sequence[int], values: Sequence[Value]) -> None:
        """fmi2Set<type>."""

    def reader(self, var_type: VarType, vrs: Sequence[int], out: np.ndarray
               ) -> Callable[[], None]:
        """A call, built once, that reads ``vrs`` into the preallocated array ``out``.

        The master's loop uses these (one get per instance and type). ``out`` is float64 for
        Real, C int for Integer and Boolean. This default goes through :meth:`get`; an
        implementation may call the FMU straight into ``out`` (:class:`FmpySlave` does).
        """
        vrs = list(vrs)

        def read() -> None:
            out[:] = self.get(var_type, vrs)
        return read

    def writer(self, var_type: VarType, vrs: Sequence[int], values: np.ndarray
               ) -> Callable[[], None]:
        """A call, built once, that sets ``vrs`` to the current content of ``values``."""
        vrs = list(vrs)
        convert = {"Real": float, "Integer": int, "Boolean": bool}[var_type]

        def write() -> None:
            self.set(var_type, vrs, [convert(v) for v in values.tolist()])
        return write

    @abstractmethod
    def do_step(self, time: float, step: float) -> StepStatus:
        """fmi2DoStep over [time, time + step) with noSetFMUStatePriorToCurrentPoint true."""

    @abstractmethod
    def terminate(self) -> None:
        """fmi2Terminate."""

    @abstractmethod
    def free(self) -> None:
        """fmi2FreeInstance (and release of the shared library)."""

    def last_message(self) -> str:
        """The slave's last warning-or-worse log message, to explain a failure ('' if none)."""
        return ""
