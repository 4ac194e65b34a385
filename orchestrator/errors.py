"""Exception hierarchy of the orchestrator.

Every error the user can cause (a bad scenario, a missing FMU, an occupied output folder) or an
FMU can cause (an error status mid-run) is one of these classes; the CLI turns each into one
readable message and a non-zero exit status, never a traceback.

    OrchestratorError
    +-- ProblemsError(ValueError)        an input file is wrong (all problems, with YAML paths)
    |   +-- ScenarioError                the scenario file or its FMUs do not fit
    +-- OutputExistsError(FileExistsError)   the results folder would be overwritten
    +-- OutputError                      the results folder cannot or must not be used
    +-- FmuLoadError                     an FMU cannot be unpacked or instantiated
    +-- SimulationError(RuntimeError)    an FMU failed during the run
        +-- FmuCallError                 one FMI call returned Error/Fatal (or Discard)
"""

from __future__ import annotations

from dataclasses import dataclass


class OrchestratorError(Exception):
    """Base class of every error the orchestrator reports to the user."""


def shown(value: object, limit: int = 60) -> str:
    """``repr(value)`` for a message, cut to ``limit`` characters; an integer with too many
    digits to print (Python refuses over 4300) is described by its number of digits."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


@dataclass(frozen=True)
class Problem:
    """One problem found in a scenario.

    Attributes
    ----------
    path : str
        Where in the YAML file, e.g. ``system.connections[2].to``; empty for the whole file.
    message : str
        What is wrong and, where possible, how to fix it.
    """

    path: str
    message: str

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


class ProblemsError(OrchestratorError, ValueError):
    """An input file is invalid; carries every problem found, not only the first.

    Parameters
    ----------
    source : str
        The file (or a label for in-memory data).
    problems : list of Problem
        All problems, in file order where possible.
    """

    kind = "input"
    """What the file is, for the message head (``"<kind> <source> has N problems:"``)."""

    def __init__(self, source: str, problems: list[Problem]) -> None:
        self.source = source
        self.problems = list(problems)
        n = len(self.problems)
        head = f"{self.kind} {source} has {n} problem{'s' if n != 1 else ''}:"
        super().__init__("\n".join([head, *(f"  - {p}" for p in self.problems)]))


class ScenarioError(ProblemsError):
    """A scenario is invalid (the file, or its fit to the FMUs); carries every problem found."""

    kind = "scenario"


class OutputExistsError(OrchestratorError, FileExistsError):
    """The output folder already holds results and ``--force`` was not given."""


class OutputError(OrchestratorError):
    """The output folder cannot or must not be used (``/``, the home folder, a dangling
    symbolic link, a path below a file, ...)."""


class FmuLoadError(OrchestratorError):
    """An FMU could not be unpacked, loaded or instantiated."""


class SimulationError(OrchestratorError, RuntimeError):
    """An FMU stopped the run (Discard, Error or Fatal status).

    Parameters
    ----------
    message : str
        Readable description.
    instance : str or None
        The instance that failed.
    time : float or None
        Communication point [s] at which the failing call was made.
    """

    def __init__(self, message: str, instance: str | None = None,
                 time: float | None = None) -> None:
        super().__init__(message)
        self.instance = instance
        self.time = time


STATUS_NAMES = ("ok", "warning", "discard", "error", "fatal", "pending")


def status_name(status: int) -> str:
    """Return the FMI 2.0 name of a status code (``'discard'`` for 2, ...)."""
    return STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else f"illegal({status})"


class FmuCallError(SimulationError):
    """An FMI function of one instance returned a status worse than Warning.

    Parameters
    ----------
    instance : str
        Instance name.
    function : str
        FMI function, e.g. ``fmi2DoStep``.
    status : int
        FMI status code (2 discard, 3 error, 4 fatal).
    time : float or None
        Communication point [s] of the call, when known.
    detail : str
        Extra text (the last log message of the FMU, for instance).
    """

    def __init__(self, instance: str, function: str, status: int,
                 time: float | None = None, detail: str = "") -> None:
        self.function = function
        self.status = status
        where = f" at t = {time:.6g} s" if time is not None else ""
        msg = f"{instance}: {function} returned {status_name(status)}{where}"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg, instance=instance, time=time)
