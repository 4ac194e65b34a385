"""Semantic checks against handmade modelDescriptions: every rule, all problems together."""

from __future__ import annotations

from pathlib import Path

import pytest
from orch_testkit import controller_md, model, plant_md, var

from orchestrator.checks import build_plan
from orchestrator.plan import convert_value, steps_of
from orchestrator.errors import Problem, ScenarioError
from orchestrator.schema import load_scenario, parse_scenario

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
LOOP = [{"from": f"plant.{v}", "to": f"controller.{v}"} for v in ("z", "w", "theta", "q")] + [
    {"from": f"controller.{v}", "to": f"plant.{v}"} for v in ("delta_f", "delta_c")]


def data(**over):
    d = {"name": "t",
         "system": {"instances": {"controller": {"fmu": "c.fmu"}, "plant": {"fmu": "p.fmu"}},
                    "connections": list(LOOP)},
         "run": {"stop_time": 1.0}}
    for key, value in over.items():
        section, _, leaf = key.partition("__")
        d[section][leaf] = value
    return d


def plan(d, mds=None, load_problems=None):
    mds = mds or {"controller": controller_md(), "plant": plant_md()}
    s = parse_scenario(d, "t.yaml")
    paths = {n: Path(f"/x/{n}.fmu") for n in s.system.instances}
    return build_plan(s, "t.yaml", paths, {n: mds.get(n) for n in s.system.instances},
                      load_problems)


def problems(d, **kw) -> list[Problem]:
    with pytest.raises(ScenarioError) as err:
        plan(d, **kw)
    return err.value.problems


def test_valid_loop_resolves_links_order_steps_and_defaults():
    p = plan(data())
    cfg = p.master
    assert cfg.order == ("controller", "plant") and cfg.scheme == "gauss-seidel"
    assert cfg.step_size == 0.008 and cfg.n_steps == 125
    assert [(lk.source.key, lk.target.key) for lk in cfg.links][0] == ("plant.z", "controller.z")
    keys = [r.key for r in p.record]
    assert "controller.z_ref" in keys and "controller.z" not in keys  # unconnected inputs only
    assert "plant.contact" in keys and keys.index("controller.delta_f") < keys.index("plant.z")
    assert p.metric_signals["depth"].key == "plant.z"
    assert p.metric_signals["reference"].key == "controller.z_ref"
    assert p.metric_signals["delta_c"].key == "controller.delta_c"
    assert p.metric_signals["status"].type == "Integer"


@pytest.mark.parametrize("name", ["paper_nominal", "paper_krc08", "paper_krc12", "paper_raw"])
def test_shipped_scenarios_fit_the_interfaces_of_interfaces_md(name):
    s = load_scenario(SCENARIOS / f"{name}.yaml")
    mds = {"controller": controller_md(), "plant": plant_md()}
    p = build_plan(s, name, {n: Path("/x") for n in mds}, mds)
    assert p.master.n_steps == 1250 and p.master.step_size == 0.008
    assert p.master.order == ("controller", "plant")
    assert p.master.events[0].step == 0
    assert p.master.events[0].assignments[0].ref.key == "controller.z_ref"
    assert len(p.master.links) == 6
    assert set(p.metric_signals) >= {"depth", "reference", "reference_applied", "delta_f",
                                     "delta_c", "planing_force", "contact", "solve_time",
                                     "status", "w", "theta", "q"}


def test_misspelt_variable_gets_a_suggestion_with_its_yaml_path():
    d = data()
    d["system"]["connections"][4] = {"from": "controller.delta_ff", "to": "plant.delta_f"}
    (pb,) = problems(d)
    assert pb.path == "system.connections[4].from"
    assert pb.message == "controller has no variable 'delta_ff'; did you mean 'delta_f'?"


def test_misspelt_instance_gets_a_suggestion():
    d = data()
    d["system"]["connections"][0] = {"from": "plnat.z", "to": "controller.z"}
    with pytest.raises(ScenarioError, match=r"connections\[0\]\.from: unknown instance 'plnat' "
                                            r"in 'plnat.z'; did you mean 'plant'\?"):
        plan(d)


