"""Levels, checks and their results: the vocabulary shared by the pytest suite and the report CLI.

A check is tagged with one level:

- ``required``: FMI 2.0 says must / shall; the check cites the section of the standard. A
  failure means the FMU is not conformant and fails every run.
- ``recommended``: FMI 2.0 says should, or it is robustness an importer can rely on (illegal
  calls refused, NaN inputs refused, units declared). Reported; fails only at that level.
- ``house``: this project's own rules for its FMUs (a unit on every Real, fmi2OK means finite
  outputs, state bytes checked). Reported; fails only at ``--level house`` (``--strict``).

Levels are cumulative: running at ``recommended`` fails on required and recommended findings.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Callable


class Level(enum.IntEnum):
    """How binding a check is; a run at level L fails on every finding of level <= L."""

    required = 1
    recommended = 2
    house = 3

    @classmethod
    def parse(cls, text: str) -> "Level":
        try:
            return cls[text]
        except KeyError:
            raise ValueError(f"unknown level {text!r}: use one of {', '.join(cls.__members__)}") from None


PASS, FAIL, SKIP = "pass", "fail", "skip"


@dataclass(frozen=True)
class Result:
    """What one check found on one FMU."""

    outcome: str
    """``pass``, ``fail`` or ``skip``."""
    reason: str = ""
    """Why it failed or was skipped (names the variable, attribute and line), or what passed."""


def passed(reason: str = "") -> Result:
    return Result(PASS, reason)


def failed(reason: str) -> Result:
    return Result(FAIL, reason)


def skipped(reason: str) -> Result:
    return Result(SKIP, reason)


def from_problems(problems: list, ok: str = "") -> Result:
    """Fail with the problems joined (at most 8 shown), pass when there are none."""
    if not problems:
        return passed(ok)
    shown = "; ".join(problems[:8])
    more = f" (and {len(problems) - 8} more)" if len(problems) > 8 else ""
    return failed(shown + more)


@dataclass(frozen=True)
class Check:
    """One conformance rule: what it checks, how binding it is, and where the rule is written."""

    id: str
    """Stable identifier, also the pytest parameter id (``md.dependencies``)."""
    level: Level
    section: str
    """FMI 2.0 section (``2.2.8 ModelStructure``) or ``house: ...`` for the project's rules."""
    title: str
    run: Callable = field(compare=False, repr=False)
    """``run(fmu) -> Result``; ``fmu`` is a :class:`model.FmuFile`."""
    group: str = "md"
    """``md`` (modelDescription only, no binary loaded), ``sequence`` or ``state`` (runtime)."""


@dataclass(frozen=True)
class Finding:
    """A check's result on one FMU, as the report and the pytest summary show it."""

    fmu: str
    check: str
    level: str
    outcome: str
    reason: str
    section: str

    def fails_at(self, level: Level) -> bool:
        """Whether this finding fails a run at ``level``."""
        return self.outcome == FAIL and Level[self.level] <= level


def run_check(check: Check, fmu) -> Result:
    """Run one check; a check that raises is reported as failed with the exception, not lost."""
    try:
        result = check.run(fmu)
    except Exception as exc:  # the suite must report, not crash, on a broken FMU
        return failed(f"the check raised {type(exc).__name__}: {exc}")
    if not isinstance(result, Result):
        raise TypeError(f"check {check.id} returned {result!r}, not a Result")
    return result


def describe(check: Check, result: Result) -> str:
    """One line for a test report: level, check, section, reason."""
    return f"[{check.level.name}] {check.id} ({check.section}): {result.reason}"
