"""Scenario schema: shape errors, YAML paths, suggestions, all problems together."""

from __future__ import annotations

import pytest

from orchestrator.errors import OrchestratorError, ScenarioError
from orchestrator.schema import format_path, load_scenario, parse_scenario

MINIMAL = {
    "system": {"instances": {"plant": {"fmu": "p.fmu"}}},
    "run": {"stop_time": 1.0},
}


def scenario(**changes):
    data = {"system": dict(MINIMAL["system"]), "run": dict(MINIMAL["run"])}
    for path, value in changes.items():
        node = data
        *parents, leaf = path.split("__")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return data


def test_minimal_scenario_gets_defaults():
    s = parse_scenario(MINIMAL, "x.yaml", default_name="x")
    assert s.name == "x" and s.run.start_time == 0.0 and s.run.step_size is None
    assert s.system.coupling.scheme == "gauss-seidel" and s.run.record.decimation == 1
    assert s.metrics.settling_band == 0.02


def test_unknown_nested_key_with_suggestion_and_yaml_path():
    data = scenario()
    data["system"]["instances"] = {"plant": {"fmu": "p.fmu", "paramters": {"k": 1.0}}}
    with pytest.raises(ScenarioError, match=r"system\.instances\.plant\.paramters: unknown key "
                                            r"'paramters'; did you mean 'parameters'\?"):
        parse_scenario(data, "x.yaml")


def test_unknown_key_without_close_match_lists_the_allowed_keys():
    with pytest.raises(ScenarioError, match=r"zzz: unknown key 'zzz'; allowed: name, "
                                            r"description, system, run, metrics"):
        parse_scenario({**MINIMAL, "zzz": 1}, "x.yaml")


def test_connection_keys_are_from_and_to():
    data = scenario(system__connections=[{"from": "a.y", "too": "b.u"}])
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data, "x.yaml")
    text = str(err.value)
    assert "system.connections[0].to: required key is missing" in text
    assert "system.connections[0].too: unknown key 'too'; did you mean 'to'?" in text


def test_float_written_as_exponent_without_point_gets_a_hint():
    with pytest.raises(ScenarioError, match=r"run\.step_size: .*YAML reads '8e-3' as text"):
        parse_scenario(scenario(run__step_size="8e-3"), "x.yaml")


@pytest.mark.parametrize("path, value, pattern", [
    ("run__stop_time", "ten", r"run\.stop_time: Input should be a valid number"),
    ("run__stop_time", True, r"run\.stop_time: Input should be a valid number"),
    ("run__step_size", -0.1, r"run\.step_size: Input should be greater than 0"),
    ("run__record", {"decimation": 0}, r"run\.record\.decimation: Input should be greater"),
    ("system__coupling", {"scheme": "gauss"}, r"system\.coupling\.scheme: Input should be "
                                              r"'gauss-seidel' or 'jacobi'"),
    ("name", "has space", r"name: String should match pattern"),
    ("run__events", [{"time": 0.0, "set": {}}], r"run\.events\[0\]\.set: Dictionary should have"),
])
def test_wrong_types_and_values(path, value, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        parse_scenario(scenario(**{path: value}), "x.yaml")


def test_parameter_values_must_be_scalars():
    data = scenario()
    data["system"]["instances"] = {"plant": {"fmu": "p.fmu", "parameters": {"k": [1, 2]}}}
    with pytest.raises(ScenarioError, match=r"system\.instances\.plant\.parameters\.k: expected a "
                                            r"number, a boolean or a string, got list"):
        parse_scenario(data, "x.yaml")


def test_all_schema_problems_are_reported_together():
    data = {"system": {"instances": {"p": {"fmu": "p.fmu", "step": 1}}, "connexions": []},
            "run": {"stop_time": "x", "decimation": 2}}
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data, "x.yaml")
    paths = [p.path for p in err.value.problems]
    assert paths == ["system.instances.p.step", "system.connexions", "run.stop_time",
                     "run.decimation"]
    assert str(err.value).startswith("scenario x.yaml has 4 problems:")
    assert "did you mean 'connections'?" in str(err.value)
    assert "run.decimation: unknown key 'decimation'" in str(err.value)


def test_scenario_error_is_a_value_error_and_an_orchestrator_error():
    with pytest.raises(ValueError) as err:
        parse_scenario({}, "x.yaml")
    assert isinstance(err.value, OrchestratorError)


def test_malformed_yaml_reports_line_and_column(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("system:\n  instances: [a\nrun: {}\n")
    with pytest.raises(ScenarioError, match=r"malformed YAML, line \d+, column \d+"):
        load_scenario(path)


def test_empty_or_non_mapping_file(tmp_path):
    (tmp_path / "e.yaml").write_text("")
    (tmp_path / "l.yaml").write_text("- 1\n")
    with pytest.raises(ScenarioError, match="the file is empty"):
        load_scenario(tmp_path / "e.yaml")
    with pytest.raises(ScenarioError, match="the file is a list"):
        load_scenario(tmp_path / "l.yaml")


def test_unreadable_file(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read the file"):
        load_scenario(tmp_path / "missing.yaml")


def test_name_defaults_to_the_file_stem(tmp_path):
    path = tmp_path / "my case.yaml"
    path.write_text("system:\n  instances: {p: {fmu: p.fmu}}\nrun: {stop_time: 1.0}\n")
    assert load_scenario(path).name == "my_case"


def test_format_path():
    assert format_path(("system", "connections", 2, "to")) == "system.connections[2].to"
    assert format_path(()) == ""
