"""Reload safety: ``fmpy.simulate_fmu`` several times in one Python process (issue 13).

A notebook simulates the same FMU again and again in one interpreter; each ``simulate_fmu``
extracts the FMU into a new temporary folder and deletes it afterwards, while pythonfmu keeps the
FMU's packages in ``sys.modules``. Every run in one process must give what the same run gives in a
fresh process, whatever the earlier runs' parameters were and although their folders are gone
(the later runs' parameters need modules and data files the earlier ones never touched).
"""
from __future__ import annotations

import pytest
from support import run_json

pytestmark = pytest.mark.fmu

SIMULATE = """
import json, sys
import fmpy
fmu, runs = sys.argv[1], json.loads(sys.argv[2])
out = []
for start_values in runs:
    r = fmpy.simulate_fmu(fmu, stop_time=0.096, output_interval=0.008, step_size=0.008,
                          start_values=start_values)
    names = [n for n in r.dtype.names if n != "solve_time"]   # wall time: differs per run
    out.append({n: r[n].tolist() for n in names})
print(json.dumps(out))
"""

CONTROLLER_RUNS = [
    {"z_ref": 1.0},                                        # default: realtime, shipped box table
    {"z_ref": 1.0, "mode": "augmented", "polytope": "hull"},   # a module and a file not yet used
    {"z_ref": 0.5, "r_f": 2.0},                            # no shipped table: computed from seeds
]

PLANT_RUNS = [
    {"delta_f": 0.05},
    {"delta_f": 0.02, "k_Rc": 0.8, "z0": 0.1},
    {"delta_c": -0.03, "V": 70.0, "dt": 0.001},
]


def _runs(fmu: str, runs: list) -> list:
    import json
    return run_json(SIMULATE, fmu, json.dumps(runs), timeout=900)


@pytest.mark.parametrize("model,runs", [("QMMController", CONTROLLER_RUNS),
                                        ("SupercavPlant", PLANT_RUNS)])
def test_simulate_fmu_three_times_in_one_process_matches_fresh_processes(fmu_dir, model, runs):
    fmu = str(fmu_dir / f"{model}.fmu")
    together = _runs(fmu, runs)
    alone = [_runs(fmu, [r])[0] for r in runs]
    assert len(together) == len(runs)
    for i, (a, b) in enumerate(zip(together, alone)):
        assert a == b, f"run {i} ({runs[i]}) in one process differs from a fresh process"
    # the runs differ from each other, so a stale first configuration would be noticed
    assert together[0] != together[1] != together[2]


INTERLEAVED = """
import json, sys
import fmpy
out = []
for fmu, start_values in json.loads(sys.argv[1]):
    r = fmpy.simulate_fmu(fmu, stop_time=0.04, output_interval=0.008, step_size=0.008,
                          start_values=start_values)
    out.append(r["delta_f"].tolist() if "delta_f" in r.dtype.names and "z" not in r.dtype.names
               else r["z"].tolist())
print(json.dumps(out))
"""


def test_both_fmus_interleaved_in_one_process_after_their_folders_are_gone(fmu_dir):
    import json
    plant, ctl = str(fmu_dir / "SupercavPlant.fmu"), str(fmu_dir / "QMMController.fmu")
    first = [(ctl, {"z_ref": 1.0}), (plant, {"delta_f": 0.05})]
    later = [(ctl, {"z_ref": 1.0, "mode": "realtime_augmented"}), (plant, {"k_Rc": 1.2})]
    out = run_json(INTERLEAVED, json.dumps(first + later), timeout=900)
    assert len(out) == 4 and all(len(series) == 6 for series in out)
    assert out[2:] == run_json(INTERLEAVED, json.dumps(later), timeout=900)