def test_all_semantic_problems_reported_together_in_file_order():
    d = data()
    d["system"]["connections"] = LOOP[:5] + [
        {"from": "controller.delta_c", "to": "plant.z"},          # output -> output
        {"from": "controller.z", "to": "plant.delta_c"},          # input as source
        {"from": "plant.contact", "to": "plant.delta_c"},         # driven twice (after [6])
    ]
    d["system"]["instances"]["plant"]["parameters"] = {"k_rc": 1.0}
    d["run"]["stop_time"] = 1.003
    d["run"]["record"] = {"signals": ["plant.zz"]}
    found = problems(d)
    assert [p.path for p in found] == [
        "system.instances.plant.parameters.k_rc", "system.connections[5].to",
        "system.connections[6].from", "system.connections[7].to", "run.stop_time",
        "run.record.signals[0]"]
    assert "did you mean 'k_Rc'?" in found[0].message
    assert "a connection ends at an input" in found[1].message
    assert "swapped" in found[2].message
    assert "already driven by system.connections[6]" in found[3].message
    assert "not an integer multiple" in found[4].message


def test_type_mismatch_between_source_and_target():
    d = data()
    d["system"]["connections"][5] = {"from": "plant.contact", "to": "controller.z_ref"}
    d["system"]["connections"].append({"from": "controller.delta_c", "to": "plant.delta_c"})
    with pytest.raises(ScenarioError, match=r"connections\[5\]: type mismatch: plant.contact is "
                                            r"Integer, controller.z_ref is Real"):
        plan(d)


def test_unconnected_input_needs_a_value_or_a_start():
    v = [var("u", 0, "input", start=None), var("y", 1, "output")]
    v[0].start = None
    mds = {"a": model("A", v)}
    d = {"system": {"instances": {"a": {"fmu": "a.fmu"}}}, "run": {"stop_time": 1.0}}
    with pytest.raises(ScenarioError, match=r"system\.instances\.a\.inputs: input a\.u is not "
                                            r"connected and has no start value"):
        plan(d, mds=mds)
    d["system"]["instances"]["a"]["inputs"] = {"u": 2}
    p = plan(d, mds=mds)
    assert [(a.ref.key, a.value) for a in p.master.init] == [("a.u", 2.0)]
    assert isinstance(p.master.init[0].value, float)


def test_inputs_with_a_start_in_the_model_description_may_stay_unconnected():
    d = data()
    d["system"]["connections"] = LOOP[4:]       # controller's z, w, theta, q left open
    assert plan(d).master.n_steps == 125


@pytest.mark.parametrize("section, name, value, pattern", [
    ("parameters", "z", 1.0, r"plant\.z has causality output, not parameter, it cannot be set"),
    ("parameters", "delta_f", 1.0, r"causality input, not parameter: put it under "
                                   r"system\.instances\.plant\.inputs"),
    ("inputs", "k_Rc", 1.0, r"causality parameter, not input: put it under "
                            r"system\.instances\.plant\.parameters"),
    ("inputs", "delta_f", 1.0, r"plant\.delta_f is driven by system\.connections\[4\]"),
    ("parameters", "k_Rc", "big", r"plant\.k_Rc is a Real variable and expects a number"),
    ("parameters", "k_Rc", True, r"expects a number, got True"),
])
def test_parameter_and_input_values(section, name, value, pattern):
    d = data()
    d["system"]["instances"]["plant"][section] = {name: value}
    with pytest.raises(ScenarioError, match=pattern):
        plan(d)


def test_constant_and_string_and_integer_parameters():
    v = [var("c", 0, "parameter", variability="constant", start="1"),
         var("s", 1, "parameter", "String", start="a"),
         var("n", 2, "parameter", "Integer", start="1"), var("y", 3, "output")]
    mds = {"a": model("A", v)}
    d = {"system": {"instances": {"a": {"fmu": "a.fmu", "parameters": {"c": 1.0, "s": 3.5,
                                                                       "n": 1.5}}}},
         "run": {"stop_time": 1.0}}
    msgs = [p.message for p in problems(d, mds=mds)]
    assert msgs == ["a.c is a constant and cannot be set",
                    "a.s is a String variable and expects a string (or an integer, written as "
                    "its digits), got 3.5",
                    "a.n is a Integer variable and expects an integer, got 1.5"]
    d["system"]["instances"]["a"]["parameters"] = {"s": "box", "n": 2}
    assert {a.ref.key: a.value for a in plan(d, mds=mds).master.init} == {"a.s": "box", "a.n": 2}
    d["system"]["instances"]["a"]["parameters"] = {"s": 1}      # e.g. command_latency: 1
    assert {a.ref.key: a.value for a in plan(d, mds=mds).master.init} == {"a.s": "1"}


