"""Seeded fuzz of the scenario checks (issue 16): mutations of a shipped scenario either are
refused as a ScenarioError whose every problem names a YAML path, or are accepted as a plan
the master can run — never any other exception (the CLI's exit 1, "internal error").

In process and fast: the modelDescriptions are the handmade ones of interfaces.md, so no FMU
is read; a few hundred mutations of the parsed data and of the file's text.
"""

from __future__ import annotations

import copy
import math
import random
from pathlib import Path
from typing import Any

import pytest
import yaml
from orch_testkit import controller_md, plant_md

from orchestrator.checks import MAX_STEPS, build_plan
from orchestrator.errors import ScenarioError
from orchestrator.plan import INT32_MAX, INT32_MIN
from orchestrator.schema import load_scenario, parse_scenario

SHIPPED = Path(__file__).resolve().parents[3] / "scenarios" / "paper_nominal.yaml"
MDS = {"controller": controller_md(), "plant": plant_md()}

HOSTILE: list[Any] = [
    float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 5e-324, 0, -1, 0.0, 1e-9, 1e300,
    10**400, 2**31, -2**31 - 1, 4294967299, 2**63, True, False, None, "", "x" * 500, "..",
    "a\0b", "8e-3", "controller.z_ref", "plant.nope", "nope", [], {}, [1, 2], {"a": {"b": 1}},
    [[[[[]]]]], "\udcff".encode("utf-8", "surrogateescape").decode("latin-1"),
]


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every location in the nested data (mapping keys and list indices)."""
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for key, value in node.items():
            out += _paths(value, (*prefix, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            out += _paths(value, (*prefix, i))
    return out


def _parent(data: Any, path: tuple) -> Any:
    for part in path[:-1]:
        data = data[part]
    return data


def mutate(data: dict, rng: random.Random) -> dict:
    """One to three random edits: replace a value, delete a key, add a key, duplicate an
    entry of a list."""
    data = copy.deepcopy(data)
    for _ in range(rng.randint(1, 3)):
        paths = _paths(data)
        if not paths:
            break
        path = rng.choice(paths)
        parent, leaf = _parent(data, path), path[-1]
        action = rng.random()
        if action < 0.65:
            parent[leaf] = copy.deepcopy(rng.choice(HOSTILE))
        elif action < 0.8 and isinstance(parent, dict):
            del parent[leaf]
        elif action < 0.9 and isinstance(parent, dict):
            parent[rng.choice(["extra", "stop_time", "k_Rc", "Ts", "z_ref", 7])] = \
                copy.deepcopy(rng.choice(HOSTILE))
        elif isinstance(parent, list):
            parent.append(copy.deepcopy(parent[leaf]))
    return data


def check(data: Any) -> str:
    """``"refused"`` or ``"accepted"``; fails the test on anything else."""
    try:
        scenario = parse_scenario(data, "fuzz.yaml")
        names = list(scenario.system.instances)
        plan = build_plan(scenario, "fuzz.yaml", {n: Path(f"/x/{n}.fmu") for n in names},
                          {n: MDS.get(n) for n in names})
    except ScenarioError as exc:
        assert exc.problems, "a ScenarioError without problems"
        for problem in exc.problems:
            assert problem.message, problem
            assert problem.path or exc.problems == [problem], problem   # only file-level ones
        return "refused"
    cfg = plan.master
    assert 1 <= cfg.n_steps <= MAX_STEPS
    assert math.isfinite(cfg.step_size) and cfg.step_size > 0
    assert math.isfinite(cfg.stop_time) and cfg.stop_time > cfg.start_time
    assert all(0 <= e.step < cfg.n_steps for e in cfg.events)
    for a in (*cfg.pre_init, *cfg.init, *(x for e in cfg.events for x in e.assignments)):
        if a.ref.type == "Real":
            assert isinstance(a.value, float) and math.isfinite(a.value), a
        elif a.ref.type == "Integer":
            assert INT32_MIN <= a.value <= INT32_MAX, a
    return "accepted"


@pytest.mark.parametrize("seed", range(4))
def test_mutated_scenarios_are_refused_with_a_path_or_run(seed):
    base = yaml.safe_load(SHIPPED.read_text())
    rng = random.Random(seed)
    outcomes = [check(mutate(base, rng)) for _ in range(100)]
    assert check(base) == "accepted"
    assert outcomes.count("refused") > 0                 # the mutations do bite


@pytest.mark.parametrize("seed", range(2))
def test_mutated_scenario_text_is_refused_with_a_path_or_run(seed, tmp_path):
    """Byte-level edits of the file (duplicated lines, deleted characters, stray bytes)."""
    text = SHIPPED.read_bytes()
    rng = random.Random(1000 + seed)
    seen = set()
    for i in range(50):
        lines = text.splitlines(keepends=True)
        for _ in range(rng.randint(1, 3)):
            j = rng.randrange(len(lines))
            edit = rng.random()
            if edit < 0.3:
                lines.insert(j, lines[rng.randrange(len(lines))])      # a duplicate key, often
            elif edit < 0.6 and lines[j]:
                k = rng.randrange(len(lines[j]))
                lines[j] = lines[j][:k] + lines[j][k + 1:]
            elif edit < 0.8:
                lines[j] = bytes([rng.randrange(256)]) + lines[j]
            else:
                lines[j] = b"  " * rng.randint(1, 40) + lines[j]
        path = tmp_path / f"m{i}.yaml"
        path.write_bytes(b"".join(lines))
        try:
            scenario = load_scenario(path)
        except ScenarioError as exc:
            assert exc.problems and all(p.message for p in exc.problems)
            seen.add("refused")
            continue
        seen.add(check(scenario.model_dump(by_alias=True)))
    assert "refused" in seen
