"""The suite on the Modelica Reference-FMUs v0.0.39 (FMI 2.0), when they are on this machine.

Not part of CI (the FMUs are built outside the project, recipe in docs/conformance.md); set
``SCV_REFERENCE_FMUS`` to the folder holding BouncingBall.fmu ... VanDerPol.fmu to run it:

    SCV_REFERENCE_FMUS=/tmp/rfmu/build2/fmus .venv/bin/python -m pytest tests/conformance/test_reference_fmus.py

Five conform at level required; Feedthrough does not, only because one of its outputs lists two
dependencies and one dependenciesKind (a real defect of that FMU, FMI 2.0 2.2.8).
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from levels import FAIL, Level, run_check
from model import FmuFile
from report import ALL_CHECKS

FOLDER = os.environ.get("SCV_REFERENCE_FMUS")
NAMES = ("BouncingBall", "Dahlquist", "Feedthrough", "Resource", "Stair", "VanDerPol")
DEFECT = {"md.dependencies": "2 dependencies ('10 12') but 1 dependenciesKind ('constant')",
          "md.fmpy_validate": "dependencies and dependenciesKind attributes of the outputs (line 100) do not match"}

pytestmark = [pytest.mark.fmu,
              pytest.mark.skipif(not FOLDER, reason="SCV_REFERENCE_FMUS is not set (docs/conformance.md)")]


@pytest.mark.parametrize("name", NAMES)
def test_reference_fmu_required_findings(name):
    path = Path(FOLDER) / f"{name}.fmu"
    assert path.is_file(), f"{path} is missing"
    fmu = FmuFile(path)
    required = {c.id: run_check(c, fmu) for c in ALL_CHECKS if c.level == Level.required}
    failing = {cid: r.reason for cid, r in required.items() if r.outcome == FAIL}
    if name != "Feedthrough":
        assert failing == {}
        return
    assert set(failing) == set(DEFECT), failing
    for cid, text in DEFECT.items():
        assert text in failing[cid]