def test_initial_approx_values_are_set_before_initialisation_mode():
    v = [var("p", 0, "parameter", initial="approx", start="1"), var("y", 1, "output")]
    d = {"system": {"instances": {"a": {"fmu": "a.fmu", "parameters": {"p": 2.0}}}},
         "run": {"stop_time": 1.0}}
    p = plan(d, mds={"a": model("A", v)})
    assert [a.ref.key for a in p.master.pre_init] == ["a.p"] and p.master.init == ()


def test_step_counts_tolerate_float_noise_and_refuse_non_multiples():
    assert steps_of(10.0, 0.008) == 1250 and steps_of(0.3, 0.1) == 3
    assert steps_of(10.003, 0.008) is None
    with pytest.raises(ScenarioError, match=r"run\.stop_time: the run \(10\.003 s\) is not an "
                                            r"integer multiple of the step 0\.008 s"):
        plan(data(run__stop_time=10.003))


def test_stop_before_start():
    with pytest.raises(ScenarioError, match=r"run\.stop_time: stop_time 1 s must be after "
                                            r"start_time 2 s"):
        plan(data(run__start_time=2.0))


def test_instance_step_must_be_a_multiple_dividing_the_run():
    d = data(run__stop_time=0.96)                                 # 120 base steps
    d["system"]["instances"]["controller"]["step_size"] = 0.016
    assert plan(d).master.multiples == {"controller": 2}
    d["system"]["instances"]["controller"]["step_size"] = 0.012
    with pytest.raises(ScenarioError, match=r"controller\.step_size: 0\.012 s is not an integer "
                                            r"multiple of the base step 0\.008 s"):
        plan(d)
    d["system"]["instances"]["controller"]["step_size"] = 0.056   # 120 % 7 != 0
    with pytest.raises(ScenarioError, match="not a whole number of this instance's steps"):
        plan(d)


def test_default_step_from_default_experiment_or_0_008():
    mds = {"controller": controller_md(step="0.004"), "plant": plant_md(step="0.004")}
    assert plan(data(), mds=mds).master.step_size == 0.004
    mds = {"controller": controller_md(step=None), "plant": plant_md(step=None)}
    assert plan(data(), mds=mds).master.step_size == 0.008
    mds = {"controller": controller_md(step="0.004"), "plant": plant_md(step="0.008")}
    with pytest.raises(ScenarioError, match=r"run\.step_size: the FMUs' default experiments "
                                            r"disagree \(controller: 0\.004 s, plant: 0\.008 s\)"):
        plan(data(), mds=mds)
    assert plan(data(run__step_size=0.002), mds=mds).master.n_steps == 500


def test_events_step_index_grid_and_range():
    ev = [{"time": 0.504, "set": {"controller.z_ref": 1.0}},
          {"time": 0.1, "set": {"controller.z_ref": 2.0}}]
    p = plan(data(run__events=ev))
    assert [e.step for e in p.master.events] == [13, 63]          # sorted; 0.1/0.008 = 12.5
    assert p.warnings == ("run.events[1]: time 0.1 s is off the 0.008 s grid, applied at "
                          "t = 0.104 s",)
    for t, pattern in [(1.0, r"at or after the last step's start"),
                       (-0.1, r"before start_time")]:
        with pytest.raises(ScenarioError, match=pattern):
            plan(data(run__events=[{"time": t, "set": {"controller.z_ref": 1.0}}]))


