"""Runtime checks: FMI calls on a loaded binary, each scenario in a fresh interpreter.

The scenarios live in ``runtime_scenarios.py`` (run in the subprocess); the functions here read their
plain-data answers and decide. A crashed subprocess (segfault, abort, timeout) is a failed check
whose reason is the exit status and the last lines of its output. Scenario answers are cached per
(FMU, scenario) in this process, so checks that read the same run do not repeat it.
"""
from __future__ import annotations

import json
import math
import subprocess
import tempfile
from functools import lru_cache
from pathlib import Path

from conformance_support import harness_code
from harness import ILLEGAL, NEEDS
from levels import Check, Level, failed, from_problems, passed, skipped
from support import run_python

R, REC, H = Level.required, Level.recommended, Level.house
NAMES = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal"}


class ScenarioFailed(Exception):
    """The scenario's interpreter died or raised: the reason is the check's failure."""


@lru_cache(maxsize=256)
def _scenario(name: str, fmu: str, *args: str):
    code = harness_code("from runtime_scenarios import SCENARIOS\nemit(SCENARIOS[sys.argv[1]](*sys.argv[2:]))")
    try:
        proc = run_python(code, name, fmu, *args, timeout=600)
    except subprocess.TimeoutExpired:
        raise ScenarioFailed(f"scenario '{name}' did not finish within 600 s") from None
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or proc.stdout.strip().splitlines() or [""])[-3:]
        how = f"signal {-proc.returncode}" if proc.returncode < 0 else f"exit status {proc.returncode}"
        raise ScenarioFailed(f"scenario '{name}' died ({how}): {' | '.join(tail)}")
    lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    return json.loads(lines[-1])


def scenario(name: str, fmu, *args: str):
    return _scenario(name, str(fmu.path), *args)


def guarded(run):
    """Turn a dead scenario into a failed result with its reason."""
    def wrapper(fmu):
        try:
            return run(fmu)
        except ScenarioFailed as exc:
            return failed(str(exc))
    wrapper.__name__ = run.__name__
    return wrapper


def _status(code) -> str:
    return NAMES.get(code, str(code))


@guarded
def instantiate(fmu):
    out = scenario("instantiate", fmu)
    if not out["own"]:
        said = "; ".join(m[2] for m in out["own_messages"]) or "nothing logged"
        return failed(f"fmi2Instantiate with the modelDescription's guid returned NULL ({said})")
    return passed()


@guarded
def wrong_guid_refused(fmu):
    out = scenario("instantiate", fmu)
    if not out["own"]:
        return skipped("fmi2Instantiate fails even with the right guid (md.instantiate)")
    if out["wrong"]:
        return failed("fmi2Instantiate accepted a guid that is not the modelDescription's")
    return passed()


@guarded
def legal_sequence(fmu):
    out = scenario("legal", fmu)
    bad = [f"{call} answered {_status(status)}" for call, status in out["calls"] if status > 1]
    logged = [f"logged {_status(m[0])}: {m[2]}" for m in out["errors"]]
    return from_problems(bad + logged, f"{len(out['calls'])} calls answered fmi2OK/fmi2Warning")


@guarded
def finite_outputs_when_ok(fmu):
    out = scenario("legal", fmu)
    if not any(row["status"] == 0 for row in out["rows"]):
        return skipped("no doStep answered fmi2OK (see run.legal_sequence)")
    bad = []
    for row in out["rows"]:
        if row["status"] != 0:
            continue
        for name, value in row["outputs"].items():
            if value is None or not math.isfinite(value):
                bad.append(f"output {name} = {value} after doStep {row['step']} answered fmi2OK")
    return from_problems(bad)


@guarded
def reset_reproduces(fmu):
    out = scenario("reset", fmu)
    if out["reset"] > 1 or any(s > 1 for s in out["init"]):
        return failed(f"fmi2Reset answered {_status(out['reset'])}, re-initialisation {out['init']}")
    if out["again"] != out["first"]:
        return failed(f"after fmi2Reset the same inputs gave other outputs: {out['first'][-1]} then {out['again'][-1]}")
    return passed()


@guarded
def two_instances(fmu):
    if fmu.flag("canBeInstantiatedOnlyOncePerProcess"):
        return skipped("canBeInstantiatedOnlyOncePerProcess is true")
    out = scenario("two_instances", fmu)
    problems = [f"instance {k} interleaved differs from one alone" for k, rows in (("a", out["a"]), ("b", out["b"]))
                if rows != out["alone"][0 if k == "a" else 1]]
    return from_problems(problems)


@guarded
def reinstantiate(fmu):
    runs = scenario("reinstantiate", fmu)
    return from_problems(["a freed and re-instantiated FMU ran differently"] if runs[1:] != [runs[0]] * 2 else [])


@guarded
def get_set_state(fmu):
    if not fmu.flag("canGetAndSetFMUstate"):
        return skipped("canGetAndSetFMUstate is false (absent means false)")
    out = scenario("get_set_state", fmu)
    if out["set_status"] > 1:
        return failed(f"fmi2SetFMUstate of a state just taken answered {_status(out['set_status'])}")
    if out["again"] != out["first"]:
        return failed(f"the replay from the restored state differs: {out['first'][-1]} then {out['again'][-1]}")
    return passed()


