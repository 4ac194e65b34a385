"""Shared fixtures: the built FMUs and a fresh-subprocess runner.

pythonfmu FMUs run inside the host interpreter and share its module cache, so every test that
loads an FMU does so in a fresh ``python`` subprocess (:func:`run_python`), never in pytest's
own process.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FMU_NAMES = ("SupercavPlant.fmu", "QMMController.fmu")


def _build(out: Path) -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmus.py"), "--out", str(out)],
                          capture_output=True, text=True, timeout=900)
    if proc.returncode != 0:
        pytest.fail(f"build_fmus.py failed:\n{proc.stdout}\n{proc.stderr}")


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """Folder holding both built FMUs: ``$SCV_FMU_DIR`` when it has them, else a fresh build."""
    env = os.environ.get("SCV_FMU_DIR")
    if env and all((Path(env) / n).is_file() for n in FMU_NAMES):
        return Path(env)
    out = tmp_path_factory.mktemp("fmus")
    _build(out)
    return out


# ------------------------------------------------------------------ conformance summary line
# The conformance tests (tests/conformance/conftest.py) record each check's finding in the
# test's user_properties; they reach this process also from xdist workers.
_CONFORMANCE: list = []


def pytest_runtest_logreport(report) -> None:
    if report.when == "call":
        _CONFORMANCE.extend(json.loads(v) for k, v in report.user_properties if k == "conformance")


def pytest_terminal_summary(terminalreporter, config) -> None:
    if not _CONFORMANCE:
        return
    levels = sorted({(f["rank"], f["level"]) for f in _CONFORMANCE})
    counts = ", ".join(f"{sum(f['outcome'] == 'fail' and f['level'] == name for f in _CONFORMANCE)} {name} finding(s)"
                       for _, name in levels)
    run_levels = "/".join(sorted({f["run_level"] for f in _CONFORMANCE}))
    fmus = {f["fmu"] for f in _CONFORMANCE}
    failing = sum(f["fails_run"] for f in _CONFORMANCE)
    terminalreporter.write_line(f"conformance (level {run_levels}, {len(fmus)} FMU(s), "
                                f"{len(_CONFORMANCE)} checks): {counts}; {failing} fail this run")
