"""modelDescription rules: what an importer reads before it loads a binary (no FMU is loaded)."""
from __future__ import annotations

import zipfile
from xml.etree import ElementTree as ET

import pytest

pytestmark = pytest.mark.fmu


def _root(fmu_path) -> ET.Element:
    with zipfile.ZipFile(fmu_path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def _variables(root) -> list:
    return list(root.find("ModelVariables"))


def test_fmpy_validate_reports_no_problem(fmu_path):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu_path)) == []


def test_is_co_simulation_with_a_linux_binary(fmu_path):
    root = _root(fmu_path)
    assert root.get("fmiVersion") == "2.0"
    cs = root.find("CoSimulation")
    assert cs is not None, "no CoSimulation element"
    with zipfile.ZipFile(fmu_path) as z:
        assert f"binaries/linux64/{cs.get('modelIdentifier')}.so" in z.namelist()


def test_outputs_and_initial_unknowns_list_every_output(fmu_path):
    root = _root(fmu_path)
    variables = _variables(root)
    outputs = {i for i, sv in enumerate(variables, start=1) if sv.get("causality") == "output"}
    structure = root.find("ModelStructure")
    listed = {int(u.get("index")) for u in structure.iterfind("Outputs/Unknown")}
    assert listed == outputs
    needing = {i for i in outputs if variables[i - 1].get("initial", "calculated") != "exact"}
    initial = {int(u.get("index")) for u in structure.iterfind("InitialUnknowns/Unknown")}
    assert needing <= initial, f"outputs missing from InitialUnknowns: {sorted(needing - initial)}"


def test_every_real_interface_variable_has_a_defined_unit(fmu_path):
    root = _root(fmu_path)
    defined = {u.get("name") for u in root.iterfind("UnitDefinitions/Unit")}
    declared = {t.get("name"): t.find("Real").get("unit") for t in root.iterfind("TypeDefinitions/SimpleType")
                if t.find("Real") is not None}
    missing, undefined = [], []
    for sv in _variables(root):
        real = sv.find("Real")
        if real is None or sv.get("causality") not in ("input", "output", "parameter"):
            continue
        unit = real.get("unit") or declared.get(real.get("declaredType"))
        if not unit:
            missing.append(sv.get("name"))
        elif unit not in defined:
            undefined.append(f"{sv.get('name')} [{unit}]")
    assert not missing, f"Real variables without a unit: {missing}"
    assert not undefined, f"units not in UnitDefinitions: {undefined}"


def test_integer_and_boolean_variables_declare_variability(fmu_path):
    loose = [sv.get("name") for sv in _variables(_root(fmu_path))
             if (sv.find("Integer") is not None or sv.find("Boolean") is not None)
             and sv.get("variability") is None]
    assert not loose, f"Integer/Boolean variables without variability (default continuous is illegal): {loose}"


def test_default_experiment_is_usable(fmu_path):
    experiment = _root(fmu_path).find("DefaultExperiment")
    assert experiment is not None, "no DefaultExperiment"
    start = float(experiment.get("startTime", 0.0))
    assert float(experiment.get("stepSize", 0.0)) > 0.0
    assert float(experiment.get("stopTime", start + 1.0)) > start


def test_start_values_respect_min_and_max(fmu_path):
    bad = []
    for sv in _variables(_root(fmu_path)):
        typed = next(iter(sv))
        if typed.tag not in ("Real", "Integer") or typed.get("start") is None:
            continue
        value = float(typed.get("start"))
        if typed.get("min") is not None and value < float(typed.get("min")):
            bad.append(f"{sv.get('name')} = {value} < min")
        if typed.get("max") is not None and value > float(typed.get("max")):
            bad.append(f"{sv.get('name')} = {value} > max")
    assert not bad
