"""FMI 2.0 Co-Simulation conformance suite, usable on any FMU.

    pytest tests/conformance                      # both project FMUs ($SCV_FMU_DIR or a fresh build)
    pytest tests/conformance --fmu A.fmu --fmu B.fmu

Every test that loads an FMU does so in a fresh interpreter (``support.run_json``) through
``harness.py``; pytest's own process only reads modelDescriptions.
"""
from __future__ import annotations

from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
PROJECT_FMUS = ("SupercavPlant", "QMMController")


def pytest_addoption(parser) -> None:
    parser.addoption("--fmu", action="append", default=None, metavar="PATH",
                     help="FMU for tests/conformance (repeatable; default: the project's two FMUs)")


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

