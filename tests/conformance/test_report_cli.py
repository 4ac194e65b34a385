"""The report CLI, ``python -m tests.conformance``: tables, JSON, Markdown and exit status.

Runs on two tiny pythonfmu FMUs built here (the conformant control and the NaN-output mutant),
so it needs no project FMU and no download.
"""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

import mutants
from support import ROOT


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli_tiny")
    return {f: mutants.build_tiny(f, root / f) for f in ("none", "nan_output")}


def cli(*args):
    return subprocess.run([sys.executable, "-m", "tests.conformance", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)


def test_house_finding_is_reported_but_passes_at_required_level(tiny, tmp_path):
    proc = cli(tiny["none"], tiny["nan_output"], "--json", tmp_path / "r.json",
               "--markdown", tmp_path / "r.md")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "2 of 2 FMU(s) conform at level required" in proc.stdout
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["level"] == "required"
    mutant = report["fmus"][str(tiny["nan_output"])]
    assert mutant["conforms"] is True
    nan = next(f for f in mutant["findings"] if f["check"] == "run.finite_outputs")
    assert (nan["level"], nan["outcome"]) == ("house", "fail")
    assert "output y = nan after doStep 1 answered fmi2OK" in nan["reason"]
    control = report["fmus"]["ConfTiny"]
    assert {f["check"]: f["outcome"] for f in control["findings"]}["run.finite_outputs"] == "pass"
    md = (tmp_path / "r.md").read_text()
    assert "| check | level | result | reason | section |" in md
    assert "| `run.finite_outputs` | house | fail | output y = nan" in md


def test_strict_fails_on_the_house_finding_with_exit_status_1(tiny):
    proc = cli(tiny["nan_output"], "--strict", "--checks", "run.finite_outputs")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    row = next(line for line in proc.stdout.splitlines() if line.startswith("run.finite_outputs"))
    assert row.split()[1:3] == ["house", "FAIL"]
    assert "does NOT conform at level house (1 failing)" in proc.stdout


def test_bad_usage_exits_2_with_a_message(tmp_path):
    proc = cli(tmp_path / "missing.fmu")
    assert proc.returncode == 2 and "no such FMU file" in proc.stderr
    assert cli(tmp_path / "missing.fmu", "--checks", "nothing.*").returncode == 2


def test_docs_catalogue_is_the_registry():
    """docs/conformance.md's table of checks is what `--list` prints, row for row."""
    from report import ALL_CHECKS, catalogue
    doc = (ROOT / "docs" / "conformance.md").read_text()
    assert catalogue(ALL_CHECKS) in doc
    proc = cli("--list")
    assert proc.returncode == 0 and proc.stdout.strip() == catalogue(ALL_CHECKS)
