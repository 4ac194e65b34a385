"""The runs of a campaign (pure functions: no file, no FMU).

Design: the grid factors (``values``, ``linspace``) are crossed in declaration order (the first
factor varies slowest); with random factors (``uniform``, ``normal``, ``choice``) each grid point
is combined with the same ``samples`` random draws (common random numbers, so grid points are
compared on equal draws). Each random factor draws from its own stream, seeded by the campaign
``seed`` and a hash of the factor's name: adding, removing or reordering another factor leaves
its draws unchanged. Run ids are ``run0000``, ``run0001``, ... in this order, so sorting by run id
gives the design order.

A run's values are applied to a scenario *document* (the parsed YAML mapping, before the schema)
by :func:`apply_target`; fixed ``overrides`` by :func:`merge`.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..schema import ScalarValue
from .schema import TARGET_RE, Campaign, Factor


@dataclass(frozen=True)
class RunPoint:
    """One run of the design.

    Attributes
    ----------
    run_id : str
        ``run0000``, ... (zero-padded to at least 4 digits; sorts in design order).
    values : dict of str to scalar
        Factor name -> value, in the order of ``vary``.
    """

    run_id: str
    values: dict[str, ScalarValue]


@dataclass(frozen=True)
class Target:
    """Where a factor's value goes in the scenario document.

    Attributes
    ----------
    text : str
        As written in the campaign.
    instance, variable : str
        ``instance.variable`` of the FMU variable.
    event : int, str or None
        None: a start value (``system.instances.<instance>.parameters`` or ``.inputs``);
        an int: ``run.events[event].set``; ``"*"``: every event that sets the variable.
    section : str
        ``parameters`` or ``inputs`` (start values; chosen from the variable's causality).
    """

    text: str
    instance: str
    variable: str
    event: int | str | None = None
    section: str = "parameters"

    @property
    def key(self) -> str:
        return f"{self.instance}.{self.variable}"


def parse_target(text: str) -> Target:
    """Split a target string (already matched by the schema)."""
    m = TARGET_RE.match(text)
    if m is None:
        raise ValueError(f"'{text}' is not a target")
    event = m["event"]
    return Target(text, m["instance"], m["variable"],
                  None if event is None else (event if event == "*" else int(event)))


def grid_values(factor: Factor) -> list[ScalarValue]:
    """The values of a grid factor."""
    if factor.values is not None:
        return list(factor.values)
    assert factor.linspace is not None
    ls = factor.linspace
    return [float(v) for v in np.linspace(ls.start, ls.stop, ls.num)]


def _stream(seed: int, name: str) -> np.random.Generator:
    """The random stream of one factor: seeded by (seed, 64-bit hash of the factor name)."""
    digest = int.from_bytes(hashlib.sha256(name.encode("utf-8")).digest()[:8], "little")
    return np.random.default_rng([seed, digest])


def draw(factor: Factor, name: str, seed: int, samples: int) -> list[ScalarValue]:
    """``samples`` random values of a random factor (reproducible from seed and name)."""
    rng = _stream(seed, name)
    if factor.uniform is not None:
        return [float(v) for v in rng.uniform(factor.uniform.low, factor.uniform.high, samples)]
    if factor.normal is not None:
        return [float(v) for v in rng.normal(factor.normal.mean, factor.normal.std, samples)]
    assert factor.choice is not None
    return [factor.choice[int(i)] for i in rng.integers(0, len(factor.choice), samples)]


def expand(campaign: Campaign) -> list[RunPoint]:
    """Every run of the campaign, in design order (see the module docstring)."""
    grid = {n: grid_values(f) for n, f in campaign.vary.items() if not f.is_random}
    random = {n: draw(f, n, campaign.seed or 0, campaign.samples or 1)
              for n, f in campaign.vary.items() if f.is_random}
    n_draws = campaign.samples if random else 1
    points: list[dict[str, ScalarValue]] = []
    for combo in itertools.product(*grid.values()):
        for i in range(n_draws or 1):
            values = dict(zip(grid, combo))
            values.update({n: v[i] for n, v in random.items()})
            points.append({n: values[n] for n in campaign.vary})
    width = max(4, len(str(len(points) - 1)))
    return [RunPoint(f"run{i:0{width}d}", p) for i, p in enumerate(points)]


def merge(base: Any, overrides: Any) -> Any:
    """Deep merge: mappings key by key (recursively), anything else replaced (a new object)."""
    if isinstance(base, dict) and isinstance(overrides, dict):
        out = dict(base)
        for key, value in overrides.items():
            out[key] = merge(base[key], value) if key in base else copy.deepcopy(value)
        return out
    return copy.deepcopy(overrides)


def apply_target(doc: dict[str, Any], target: Target, value: ScalarValue) -> None:
    """Set ``value`` at ``target`` in a scenario document (in place).

    Raises
    ------
    ValueError
        The target does not fit the document (unknown instance, event index out of range, an
        event that does not set the variable); the message says what the scenario has.
    """
    if target.event is None:
        instances = doc.get("system", {}).get("instances", {})
        if target.instance not in instances:
            raise ValueError(f"the scenario has no instance '{target.instance}'")
        inst = instances[target.instance]
        inst.setdefault(target.section, {})
        inst[target.section][target.variable] = value
        return
    events = doc.get("run", {}).get("events", [])
    if target.event == "*":
        hits = [e for e in events if target.key in e.get("set", {})]
        if not hits:
            raise ValueError(f"no event of run.events sets {target.key}")
    else:
        index = int(target.event)
        if not 0 <= index < len(events):
            raise ValueError(f"run.events has {len(events)} events; there is no events[{index}]")
        hits = [events[index]]
        if target.key not in hits[0].get("set", {}):
            sets = ", ".join(hits[0].get("set", {})) or "nothing"
            raise ValueError(f"run.events[{index}] does not set {target.key} (it sets {sets})")
    for event in hits:
        event["set"][target.key] = value


def run_document(base: dict[str, Any], targets: dict[str, tuple[Target, ...]],
                 point: RunPoint, name: str) -> dict[str, Any]:
    """The scenario document of one run: ``base`` with the run's values applied."""
    doc = copy.deepcopy(base)
    doc["name"] = name
    for factor, value in point.values.items():
        for target in targets[factor]:
            apply_target(doc, target, value)
    return doc
