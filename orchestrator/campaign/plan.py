"""A checked campaign: the base scenario with overrides, the resolved targets, every run.

:func:`prepare_campaign` reads the campaign file, the base scenario and the FMUs'
modelDescriptions (no FMU code is run) and checks *every* run's scenario with the orchestrator's
own checks (:func:`orchestrator.checks.build_plan`), so a campaign that cannot run fails before
the first run, with the YAML paths of the campaign file. The plan's :attr:`CampaignPlan.digest`
identifies what the campaign computes (scenario, FMU contents, runs, collected outputs); a resumed
campaign must have the same digest.
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..checker import FMI_TYPES as _TYPES
from ..checks import build_plan
from ..errors import Problem, ScenarioError
from ..metrics import METRIC_KEYS
from ..plan import convert_value
from ..resolve import override_dir, read_descriptions
from ..schema import file_stem, parse_scenario, read_yaml, suggest
from .design import RunPoint, Target, apply_target, expand, merge, parse_target, \
    run_document
from .errors import CampaignError
from .schema import Campaign, load_campaign

#: Keys of ``summary.json`` a metric name without a dot may name (``metrics.<key>`` first).
SUMMARY_METRICS = METRIC_KEYS
SUMMARY_TOP = ("scenario", "completed", "final_time_s")
#: Failing runs reported in detail when the runs do not pass the scenario checks.
MAX_RUN_REPORTS = 3


@dataclass(frozen=True)
class CampaignPlan:
    """Everything needed to run a campaign.

    Attributes
    ----------
    name, source : str
        Campaign name and file.
    campaign : Campaign
        The validated file.
    base_path : Path
        The base scenario file.
    base_doc : dict
        Base scenario document with the overrides merged, absolute FMU paths, no
        ``run.output``; each run's scenario is this plus the run's values.
    targets : dict of str to tuple of Target
        Factor name -> its resolved targets.
    runs : tuple of RunPoint
        In design (= run id) order.
    steps : int
        Base steps of one run.
    fmu_sha256 : dict of str to str
        FMU file -> SHA-256 of its content.
    parts : dict of str to str
        Digests of ``scenario``, ``runs`` and ``outputs`` (they say what differs on resume).
    """

    name: str
    source: str
    campaign: Campaign
    base_path: Path
    base_doc: dict[str, Any]
    targets: dict[str, tuple[Target, ...]]
    runs: tuple[RunPoint, ...]
    steps: int
    fmu_sha256: dict[str, str]
    parts: dict[str, str] = field(default_factory=dict)

    @property
    def digest(self) -> str:
        """SHA-256 identifying the campaign's results (see the module docstring)."""
        return _sha(self.parts)

    @property
    def factors(self) -> tuple[str, ...]:
        return tuple(self.campaign.vary)

    @property
    def metrics(self) -> tuple[str, ...]:
        return tuple(self.campaign.metrics)

    def document(self, point: RunPoint) -> dict[str, Any]:
        """The scenario document of one run (its name is ``<campaign>.<run id>``)."""
        return run_document(self.base_doc, self.targets, point, f"{self.name}.{point.run_id}")


def _sha(obj: Any) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's content."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _base_document(campaign: Campaign, base_path: Path, source: str
                   ) -> tuple[dict[str, Any], Any]:
    """Base scenario document with the overrides merged, and its validated Scenario."""
    data = read_yaml(base_path, ScenarioError)
    name = file_stem(base_path, "scenario")
    parse_scenario(data, str(base_path), default_name=name)  # the base alone: its own messages
    doc = merge(data, campaign.overrides)
    try:
        spec = parse_scenario(doc, str(base_path), default_name=name)
    except ScenarioError as exc:
        raise CampaignError(source, [Problem(f"overrides.{p.path}" if p.path else "overrides",
                                             p.message) for p in exc.problems]) from None
    return doc, spec


