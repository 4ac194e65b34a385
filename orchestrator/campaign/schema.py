"""Campaign file schema (pydantic v2, unknown keys refused, every problem with its YAML path).

A campaign names a base scenario, optional fixed ``overrides`` merged into it, the varied
quantities (``vary``: grid factors and random factors), the metrics to collect from each run's
``summary.json``, what to keep, the report and the executor. This module only checks the shape
of the file; :mod:`orchestrator.campaign.plan` then checks it against the base scenario and the
FMUs. See ``docs/campaigns.md`` for the format with an example.
"""

from __future__ import annotations

import math
import re
from functools import partial
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, \
    model_validator

from ..errors import Problem
from ..schema import (ScalarValue, VariableValue, _keys_at, file_stem, problem_from_error,
                      read_yaml, suggest)
from .errors import CampaignError

Number = Annotated[float, Field(strict=True, allow_inf_nan=False)]
PositiveNumber = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0)]

#: ``instance.variable`` (a parameter or an input start value), or an event's value:
#: ``events[i].instance.variable`` / ``events[*].instance.variable`` (every event setting it).
TARGET_RE = re.compile(r"^(?:events\[(?P<event>\d+|\*)\]\.)?(?P<instance>[A-Za-z_]\w*)\."
                       r"(?P<variable>\S+)$")
#: Metrics collected when the campaign names none (keys of ``summary.json``; see
#: :func:`orchestrator.campaign.execute.summary_value` for how a name is looked up).
DEFAULT_METRICS = ("settling_time_s", "overshoot_percent", "peak_abs_delta_f_deg",
                   "peak_abs_delta_c_deg", "last_contact_time_s", "fallback_count",
                   "final_time_s")
#: Columns of the results table that are not factors or metrics.
FIXED_COLUMNS = ("run_id", "status", "failure_kind", "failure")


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Linspace(_Section):
    """``num`` evenly spaced grid values from ``start`` to ``stop`` (both included)."""

    start: Number
    stop: Number
    num: Annotated[int, Field(strict=True, ge=1)]


class Uniform(_Section):
    """Random values, uniform in [low, high)."""

    low: Number
    high: Number

    @model_validator(mode="after")
    def _ordered(self) -> Uniform:
        if not self.high > self.low:
            raise ValueError(f"high ({self.high:g}) must be greater than low ({self.low:g})")
        return self


class Normal(_Section):
    """Random values, normal with ``mean`` and standard deviation ``std``."""

    mean: Number
    std: PositiveNumber


#: The keys of a factor that say where its values come from: grid, then random.
GRID_KINDS = ("values", "linspace")
RANDOM_KINDS = ("uniform", "normal", "choice")


class Factor(_Section):
    """One varied quantity: where it goes and which values it takes."""

    target: str | list[str]
    """``instance.variable`` or ``events[i].instance.variable``; a list sets every target to
    the same value (e.g. ``[plant.V, controller.V]``)."""
    values: list[VariableValue] | None = None
    """Grid: these values."""
    linspace: Linspace | None = None
    """Grid: evenly spaced values."""
    uniform: Uniform | None = None
    """Random: uniform draws."""
    normal: Normal | None = None
    """Random: normal draws."""
    choice: list[VariableValue] | None = None
    """Random: draws among these values (equally likely)."""

    @field_validator("values", "choice")
    @classmethod
    def _scalars(cls, values: list[Any] | None) -> list[ScalarValue] | None:
        if values is None:
            return None
        if not values:
            raise ValueError("give at least one value")
        return values                       # each checked by VariableValue (path: [i])

    @field_validator("target")
    @classmethod
    def _targets(cls, target: str | list[str]) -> str | list[str]:
        items = [target] if isinstance(target, str) else target
        if not items:
            raise ValueError("give at least one target")
        for item in items:
            if not TARGET_RE.match(item):
                raise ValueError(f"'{item}' is not a target: write instance.variable or "
                                 "events[i].instance.variable")
        return target

    @model_validator(mode="after")
    def _one_kind(self) -> Factor:
        given = [k for k in GRID_KINDS + RANDOM_KINDS if getattr(self, k) is not None]
        if len(given) != 1:
            what = f"got {', '.join(given)}" if given else "got none"
            raise ValueError("give exactly one of values, linspace (grid) or uniform, normal, "
                             f"choice (random); {what}")
        return self

    @property
    def kind(self) -> str:
        """``values``, ``linspace``, ``uniform``, ``normal`` or ``choice``."""
        return next(k for k in GRID_KINDS + RANDOM_KINDS if getattr(self, k) is not None)

    @property
    def is_random(self) -> bool:
        return self.kind in RANDOM_KINDS

    @property
    def targets(self) -> tuple[str, ...]:
        return (self.target,) if isinstance(self.target, str) else tuple(self.target)


class TraceSpec(_Section):
    """The decimated copy of each run's time series kept for the envelope plot."""

    signals: list[str] | None = None
    """``instance.variable`` columns of ``result.csv``; default: the depth and the reference
    signals the run's summary used."""
    max_points: Annotated[int, Field(strict=True, ge=2)] = 501
    """At most this many points per run (every n-th row plus the last)."""


class ReportSpec(_Section):
    """What the aggregate report shows."""

    percentiles: list[Annotated[float, Field(strict=True, ge=0.0, le=100.0)]] = \
        [5.0, 25.0, 50.0, 75.0, 95.0]
    failure_map: list[str] | None = Field(default=None, min_length=1, max_length=2)
    """One or two factor names for the failure map; default: the first two factors."""


