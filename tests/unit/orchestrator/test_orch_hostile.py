"""Hostile inputs (issue 16): every bad value is a ScenarioError naming its full YAML path,
never an exception of another kind (which the CLI reports as exit 1, "internal error")."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from orch_testkit import controller_md, model, plant_md, var

from orchestrator.checks import MAX_RECORDED_VALUES, MAX_STEPS, build_plan
from orchestrator.errors import OutputError, ScenarioError
from orchestrator.plan import INT32_MAX, INT32_MIN, steps_of
from orchestrator.resolve import read_descriptions
from orchestrator.runner import folder_name, guard_output
from orchestrator.schema import MAX_DEPTH, MAX_FILE_BYTES, load_scenario, parse_scenario

LOOP = [{"from": f"plant.{v}", "to": f"controller.{v}"} for v in ("z", "w", "theta", "q")] + [
    {"from": f"controller.{v}", "to": f"plant.{v}"} for v in ("delta_f", "delta_c")]


def data(run: dict | None = None, controller: dict | None = None) -> dict:
    return {"name": "t",
            "system": {"instances": {"controller": {"fmu": "c.fmu", **(controller or {})},
                                     "plant": {"fmu": "p.fmu"}},
                       "connections": list(LOOP)},
            "run": {"stop_time": 1.0, **(run or {})}}


def with_integer_input() -> dict:
    """The controller's modelDescription plus an Integer input and an Integer parameter."""
    md = controller_md()
    md.modelVariables += [var("mode_in", 50, "input", "Integer"),
                          var("iters", 51, "parameter", "Integer", variability="tunable")]
    return {"controller": md, "plant": plant_md()}


def plan(d: dict, mds: dict | None = None):
    mds = mds or {"controller": controller_md(), "plant": plant_md()}
    s = parse_scenario(d, "t.yaml")
    paths = {n: Path(f"/x/{n}.fmu") for n in s.system.instances}
    return build_plan(s, "t.yaml", paths, {n: mds.get(n) for n in s.system.instances})


def refused(d: dict, mds: dict | None = None) -> list[str]:
    with pytest.raises(ScenarioError) as err:
        plan(d, mds)
    return [str(p) for p in err.value.problems]


# ---- times and ratios that overflow -------------------------------------------------------
@pytest.mark.parametrize("run, pattern", [
    ({"stop_time": 1e308}, r"^run\.stop_time: .*more than the limit of 100000000"),
    ({"start_time": -1e308, "stop_time": 1e308}, r"^run\.stop_time: .*span overflows"),
    ({"step_size": 5e-324}, r"^run\.stop_time: .*more than the limit"),
    ({"stop_time": 10**400}, r"^run\.stop_time: an integer of about 401 digits is too large"),
    ({"step_size": 10**5000}, r"^run\.step_size: an integer of about 5001 digits"),
    ({"events": [{"time": 1e308, "set": {"controller.z_ref": 1.0}}]},
     r"^run\.events\[0\]\.time: 1e\+308 s is far outside the run"),
    ({"events": [{"time": -1e308, "set": {"controller.z_ref": 1.0}}]},
     r"^run\.events\[0\]\.time: -1e\+308 s is far outside the run"),
    ({"stop_when": [{"signal": "plant.z", "above": 10**400}]},
     r"^run\.stop_when\[0\]\.above: an integer of about 401 digits"),
])
def test_times_that_overflow_are_refused_with_their_path(run, pattern):
    assert any(__import__("re").search(pattern, p) for p in refused(data(run))), refused(data(run))


def test_steps_of_returns_none_on_overflow_instead_of_raising():
    assert steps_of(1e308, 1e-308) is None
    assert steps_of(1.0, 0.0) is None
    assert steps_of(10.0, 0.008) == 1250


@pytest.mark.parametrize("run", [{"stop_time": 1e-9}, {"step_size": 1e300},
                                 {"stop_time": 0.004, "step_size": 0.008}])
def test_zero_step_runs_are_refused(run):
    assert [p for p in refused(data(run)) if p.startswith("run.stop_time: ")
            and "shorter than one step" in p]


def test_step_limit_boundary_both_ways():
    step = 1e-3
    at_limit = refused(data({"stop_time": MAX_STEPS * step, "step_size": step}))
    assert not any("steps of" in p for p in at_limit)           # only the memory bound
    over = refused(data({"stop_time": (MAX_STEPS + 2) * step, "step_size": step}))
    assert any("more than the limit of 100000000" in p for p in over)