def _values_of(factor: Any) -> tuple[str, list[Any]]:
    """(YAML key, the values to type-check) of a factor; random numbers are checked as 0.0."""
    if factor.values is not None:
        return "values", list(factor.values)
    if factor.choice is not None:
        return "choice", list(factor.choice)
    return factor.kind, [0.0]


def _check_target(path: str, t: Target, factor: Any, var: Any, doc: dict[str, Any]
                  ) -> list[Problem]:
    """Causality, event and value-type problems of one resolved target."""
    if t.event is None and var.causality not in ("parameter", "input"):
        return [Problem(path, f"{t.key} has causality {var.causality}; a factor sets a "
                              "parameter, an input's start value or an event's value")]
    if t.event is not None:
        try:
            apply_target(copy.deepcopy(doc), t, 0.0)
        except ValueError as exc:
            return [Problem(path, str(exc))]
    vtype = _TYPES.get(var.type)
    if vtype is None:
        return [Problem(path, f"{t.key} has type {var.type}, which cannot be set")]
    key, values = _values_of(factor)
    problems = []
    for j, value in enumerate(values):
        try:
            convert_value(vtype, value)
        except ValueError as exc:
            where = f"{path.rsplit('.target', 1)[0]}.{key}" + (f"[{j}]" if key in ("values",
                                                                                  "choice")
                                                                else "")
            problems.append(Problem(where, f"{t.key} {exc}"))
    return problems


def _resolve_targets(campaign: Campaign, spec: Any, mds: dict[str, Any], doc: dict[str, Any]
                     ) -> tuple[dict[str, tuple[Target, ...]], list[Problem]]:
    """Check each target against the scenario, its variables and the factor's values."""
    out: dict[str, tuple[Target, ...]] = {}
    problems: list[Problem] = []
    instances = spec.system.instances
    for name, factor in campaign.vary.items():
        resolved = []
        for i, text in enumerate(factor.targets):
            path = f"vary.{name}.target" + (f"[{i}]" if not isinstance(factor.target, str)
                                            else "")
            t = parse_target(text)
            if t.instance not in instances:
                problems.append(Problem(path, f"the base scenario has no instance "
                                              f"'{t.instance}'{suggest(t.instance, instances)}"))
                continue
            table = {v.name: v for v in mds[t.instance].modelVariables}
            var = table.get(t.variable)
            if var is None:
                problems.append(Problem(path, f"{t.instance} has no variable '{t.variable}'"
                                              f"{suggest(t.variable, table)}"))
                continue
            found = _check_target(path, t, factor, var, doc)
            problems.extend(p for p in found if p not in problems)
            section = "inputs" if var.causality == "input" else "parameters"
            resolved.append(Target(text, t.instance, t.variable, t.event, section))
        out[name] = tuple(resolved)
    return out, problems


def _metric_problems(campaign: Campaign) -> list[Problem]:
    problems = []
    for i, name in enumerate(campaign.metrics):
        if "." not in name and name not in SUMMARY_METRICS + SUMMARY_TOP:
            problems.append(Problem(f"metrics[{i}]", f"unknown metric '{name}'"
                                    f"{suggest(name, SUMMARY_METRICS + SUMMARY_TOP)}; a dotted "
                                    "name is a path into summary.json (e.g. run.steps_done)"))
    return problems


def _factor_of(plan_targets: dict[str, tuple[Target, ...]], problem: Problem) -> str | None:
    """The factor whose target a scenario problem's path points at, if any."""
    for name, targets in plan_targets.items():
        for t in targets:
            if t.event is None and problem.path == \
                    f"system.instances.{t.instance}.{t.section}.{t.variable}":
                return name
            if t.event is not None and problem.path.startswith("run.events") and \
                    problem.path.endswith(f".set.{t.key}"):
                return name
    return None