class ExecutorSpec(_Section):
    """Where the runs execute (the command line overrides these)."""

    kind: Literal["local", "dask"] = "local"
    workers: Annotated[int, Field(strict=True, ge=1)] | None = None
    """Runs at a time (local) or workers of the Dask LocalCluster; default: the CPU count."""
    scheduler: str | None = None
    """Dask: address of an existing scheduler (default: start a LocalCluster)."""
    timeout_s: PositiveNumber | None = None
    """Wall-time limit of one run; a run over it is killed and recorded as failed."""


class Campaign(_Section):
    """A complete campaign file."""

    name: str | None = Field(default=None, pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    base: str
    """Base scenario file, relative to the campaign file's folder."""
    overrides: dict[str, Any] = {}
    """Merged into the base scenario before the factors: mappings are merged key by key,
    anything else (numbers, lists) is replaced."""
    vary: dict[str, Factor] = Field(min_length=1)
    """Factor name (a column of the results) -> factor, in column order."""
    samples: Annotated[int, Field(strict=True, ge=1)] | None = None
    """Number of random draws (required with random factors; crossed with the grid)."""
    seed: Annotated[int, Field(strict=True, ge=0)] | None = None
    """Seed of the random draws (required with random factors)."""
    metrics: list[str] = list(DEFAULT_METRICS)
    """``summary.json`` keys collected per run (``name`` -> ``metrics.name`` or the top-level
    key; a dotted name is a path, e.g. ``run.steps_done``)."""
    keep_runs: bool = False
    """Keep each run's folder (scenario.yaml, result.csv, summary.json, logs) in ``runs/``."""
    run_plots: bool = False
    """Write each run's fig1/fig2 plots (only useful with ``keep_runs``)."""
    trace: TraceSpec = TraceSpec()
    report: ReportSpec = ReportSpec()
    executor: ExecutorSpec = ExecutorSpec()

    @property
    def random_factors(self) -> list[str]:
        return [n for n, f in self.vary.items() if f.is_random]


#: Most runs of one campaign (the design is expanded in memory before anything runs).
MAX_RUNS = 100_000


def _count(n: int) -> str:
    return str(n) if n < 10**15 else f"about 10^{len(str(n)) - 1}" if n.bit_length() < 10000 \
        else "too many"


def semantic_problems(c: Campaign) -> list[Problem]:
    """Rules across keys that the field types cannot express."""
    problems: list[Problem] = []
    random = c.random_factors
    for key in ("samples", "seed"):
        if random and getattr(c, key) is None:
            problems.append(Problem(key, f"required with random factors ({', '.join(random)})"))
        if not random and getattr(c, key) is not None:
            problems.append(Problem(key, "only used with random factors (uniform, normal, "
                                         "choice); the grid needs none"))
    for name in c.vary:
        if not re.match(r"^[A-Za-z_][\w.]*$", name):
            problems.append(Problem(f"vary.{name}", f"factor name '{name}' must start with a "
                                                    "letter (letters, digits, _ and .)"))
        if name in FIXED_COLUMNS or name in c.metrics:
            problems.append(Problem(f"vary.{name}", f"factor name '{name}' is also a column of "
                                                    "the results (fixed column or metric)"))
    runs = math.prod(len(f.values) if f.values is not None else f.linspace.num
                     for f in c.vary.values() if not f.is_random and (f.values is not None or
                                                                      f.linspace is not None))
    runs *= (c.samples or 1) if random else 1
    if runs > MAX_RUNS:
        problems.append(Problem("samples" if random and c.samples and c.samples > MAX_RUNS
                                else "vary",
                                f"the campaign has {_count(runs)} runs, more than the limit of "
                                f"{MAX_RUNS}; split it or use fewer values"))
    if len(set(c.metrics)) != len(c.metrics):
        problems.append(Problem("metrics", "a metric is listed twice"))
    for i, name in enumerate(c.report.failure_map or []):
        if name not in c.vary:
            problems.append(Problem(f"report.failure_map[{i}]", f"unknown factor '{name}'"
                                                                f"{suggest(name, c.vary)}"))
    if c.executor.scheduler and c.executor.kind != "dask":
        problems.append(Problem("executor.scheduler", "a scheduler address needs kind: dask"))
    return problems


_UNION_BRANCHES = ("str", "list[str]")
"""pydantic location parts naming a union branch (not YAML keys)."""


def parse_campaign(data: Any, source: str, default_name: str = "campaign") -> Campaign:
    """Validate parsed YAML against the schema; raises CampaignError with every problem."""
    if not isinstance(data, dict):
        kind = "empty" if data is None else f"a {type(data).__name__}"
        raise CampaignError(source, [Problem("", f"the file is {kind}, expected a mapping with "
                                                 "keys 'base' and 'vary'")])
    try:
        campaign = Campaign.model_validate(data)
    except ValidationError as exc:
        problems = list(dict.fromkeys(problem_from_error(e, partial(_keys_at, root=Campaign), _UNION_BRANCHES) for e in exc.errors()))
        raise CampaignError(source, problems) from None
    problems = semantic_problems(campaign)
    if problems:
        raise CampaignError(source, problems)
    if campaign.name is None:
        campaign = campaign.model_copy(update={"name": default_name})
    return campaign


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign YAML file (shape only; no scenario or FMU is read)."""
    path = Path(path)
    return parse_campaign(read_yaml(path, CampaignError), str(path),
                          default_name=file_stem(path, "campaign"))