@pytest.mark.parametrize("key, value, pattern", [
    ("plant.k_Rc", 0.8, r"plant\.k_Rc has variability fixed: only tunable parameters change "
                        r"during a run"),
    ("controller.z", 1.0, r"controller\.z is driven by system\.connections\[0\]; an event "
                          r"cannot override it"),
    ("plant.z", 1.0, r"plant\.z has causality output; events set inputs or tunable"),
    ("controller.z_ref", "up", r"expects a number"),
    ("controller.zref", 1.0, r"did you mean 'z_ref'\?"),
])
def test_event_targets(key, value, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        plan(data(run__events=[{"time": 0.0, "set": {key: value}}]))


def test_event_on_a_tunable_parameter_is_accepted():
    md = plant_md()
    next(v for v in md.modelVariables if v.name == "k_Rc").variability = "tunable"
    p = plan(data(run__events=[{"time": 0.2, "set": {"plant.k_Rc": 0.8}}]),
             mds={"controller": controller_md(), "plant": md})
    assert p.master.events[0].assignments[0].value == 0.8


def test_coupling_order_checks():
    d = data()
    d["system"]["coupling"] = {"order": ["controler", "controler"]}
    found = problems(d)
    assert [p.path for p in found] == ["system.coupling.order[0]", "system.coupling.order[1]",
                                       "system.coupling.order"]
    assert "did you mean 'controller'?" in found[0].message
    assert "missing instance(s) controller, plant" in found[2].message
    d["system"]["coupling"] = {"order": ["plant", "controller"], "scheme": "jacobi"}
    p = plan(d)
    assert p.master.order == ("plant", "controller") and p.master.scheme == "jacobi"


def test_instance_names_must_be_identifiers():
    d = data()
    d["system"]["instances"]["my-plant"] = d["system"]["instances"].pop("plant")
    d["system"]["connections"] = []
    found = problems(d, mds={"controller": controller_md(), "my-plant": plant_md()})
    assert found[0].path == "system.instances.my-plant"
    assert "must be an identifier" in found[0].message


def test_record_and_metrics_signals():
    d = data(run__record={"signals": ["plant.z", "plant.z", "controller.polytope",
                                      "plant.F_p"]})
    msgs = [str(p) for p in problems(d)]
    assert msgs == ["run.record.signals[1]: plant.z is listed twice",
                    "run.record.signals[2]: controller.polytope is a String; only numbers are "
                    "recorded"]
    d = data()
    d["metrics"] = {"theta": "plant.thetaa"}
    with pytest.raises(ScenarioError, match=r"metrics\.theta: plant has no variable 'thetaa'; "
                                            r"did you mean 'theta'\?"):
        plan(d)


def test_metric_defaults_are_absent_when_no_variable_matches():
    v = [var("u", 0, "input"), var("y", 1, "output")]
    p = plan({"system": {"instances": {"a": {"fmu": "a.fmu"}}}, "run": {"stop_time": 1.0}},
             mds={"a": model("A", v)})
    assert p.metric_signals == {}
    assert [r.key for r in p.record] == ["a.y", "a.u"]


def test_unreadable_fmu_problems_come_with_the_others_and_mute_its_variables():
    load = [Problem("system.instances.plant.fmu", "FMU file not found: /x/p.fmu")]
    d = data(run__stop_time=-1.0)
    found = problems(d, mds={"controller": controller_md()}, load_problems=load)
    assert [p.path for p in found] == ["system.instances.plant.fmu", "run.stop_time"]


def test_convert_value():
    assert convert_value("Real", 1) == 1.0 and isinstance(convert_value("Real", 1), float)
    assert convert_value("Boolean", False) is False
    for t, v in [("Real", "1"), ("Integer", True), ("Boolean", 1), ("String", 1.0)]:
        with pytest.raises(ValueError):
            convert_value(t, v)


def test_fmu_instantiable_once_per_process_backs_one_instance_only():
    md = plant_md()
    md.coSimulation.canBeInstantiatedOnlyOncePerProcess = True
    d = {"system": {"instances": {"a": {"fmu": "p.fmu"}, "b": {"fmu": "p.fmu"}}},
         "run": {"stop_time": 1.0}}
    s = parse_scenario(d, "t.yaml")
    with pytest.raises(ScenarioError, match=r"system\.instances\.b\.fmu: p\.fmu can be "
                                            r"instantiated only once per process"):
        build_plan(s, "t.yaml", {"a": Path("/x/p.fmu"), "b": Path("/x/p.fmu")},
                   {"a": md, "b": md})