def _check_runs(plan: CampaignPlan, paths: dict[str, Path], mds: dict[str, Any]
                ) -> tuple[int, list[Problem]]:
    """Run the orchestrator's checks on every run; return (steps of a run, problems).

    A problem met by several runs is reported once, with the runs that meet it.
    """
    found: dict[tuple[str, str], list[str]] = {}
    steps = 0
    for point in plan.runs:
        try:
            spec = parse_scenario(plan.document(point), point.run_id)
            steps = build_plan(spec, point.run_id, paths, mds).master.n_steps
            continue
        except ValueError as exc:          # ScenarioError is a ValueError too
            problems = exc.problems if isinstance(exc, ScenarioError) else [Problem("", str(exc))]
        for p in problems:
            factor = _factor_of(plan.targets, p)
            where = f"vary.{factor}" if factor else "overrides"
            found.setdefault((where, str(p)), []).append(point.run_id)
    out = []
    for (where, text), runs in found.items():
        shown = ", ".join(runs[:MAX_RUN_REPORTS])
        more = f" and {len(runs) - MAX_RUN_REPORTS} more" if len(runs) > MAX_RUN_REPORTS else ""
        first = next(p for p in plan.runs if p.run_id == runs[0])
        values = ", ".join(f"{k}={v!r}" for k, v in first.values.items())
        out.append(Problem(where, f"{text} (run {shown}{more}; {runs[0]}: {values})"))
    return steps, out


def prepare_campaign(path: str | Path, fmu_dir: str | Path | None = None) -> CampaignPlan:
    """Load and check a campaign against its base scenario and FMUs (no FMU code is run).

    Parameters
    ----------
    path : str or Path
        Campaign YAML file.
    fmu_dir : str or Path, optional
        FMU override folder (else ``$SCV_FMU_DIR``), as for a scenario run.

    Raises
    ------
    CampaignError
        Problems of the campaign file, of the overrides, of the targets or of any run.
    ScenarioError
        The base scenario itself is invalid or its FMUs cannot be read.
    """
    path = Path(path)
    source = str(path)
    campaign = load_campaign(path)
    base_path = (path.parent / campaign.base).resolve()
    if not base_path.is_file():
        raise CampaignError(source, [Problem("base", f"base scenario not found: {base_path} "
                                                     "(relative to the campaign's folder)")])
    doc, spec = _base_document(campaign, base_path, source)
    paths, mds, load_problems = read_descriptions(spec, base_path.parent, override_dir(fmu_dir))
    if load_problems:
        raise ScenarioError(str(base_path), load_problems)
    targets, problems = _resolve_targets(campaign, spec, mds, doc)
    problems += _metric_problems(campaign)
    if problems:
        raise CampaignError(source, problems)
    for inst, fmu_path in paths.items():
        doc["system"]["instances"][inst]["fmu"] = str(fmu_path)
    doc.get("run", {}).pop("output", None)
    hashes = {str(p): file_sha256(p) for p in sorted(set(paths.values()))}
    plan = CampaignPlan(campaign.name, source, campaign, base_path, doc, targets,
                        tuple(expand(campaign)), 0, hashes)
    steps, problems = _check_runs(plan, paths, mds)
    if problems:
        raise CampaignError(source, problems)
    scenario = json.loads(json.dumps(doc))
    scenario.pop("name", None)
    for inst in scenario["system"]["instances"].values():
        inst["fmu"] = {"file": Path(inst["fmu"]).name, "sha256": hashes[inst["fmu"]]}
    c = campaign
    parts = {
        "scenario": _sha(scenario),
        "runs": _sha({"targets": {n: [t.text for t in ts] for n, ts in targets.items()},
                      "runs": [[p.run_id, p.values] for p in plan.runs]}),
        "outputs": _sha({"metrics": c.metrics, "trace": c.trace.model_dump(),
                         "keep_runs": c.keep_runs, "run_plots": c.run_plots}),
    }
    return replace(plan, steps=steps, parts=parts)