def test_recorded_values_are_bounded_and_a_ten_hour_run_fits_at_full_rate():
    """The recorders stream to disk (issue 16): 10 h at 8 ms records every point; the bound on
    recorded values (disk) refuses a run some 50 times longer unless decimated."""
    ten_hours = plan(data({"stop_time": 36000.0, "step_size": 0.008}))
    assert ten_hours.master.n_steps == 4_500_000 and ten_hours.decimation == 1
    long_run = {"stop_time": 1_800_000.0, "step_size": 0.04}
    problems = refused(data(long_run))
    assert any(p.startswith("run.stop_time: the run would record") and
               f"{MAX_RECORDED_VALUES:.3g}" in p for p in problems), problems
    fits = plan(data({**long_run, "record": {"decimation": 1000}}))
    assert fits.master.n_steps == 45_000_000


# ---- integers -------------------------------------------------------------------------------
def test_integer_too_big_for_a_float_names_the_variable():
    problems = refused(data(controller={"parameters": {"Ts": 10**400}}))
    assert problems == ["system.instances.controller.parameters.Ts: controller.Ts is a Real "
                        "variable and an integer of about 401 digits is too large for a "
                        "floating-point number"]


@pytest.mark.parametrize("value", [INT32_MAX + 1, INT32_MIN - 1, 4294967299, 10**30])
def test_integers_outside_int32_are_refused_not_wrapped(value):
    d = data(controller={"inputs": {"mode_in": value}, "parameters": {"iters": value}},
             run={"events": [{"time": 0.5, "set": {"controller.iters": value}}]})
    problems = refused(d, with_integer_input())
    paths = sorted(p.split(":")[0] for p in problems)
    assert paths == ["run.events[0].set.controller.iters",
                     "system.instances.controller.inputs.mode_in",
                     "system.instances.controller.parameters.iters"]
    assert all("is outside [-2147483648, 2147483647]" in p for p in problems)


def test_int32_bounds_themselves_are_accepted():
    d = data(controller={"inputs": {"mode_in": INT32_MIN}, "parameters": {"iters": INT32_MAX}})
    values = {a.ref.name: a.value for a in plan(d, with_integer_input()).master.init}
    assert values["mode_in"] == INT32_MIN and values["iters"] == INT32_MAX


# ---- messages name the key, not the parent mapping -----------------------------------------
@pytest.mark.parametrize("d, path", [
    (data(controller={"parameters": {"Ts": float("nan")}}),
     "system.instances.controller.parameters.Ts"),
    (data(controller={"inputs": {"z_ref": float("inf")}}),
     "system.instances.controller.inputs.z_ref"),
    (data({"events": [{"time": 0.0, "set": {"controller.z_ref": float("-inf")}}]}),
     "run.events[0].set.controller.z_ref"),
    (data(controller={"parameters": {"Ts": {"a": 1}}}),
     "system.instances.controller.parameters.Ts"),
])
def test_bad_values_name_their_key(d, path):
    with pytest.raises(ScenarioError) as err:
        parse_scenario(d, "t.yaml")
    assert [p.path for p in err.value.problems] == [path]