@guarded
def serialized_state(fmu):
    if not (fmu.flag("canGetAndSetFMUstate") and fmu.flag("canSerializeFMUstate")):
        return skipped("canGetAndSetFMUstate or canSerializeFMUstate is false")
    with tempfile.TemporaryDirectory() as tmp:
        blob = str(Path(tmp) / "state.bin")
        first = _scenario("serialize_write", str(fmu.path), blob)
        again = _scenario("serialize_read", str(fmu.path), blob, repr(first["t"]))
    if again["status"] > 1:
        said = "; ".join(m[2] for m in again["errors"]) or "nothing logged"
        return failed(f"fmi2DeSerializeFMUstate/fmi2SetFMUstate of its own bytes answered {_status(again['status'])} ({said})")
    if again["rows"] != first["rows"]:
        return failed("the state restored from its bytes in another process replays differently: "
                      f"{first['rows'][-1]} then {again['rows'][-1]}")
    return passed()


@guarded
def garbage_state_refused(fmu):
    if not (fmu.flag("canGetAndSetFMUstate") and fmu.flag("canSerializeFMUstate")):
        return skipped("canGetAndSetFMUstate or canSerializeFMUstate is false")
    out = scenario("garbage_state", fmu)
    problems = []
    if out["status"] not in (2, 3):
        problems.append(f"garbage state bytes answered {_status(out['status'])} (want fmi2Discard or fmi2Error)")
    elif not out["errors"]:
        problems.append("garbage state bytes refused without a logged reason")
    if out["recovery"] != [0, 0, 0, 0, 0]:
        problems.append(f"fmi2Reset did not make the instance usable again: {out['recovery']}")
    return from_problems(problems)


def illegal_check(probe: str):
    @guarded
    def run(fmu):
        out = scenario("illegal", fmu, probe)
        if "skip" in out:
            return skipped(out["skip"])
        problems = []
        if out["status"] not in (2, 3):
            problems.append(f"{probe}: answered {_status(out['status'])} (want fmi2Discard or fmi2Error)")
        elif not out["logged"]:
            problems.append(f"{probe}: refused without a logged reason (logging was off)")
        if any(m[0] >= 4 for m in out["logged"]):
            problems.append(f"{probe}: a message of status fmi2Fatal: {out['logged']}")
        if out["status"] < 4 and out["recovery"] != [0, 0, 0, 0, 0]:
            problems.append(f"fmi2Reset, init and a step after it answered {out['recovery']} (want all fmi2OK)")
        return from_problems(problems)
    run.__name__ = f"illegal_{probe}"
    return run


ILLEGAL_SECTIONS = {
    "doStep before initialisation": "4.2.4 state machine (fmi2DoStep only in Step Complete)",
    "h = 0": "4.2.2 fmi2DoStep (communicationStepSize must be > 0.0)",
    "h < 0": "4.2.2 fmi2DoStep (communicationStepSize must be > 0.0)",
    "time gap": "4.2.2 fmi2DoStep (communication point consistent with the FMU state)",
    "set output": "4.2.4 state machine (fmi2Set* after init: inputs, tunable parameters)",
    "set fixed parameter after init": "4.2.4 state machine (fixed parameters only before init)",
    "bad value reference": "2.1.7 fmi2Set* (value references of the modelDescription)",
    "NaN input": "robustness: a non-finite input value",
}
if set(ILLEGAL_SECTIONS) != set(ILLEGAL) or not set(NEEDS) <= set(ILLEGAL):
    raise RuntimeError("harness.ILLEGAL, NEEDS and ILLEGAL_SECTIONS name different probes")


def _slug(probe: str) -> str:
    return probe.replace(" = ", "_eq_").replace(" < ", "_lt_").replace(" ", "_")


def _c(id, level, section, title, run, group):
    return Check(id, level, section, title, run, group)


CHECKS = [
    _c("run.instantiate", R, "2.1.5 fmi2Instantiate (guid of the modelDescription)", "instantiates with its own guid", instantiate, "sequence"),
    _c("run.legal_sequence", R, "4.2.4 state machine (legal calls answer OK)", "the legal call sequence answers fmi2OK", legal_sequence, "sequence"),
    _c("run.reset", R, "2.1.6 fmi2Reset (as after fmi2Instantiate)", "fmi2Reset reproduces the first run", reset_reproduces, "sequence"),
    _c("run.two_instances", R, "4.3.1 canBeInstantiatedOnlyOncePerProcess (default false)", "two instances interleaved match each alone", two_instances, "sequence"),
    _c("run.wrong_guid", REC, "2.1.5 fmi2Instantiate (fmuGUID checks compatibility)", "a wrong guid is refused", wrong_guid_refused, "sequence"),
    _c("run.reinstantiate", REC, "robustness: free and instantiate again", "a re-instantiated FMU repeats its run", reinstantiate, "sequence"),
    *[_c(f"illegal.{_slug(p)}", REC, ILLEGAL_SECTIONS[p], f"refuses '{p}', logs why, recovers by fmi2Reset",
         illegal_check(p), "sequence") for p in ILLEGAL],
    _c("run.finite_outputs", H, "house: fmi2OK means every output is finite", "no NaN/inf output after fmi2OK", finite_outputs_when_ok, "sequence"),
    _c("state.get_set", R, "2.1.8 fmi2GetFMUstate / fmi2SetFMUstate", "a restored state replays bit-exactly", get_set_state, "state"),
    _c("state.serialize", R, "2.1.8 fmi2SerializeFMUstate / fmi2DeSerializeFMUstate", "serialized state restores in another process", serialized_state, "state"),
    _c("state.garbage", H, "house: state bytes are checked before use", "garbage state bytes refused, instance recovers", garbage_state_refused, "state"),
]
