"""Optional attributes are read with FMI 2.0's defaults, not as 0 or as errors.

Each test writes a small modelDescription (no binary: only the md checks run) that leaves an
attribute out, and asserts what the suite reads and which check, at which level, reports it.
"""
from __future__ import annotations

import zipfile

import pytest

from levels import FAIL, PASS, Level, run_check
from md_checks import CHECKS
from model import FmuFile, experiment

BY_ID = {c.id: c for c in CHECKS}

MD = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{{g}}">
  <CoSimulation modelIdentifier="M"{cs}/>
  {units}
  {experiment}
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"{unit}/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output"><Real{unit}/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable>
    {extra}
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2"{deps}/></Outputs>
    <InitialUnknowns><Unknown index="2"{deps}/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def fmu(tmp_path, cs="", units="", experiment='<DefaultExperiment stopTime="2"/>', unit="", extra="", deps=""):
    path = tmp_path / "M.fmu"
    xml = MD.format(cs=cs, units=units, experiment=experiment, unit=unit, extra=extra, deps=deps)
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", xml)
    return FmuFile(path)


def outcome(f, cid):
    return run_check(BY_ID[cid], f)


def test_absent_variability_and_initial_take_the_table_defaults(tmp_path):
    f = fmu(tmp_path)
    y = f.variables[1]
    assert (y.causality, y.variability, y.initial) == ("output", "continuous", "calculated")
    assert "variability" not in y.given and "initial" not in y.given
    assert outcome(f, "md.initial_start").outcome == PASS  # calculated: no start, none given


def test_absent_capability_flags_are_false(tmp_path):
    f = fmu(tmp_path)
    assert not any(f.flag(name) for name in ("canHandleVariableCommunicationStepSize", "canGetAndSetFMUstate",
                                             "canSerializeFMUstate", "canBeInstantiatedOnlyOncePerProcess"))
    assert fmu(tmp_path, cs=' canGetAndSetFMUstate="true"').flag("canGetAndSetFMUstate")


@pytest.mark.parametrize("given, start, step", [
    ('<DefaultExperiment stopTime="2"/>', 0.0, 0.02),
    ('<DefaultExperiment startTime="1" stopTime="3"/>', 1.0, 0.02),
    ("", 0.0, 1e-3),
    ('<DefaultExperiment startTime="0" stepSize="0.25"/>', 0.0, 0.25),
])
def test_absent_start_and_step_are_the_importers_choice(tmp_path, given, start, step):
    f = fmu(tmp_path, experiment=given)
    e = experiment(f)
    assert (e["start"], e["step"], e["step_given"]) == (start, pytest.approx(step), "stepSize" in given)
    assert outcome(f, "md.default_experiment").outcome == PASS
    house = outcome(f, "md.step_size")
    assert house.outcome == (PASS if "stepSize" in given else FAIL)
    assert BY_ID["md.step_size"].level == Level.house


def test_an_invalid_step_size_given_is_a_required_failure(tmp_path):
    f = fmu(tmp_path, experiment='<DefaultExperiment stepSize="0"/>')
    result = outcome(f, "md.default_experiment")
    assert result.outcome == FAIL and "stepSize=0.0 must be > 0" in result.reason


def test_absent_units_pass_required_and_are_reported_above_it(tmp_path):
    f = fmu(tmp_path)
    assert outcome(f, "md.units_defined").outcome == PASS
    rec, house = outcome(f, "md.interface_units"), outcome(f, "md.every_real_unit")
    assert rec.outcome == FAIL and '"u" (line 7)' in rec.reason and '"y" (line 8)' in rec.reason
    assert house.outcome == FAIL and '"k" (line 9)' in house.reason
    assert (BY_ID["md.interface_units"].level, BY_ID["md.every_real_unit"].level) == (Level.recommended, Level.house)


def test_a_unit_used_but_not_defined_is_a_required_failure(tmp_path):
    f = fmu(tmp_path, unit=' unit="m"')
    result = outcome(f, "md.units_defined")
    assert result.outcome == FAIL and 'unit="m" is not in UnitDefinitions' in result.reason
    defined = fmu(tmp_path, unit=' unit="m"', units='<UnitDefinitions><Unit name="m"/></UnitDefinitions>')
    assert outcome(defined, "md.units_defined").outcome == PASS
    assert outcome(defined, "md.interface_units").outcome == PASS


def test_an_integer_without_variability_is_continuous_and_illegal(tmp_path):
    f = fmu(tmp_path, extra='<ScalarVariable name="n" valueReference="3"><Integer/></ScalarVariable>')
    result = outcome(f, "md.continuous_only_real")
    assert result.outcome == FAIL
    assert 'an Integer has no variability, and the default is variability="continuous"' in result.reason


@pytest.mark.parametrize("deps, ok", [
    ("", True),                                                     # absent: depends on all knowns
    (' dependencies=""', True),                                      # empty: depends on none
    (' dependencies="1"', True),                                     # dependenciesKind absent
    (' dependencies="1" dependenciesKind="dependent"', True),
    (' dependenciesKind="dependent"', False),                        # kind without dependencies
    (' dependencies="1 1"', False),                                  # not ascending without repeats
    (' dependencies="7"', False),                                    # no such variable
])
def test_dependencies_read_as_written_or_defaulted(tmp_path, deps, ok):
    result = outcome(fmu(tmp_path, deps=deps), "md.dependencies")
    assert result.outcome == (PASS if ok else FAIL), result.reason


def test_an_input_with_an_initial_attribute_is_refused(tmp_path):
    f = fmu(tmp_path, extra='<ScalarVariable name="v" valueReference="3" causality="input" initial="exact">'
                           '<Real start="0"/></ScalarVariable>')
    result = outcome(f, "md.initial_start")
    assert result.outcome == FAIL and 'causality="input" must not have an initial attribute' in result.reason