# ---- files: size, encoding, duplicate keys, nesting ----------------------------------------
def write(tmp_path: Path, content: bytes | str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return path


def test_non_utf8_file_is_refused_with_its_line(tmp_path):
    path = write(tmp_path, b"name: x\nrun:\n  stop_time: 1.0 # \xe9t\xe9\n")
    with pytest.raises(ScenarioError, match=r"not UTF-8 text \(byte \d+, line 3"):
        load_scenario(path)


def test_file_over_the_size_limit_is_refused_before_parsing(tmp_path):
    path = write(tmp_path, "# " + "x" * MAX_FILE_BYTES + "\n")
    with pytest.raises(ScenarioError, match=rf"larger than {MAX_FILE_BYTES} bytes"):
        load_scenario(path)


def test_duplicate_keys_are_refused_with_both_lines(tmp_path):
    path = write(tmp_path, "name: a\nsystem:\n  instances: {}\nrun:\n  stop_time: 1.0\n"
                           "  step_size: 0.008\n  stop_time: 2.0\n")
    with pytest.raises(ScenarioError, match=r"line 7, column 3: key 'stop_time' is given "
                                            r"twice \(first on line 5\)"):
        load_scenario(path)


def test_duplicate_keys_in_flow_mappings_are_refused(tmp_path):
    path = write(tmp_path, "run: {stop_time: 1.0, stop_time: 1.0}\n")
    with pytest.raises(ScenarioError, match=r"key 'stop_time' is given twice"):
        load_scenario(path)


@pytest.mark.parametrize("depth", [MAX_DEPTH + 1, 600, 5000])
def test_deep_nesting_is_refused(tmp_path, depth):
    path = write(tmp_path, "name: x\ndescription: " + "[" * depth + "]" * depth + "\n")
    with pytest.raises(ScenarioError, match=rf"nested deeper than {MAX_DEPTH} levels"):
        load_scenario(path)


def test_nesting_within_the_limit_reaches_the_schema(tmp_path):
    depth = MAX_DEPTH - 2
    path = write(tmp_path, "name: x\ndescription: " + "[" * depth + "]" * depth + "\n")
    with pytest.raises(ScenarioError, match=r"description: Input should be a valid string"):
        load_scenario(path)


def test_shipped_scenarios_still_load():
    root = Path(__file__).resolve().parents[3]
    files = sorted((root / "scenarios").glob("*.yaml")) + sorted((root / "campaigns").glob(
        "**/*.yaml"))
    assert files
    from orchestrator.schema import StrictLoader, read_yaml
    for f in files:
        assert read_yaml(f, ScenarioError) is not None, f
    assert issubclass(StrictLoader, __import__("yaml").SafeLoader)


# ---- FMU paths --------------------------------------------------------------------------------
@pytest.mark.parametrize("fmu", ["a\0b.fmu", "x" * 5000 + ".fmu", "loop/x.fmu", "~nobody_xq/a.fmu"])
def test_unusable_fmu_paths_are_problems_of_their_instance(tmp_path, fmu):
    os.symlink(tmp_path / "loop", tmp_path / "loop")
    s = parse_scenario(data(controller={"fmu": fmu}), "t.yaml")
    _, mds, problems = read_descriptions(s, tmp_path)
    assert mds["controller"] is None
    assert [p.path for p in problems if "controller" in p.path] == \
        ["system.instances.controller.fmu"]


# ---- output folder ------------------------------------------------------------------------------
@pytest.mark.parametrize("name, folder", [("..", "__"), (".", "_"), (".hidden", "_hidden"),
                                          ("a..b", "a..b"), ("ok-1_x.y", "ok-1_x.y")])
def test_scenario_names_become_one_safe_folder(name, folder):
    assert folder_name(name) == folder
    assert Path("results", folder_name(name)).resolve().parent == Path("results").resolve()


def test_output_guard(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    (tmp_path / "file").write_text("x")
    for out, pattern in [(Path("/"), "the root folder"), (Path.home(), "home folder"),
                         (tmp_path.parent, "a parent of the current folder"),
                         (Path("dangling"), "symbolic link to nothing"),
                         (Path("file/sub/deeper"), "is a file, not a folder")]:
        with pytest.raises(OutputError, match=pattern):
            guard_output(out)
    guard_output(tmp_path.parent, allow_any=True)   # the flag insists
    guard_output(Path("results/x"))                 # an ordinary folder is fine
    guard_output(Path("."))


# ---- declared ranges ----------------------------------------------------------------------------
def with_ranges() -> dict:
    """plant.delta_f in [-pi/2, pi/2] (as our plant declares it), controller.Ts >= 0, an
    Integer input in [0, 10]."""
    mds = with_integer_input()
    for md, name, lo, hi in ((mds["plant"], "delta_f", "-1.5707963267948966",
                              "1.5707963267948966"), (mds["controller"], "Ts", "0", None),
                             (mds["controller"], "mode_in", "0", "10")):
        v = next(v for v in md.modelVariables if v.name == name)
        v.min, v.max = lo, hi
    return mds


def test_values_outside_the_declared_min_max_are_refused_with_their_path():
    d = data(controller={"parameters": {"Ts": -0.008}, "inputs": {"mode_in": 11}})
    d["system"]["connections"] = [c for c in LOOP if c["to"] != "plant.delta_f"]
    d["system"]["instances"]["plant"]["inputs"] = {"delta_f": 10.0}
    d["run"]["events"] = [{"time": 0.5, "set": {"plant.delta_f": -1.6}}]
    problems = refused(d, with_ranges())
    assert sorted(problems) == sorted([
        "system.instances.controller.parameters.Ts: controller.Ts = -0.008 is outside its "
        "declared range: min = 0 in the modelDescription",
        "system.instances.controller.inputs.mode_in: controller.mode_in = 11 is outside its "
        "declared range: max = 10 in the modelDescription",
        "system.instances.plant.inputs.delta_f: plant.delta_f = 10.0 is outside its declared "
        "range: max = 1.5707963267948966 in the modelDescription",
        "run.events[0].set.plant.delta_f: plant.delta_f = -1.6 is outside its declared range: "
        "min = -1.5707963267948966 in the modelDescription"])


def test_values_on_the_declared_bounds_are_accepted():
    d = data(controller={"parameters": {"Ts": 0.0}, "inputs": {"mode_in": 10}})
    d["system"]["connections"] = [c for c in LOOP if c["to"] != "plant.delta_f"]
    d["system"]["instances"]["plant"]["inputs"] = {"delta_f": 1.5707963267948966}
    init = {a.ref.key: a.value for a in plan(d, with_ranges()).master.init}
    assert init["controller.Ts"] == 0.0 and init["controller.mode_in"] == 10
    assert init["plant.delta_f"] == 1.5707963267948966
