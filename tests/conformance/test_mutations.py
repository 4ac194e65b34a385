"""Mutation tests of the conformance suite: FMUs broken on purpose are caught at the right level.

Each mutant carries one defect. The test runs the checks on it and asserts that exactly the
expected checks fail, at their expected level, with a reason naming the defect; and that the
same checks pass on the unbroken FMU it was made from (a check that cannot fail proves nothing).
Model-description mutants come from the project's plant FMU, runtime mutants from
``mutants/ConfTiny.py`` (pythonfmu, built here; nothing is downloaded).
"""
from __future__ import annotations

import re

import pytest

import mutants
from levels import FAIL, PASS, Level, run_check
from md_checks import CHECKS as MD_CHECKS
from model import FmuFile
from runtime_checks import CHECKS as RUNTIME_CHECKS

pytestmark = pytest.mark.fmu
BY_ID = {c.id: c for c in MD_CHECKS + RUNTIME_CHECKS}

MD_MUTANTS = {
    # name: (edit, dropped member, {check id: (level, reason pattern)})
    "illegal causality/variability": (mutants.input_made_fixed, None, {
        "md.causality_variability": (Level.required, r'causality="input" with variability="fixed" is not allowed'),
        "md.fmpy_validate": (Level.required, r"illegal combination"),
    }),
    "missing binary": (None, mutants.binary_of, {
        "md.binary": (Level.required, r"binaries/linux64/SupercavPlant\.so is missing"),
    }),
    "mismatched dependencies": (mutants.dependencies_mismatched, None, {
        "md.dependencies": (Level.required, r"2 dependencies \('1 2'\) but 1 dependenciesKind"),
        "md.fmpy_validate": (Level.required, r"dependenciesKind attributes of the outputs .* do not match"),
    }),
    "non-monotone value references": (mutants.value_references_swapped, None, {
        "md.vr_increasing": (Level.house, r"has valueReference 0 after .* with 1"),
    }),
}


@pytest.fixture(scope="module")
def plant(fmu_dir):
    return fmu_dir / "SupercavPlant.fmu"


def _failing(fmu_path, checks) -> dict:
    fmu = FmuFile(fmu_path)
    results = {c.id: run_check(c, fmu) for c in checks}
    return {cid: r for cid, r in results.items() if r.outcome == FAIL}, results


def _assert_caught(found: dict, expected: dict) -> None:
    assert set(found) == set(expected), {cid: r.reason for cid, r in found.items()}
    for cid, (level, pattern) in expected.items():
        assert BY_ID[cid].level == level, f"{cid} is {BY_ID[cid].level.name}, expected {level.name}"
        assert re.search(pattern, found[cid].reason), f"{cid}: {found[cid].reason}"


@pytest.mark.parametrize("name", MD_MUTANTS, ids=[n.replace(" ", "_").replace("/", "_") for n in MD_MUTANTS])
def test_model_description_mutant_fails_exactly_its_checks(plant, tmp_path, name):
    edit, drop, expected = MD_MUTANTS[name]
    mutant = mutants.rewrite(plant, tmp_path / "SupercavPlant.fmu", edit=edit, drop=drop)
    found, _ = _failing(mutant, MD_CHECKS)
    _assert_caught(found, expected)


def test_unbroken_plant_passes_every_check_the_mutants_fail(plant):
    found, results = _failing(plant, MD_CHECKS)
    assert found == {}
    caught = {cid for _, _, expected in MD_MUTANTS.values() for cid in expected}
    assert all(results[cid].outcome == PASS for cid in caught)


def test_guid_the_binary_refuses_fails_instantiation_at_required_level(plant, tmp_path):
    mutant = mutants.rewrite(plant, tmp_path / "SupercavPlant.fmu", edit=mutants.wrong_guid)
    fmu = FmuFile(mutant)
    md_found = {c.id for c in MD_CHECKS if run_check(c, fmu).outcome == FAIL}
    assert md_found == set(), "a new guid is a valid modelDescription: only the binary can refuse it"
    result = run_check(BY_ID["run.instantiate"], fmu)
    assert result.outcome == FAIL and BY_ID["run.instantiate"].level == Level.required
    assert re.search(r"returned NULL .*GUID '\{0badc0de.*' is not this FMU's", result.reason), result.reason
    assert run_check(BY_ID["run.instantiate"], FmuFile(plant)).outcome == PASS


TINY_CHECKS = ["run.legal_sequence", "run.finite_outputs", "state.get_set", "state.serialize"]
TINY_MUTANTS = {
    "state_machine": {"run.legal_sequence": (Level.required, r"fmi2Get\* of outputs and InitialUnknowns in Initialization Mode answered fmi2Fatal")},
    "nan_output": {"run.finite_outputs": (Level.house, r"output y = nan after doStep 1 answered fmi2OK")},
    "state_lossy": {"state.get_set": (Level.required, r"replay from the restored state differs"),
                    "state.serialize": (Level.required, r"replays differently")},
    "state_bytes": {"state.serialize": (Level.required, r"fmi2DeSerializeFMUstate/fmi2SetFMUstate of its own bytes answered fmi2Fatal")},
}
"""ConfTiny FAULT -> the checks (of TINY_CHECKS) it must fail; the others must pass."""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("conf_tiny")
    return {fault: mutants.build_tiny(fault, root / fault) for fault in mutants.FAULTS}


def test_tiny_control_passes_the_runtime_checks(tiny):
    found, results = _failing(tiny["none"], [BY_ID[c] for c in TINY_CHECKS])
    assert found == {}
    assert all(r.outcome == PASS for r in results.values()), results


@pytest.mark.parametrize("fault", TINY_MUTANTS)
def test_runtime_mutant_fails_exactly_its_checks(tiny, fault):
    found, _ = _failing(tiny[fault], [BY_ID[c] for c in TINY_CHECKS])
    _assert_caught(found, TINY_MUTANTS[fault])
