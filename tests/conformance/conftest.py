"""FMI 2.0 Co-Simulation conformance suite, usable on any FMU.

    pytest tests/conformance                      # both project FMUs ($SCV_FMU_DIR or a fresh build), level house
    pytest tests/conformance --fmu A.fmu --fmu B.fmu              # level required
    pytest tests/conformance --fmu A.fmu --level recommended      # or --strict (= --level house)

Every check is tagged required / recommended / house (``levels.py``). A failure at or below the
run's level fails its test; a finding above it is reported as a ``ConformanceFinding`` warning
and counted in the summary line, and the test passes. The project's own FMUs run at ``house``.
The summary line is written by ``tests/conftest.py`` (loaded in pytest-xdist's controller too).

Every check that loads an FMU does so in a fresh interpreter (``support.run_python``) through
``harness.py`` and ``runtime_scenarios.py``; pytest's own process only reads modelDescriptions.
"""
from __future__ import annotations

import json
import warnings
from functools import lru_cache
from pathlib import Path

import pytest

from levels import FAIL, SKIP, Level, describe, run_check
from model import FmuFile

HERE = Path(__file__).resolve().parent
PROJECT_FMUS = ("SupercavPlant", "QMMController")


class ConformanceFinding(UserWarning):
    """A recommended or house finding above the run's level: reported, not failed."""


def pytest_addoption(parser) -> None:
    parser.addoption("--fmu", action="append", default=None, metavar="PATH",
                     help="FMU for tests/conformance (repeatable; default: the project's two FMUs)")
    parser.addoption("--level", default=None, choices=[level.name for level in Level],
                     help="conformance level that fails the run (default: house for the project's "
                          "FMUs, required for --fmu)")


def selected_level(config) -> Level:
    # --strict is pytest's own flag (it also makes markers strict, which addopts already does)
    if config.getoption("strict", default=False):
        return Level.house
    given = config.getoption("level", default=None)
    if given:
        return Level[given]
    return Level.required if config.getoption("fmu", default=None) else Level.house


def pytest_generate_tests(metafunc) -> None:
    if "fmu_path" not in metafunc.fixturenames:
        return
    given = metafunc.config.getoption("fmu", default=None)
    names = [Path(p).stem for p in given] if given else list(PROJECT_FMUS)
    metafunc.parametrize("fmu_path", given or names, ids=names, indirect=True)


@pytest.fixture
def fmu_path(request) -> Path:
    """Path of the FMU under test: given with --fmu, else the project's FMU of that name."""
    if request.config.getoption("fmu", default=None):
        path = Path(request.param).resolve()
        if not path.is_file():
            pytest.fail(f"--fmu {path}: no such file")
        return path
    return request.getfixturevalue("fmu_dir") / f"{request.param}.fmu"


@pytest.fixture(autouse=True)
def _suite_self_tests_only_without_fmu(request):
    """Tests of the suite itself (mutants, CLI) need no FMU: with --fmu only the FMUs are checked."""
    if request.config.getoption("fmu", default=None) and "fmu_path" not in request.fixturenames:
        pytest.skip("a test of the conformance suite itself; run it without --fmu")


@lru_cache(maxsize=64)
def _fmu_file(path: str) -> FmuFile:
    return FmuFile(path)


@pytest.fixture
def conformance_level(request) -> Level:
    """The level whose findings fail this run (``--level``, ``--strict``, else the default)."""
    return selected_level(request.config)


@pytest.fixture
def conformance(request, fmu_path, conformance_level):
    """``conformance(check)`` runs one check on the FMU under test and returns its result.

    The result is recorded for the summary line; a skip skips the test; a failure above the
    run's level is reported as a :class:`ConformanceFinding` warning (the test then asserts
    nothing more about it: :func:`assert_conforms` lets it pass)."""
    def run(check):
        result = run_check(check, _fmu_file(str(fmu_path)))
        request.node.user_properties.append(("conformance", json.dumps(
            {"fmu": fmu_path.stem, "check": check.id, "level": check.level.name,
             "rank": int(check.level), "outcome": result.outcome, "reason": result.reason,
             "run_level": conformance_level.name,
             "fails_run": result.outcome == FAIL and check.level <= conformance_level})))
        if result.outcome == SKIP:
            pytest.skip(describe(check, result))
        if result.outcome == FAIL and check.level > conformance_level:
            warnings.warn(ConformanceFinding(f"{fmu_path.stem}: {describe(check, result)}"), stacklevel=2)
        return result

    return run
