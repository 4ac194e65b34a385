"""Third-party importers on the project FMUs: libcosim (libcosimpy), fmu-manipulation-toolbox, a C host.

libcosim runs the closed loop from the two FMUs and from ``SupercavClosedLoop.ssp``; the
reference is computed with fmpy in another fresh interpreter by a small master loop:

* ``jacobi``: the same exchange as libcosim's fixed-step algorithm (both FMUs step from the
  values exchanged at the previous communication point; the plant's first step sees the
  controller's outputs after initialisation) on libcosim's time base (integer nanoseconds:
  t_k = k * 8e6 / 1e9, h_k = t_k+1 - t_k in double): libcosim must agree bit for bit. With
  t_k = k * 0.008 and h = 0.008 instead, the last-bit differences of h (the plant's substep) and
  t (the controller's reference) grow through the LMI solves and the open-loop-unstable plant to
  ~2e-5 relative after 25 steps;
* ``gauss-seidel``: the project orchestrator's order (controller, then plant with the fresh
  command). libcosim's loop has one more sample (8 ms) of command delay, which changes the loop:
  measured over 25 steps (default realtime controller), depth within 13.5 mm and pitch within
  0.0103 rad of this reference (GS_ATOL; the exact mode gave 7 mm, 0.010 rad), but the fin
  command chatters between its +-20 deg limits (0.4 rad apart from the reference); over 1.1 s
  the depth still follows (within 3.6 cm) while the commands keep chattering.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from support import ROOT, run_json

pytestmark = pytest.mark.fmu

HARNESS = ROOT / "tests" / "conformance"
STEPS = 25                 # 0.2 s at 8 ms (enough to see the Jacobi loop's chatter)
JACOBI_RTOL = 1e-8         # single-FMU cross-check: |a - b| <= JACOBI_RTOL * max(1, |b|)
GS_ATOL = {"z": 2e-2, "theta": 2e-2}  # [m], [rad] over STEPS steps (measured 1.35e-2, 1.03e-2)
PLANT_OUT = ("z", "w", "theta", "q")
CTL_OUT = ("delta_f", "delta_c")


@pytest.fixture(scope="module")
def ssp_path(fmu_dir, tmp_path_factory) -> Path:
    built = fmu_dir / "SupercavClosedLoop.ssp"
    if built.is_file():
        return built
    from buildtools.ssp import write_closed_loop_ssp

    return write_closed_loop_ssp(fmu_dir, tmp_path_factory.mktemp("ssp") / "SupercavClosedLoop.ssp")


@pytest.fixture(scope="module")
def crosscheck_dir(fmu_dir, tmp_path_factory) -> Path:
    built = fmu_dir / "crosscheck"
    if all((built / m / f"{m}_ref.csv").is_file() for m in ("SupercavPlant", "QMMController")):
        return built
    from buildtools.crosscheck import write_crosscheck

    out = tmp_path_factory.mktemp("crosscheck")
    write_crosscheck(fmu_dir, out)
    return out


LIBCOSIM = """
import json, sys
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
log_output_level(CosimLogLevel.WARNING)
source, steps = sys.argv[1], int(sys.argv[2])
if source.endswith(".ssp"):
    ex = CosimExecution.from_ssp_file(source, step_size=8_000_000)
    index = {n: ex.slave_index_from_instance_name(n) for n in ("plant", "controller")}
else:
    plant_fmu, ctl_fmu = source.split("|")
    ex = CosimExecution.from_step_size(8_000_000)
    index = {"plant": ex.add_local_slave(CosimLocalSlave(fmu_path=plant_fmu, instance_name="plant")),
             "controller": ex.add_local_slave(CosimLocalSlave(fmu_path=ctl_fmu, instance_name="controller"))}
refs = {n: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for n, i in index.items()}
if not source.endswith(".ssp"):
    for a, b, pairs in (("plant", "controller", ("z", "w", "theta", "q")),
                        ("controller", "plant", ("delta_f", "delta_c"))):
        for var in pairs:
            assert ex.connect_real_variables(index[a], refs[a][var], index[b], refs[b][var]) == 0
    assert ex.real_initial_value(index["plant"], refs["plant"]["k_Rc"], 1.0)
    assert ex.real_initial_value(index["controller"], refs["controller"]["z_ref"], 1.0)
obs = CosimObserver.create_last_value()
ex.add_observer(obs)
def last(name, var):
    return obs.last_real_values(index[name], [refs[name][var]])[0]
rows = []
for k in range(steps):
    assert ex.step(1), f"libcosim step {k} failed"
    rows.append([last("plant", v) for v in ("z", "w", "theta", "q")]
                + [last("controller", v) for v in ("delta_f", "delta_c")])
extra = {"Rc": last("plant", "Rc"), "z_ref": last("controller", "z_ref")}
print(json.dumps({"rows": rows, "extra": extra}))
"""

FMPY_LOOP = """
import json, sys
sys.path.insert(0, sys.argv[4])
from harness import Probe
plant_fmu, ctl_fmu, order, _, steps = sys.argv[1:6]
plant, ctl = Probe(plant_fmu, "plant"), Probe(ctl_fmu, "controller")
var = lambda p, n: next(v for v in p.vars if v.name == n)
assert plant.set(var(plant, "k_Rc"), 1.0) == 0 and ctl.set(var(ctl, "z_ref"), 1.0) == 0
assert plant.init() == [0, 0, 0] and ctl.init() == [0, 0, 0]
Y = [var(plant, n) for n in ("z", "w", "theta", "q")]
U = [var(ctl, n) for n in ("delta_f", "delta_c")]
y, u = plant.get(Y), ctl.get(U)
rows = []
for k in range(int(steps)):
    # jacobi: libcosim's time base: integer nanoseconds, t_k = k * 8e6 / 1e9 and h_k = t_k+1 - t_k
    # in double (so that t_k + h_k == t_k+1); gauss-seidel: t_k = k h, h = 0.008
    t = k * 8_000_000 / 1e9 if order == "jacobi" else k * 0.008
    h = (k + 1) * 8_000_000 / 1e9 - t if order == "jacobi" else 0.008
    for v, value in zip(Y, y):
        ctl.set(var(ctl, v.name), value)
    if order == "gauss-seidel":
        assert ctl.step(h=h, t=t) == 0
        u = ctl.get(U)
    for v, value in zip(U, u):
        plant.set(var(plant, v.name), value)
    if order == "jacobi":
        assert ctl.step(h=h, t=t) == 0
    assert plant.step(h=h, t=t) == 0
    y = plant.get(Y)
    if order == "jacobi":
        u = ctl.get(U)
    rows.append(y + u)
plant.close(); ctl.close()
print(json.dumps(rows))
"""


def _libcosim(source: str, steps: int = STEPS) -> dict:
    return run_json(LIBCOSIM, source, str(steps), timeout=900)


def _fmpy(fmu_dir: Path, order: str, steps: int = STEPS) -> list:
    return run_json(FMPY_LOOP, str(fmu_dir / "SupercavPlant.fmu"), str(fmu_dir / "QMMController.fmu"),
                    order, str(HARNESS), str(steps), timeout=900)


@pytest.fixture(scope="module")
def libcosim_fmus(fmu_dir) -> dict:
    return _libcosim(f"{fmu_dir / 'SupercavPlant.fmu'}|{fmu_dir / 'QMMController.fmu'}")


def _close(a: list, b: list) -> float:
    """Largest |a - b| / max(1, |b|) over two tables."""
    return max(abs(x - y) / max(1.0, abs(y)) for ra, rb in zip(a, b) for x, y in zip(ra, rb))


def test_libcosimpy_imports():
    from libcosimpy.CosimExecution import CosimExecution  # noqa: F401


def test_libcosim_closed_loop_matches_fmpy_with_libcosim_exchange(fmu_dir, libcosim_fmus):
    reference = _fmpy(fmu_dir, "jacobi")
    rows = libcosim_fmus["rows"]
    assert len(rows) == len(reference) == STEPS
    assert all(math.isfinite(v) for row in rows for v in row)
    assert rows == reference, f"largest relative difference {_close(rows, reference)}"
    assert max(abs(r[0]) for r in rows) > 1e-6, "the loop should move the vehicle"


def test_libcosim_closed_loop_follows_the_gauss_seidel_reference_in_depth(fmu_dir, libcosim_fmus):
    reference = _fmpy(fmu_dir, "gauss-seidel")
    names = PLANT_OUT + CTL_OUT
    for name, atol in GS_ATOL.items():
        j = names.index(name)
        worst = max(abs(a[j] - b[j]) for a, b in zip(libcosim_fmus["rows"], reference))
        assert worst <= atol, f"{name}: libcosim (Jacobi) vs Gauss-Seidel differ by {worst}"


def test_libcosim_runs_the_ssp_like_the_fmus(ssp_path, libcosim_fmus):
    out = _libcosim(str(ssp_path))
    assert out["extra"]["z_ref"] == 1.0            # the inline ParameterBinding was applied
    assert _close(out["rows"], libcosim_fmus["rows"]) == 0.0


LIBCOSIM_SSP_RUN = """
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
log_output_level(CosimLogLevel.ERROR)   # libcosim's default level prints every FMU message
ex = CosimExecution.from_ssp_file(sys.argv[1], step_size=8_000_000)
index = {n: ex.slave_index_from_instance_name(n) for n in ("plant", "controller")}
refs = {n: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for n, i in index.items()}
obs = CosimObserver.create_last_value()
ex.add_observer(obs)
rows = []
for k in range(int(sys.argv[2])):
    assert ex.step(1), f"libcosim step {k} failed"
    rows.append([obs.last_real_values(index["plant"], [refs["plant"]["z"]])[0],
                 obs.last_integer_values(index["controller"], [refs["controller"]["status"]])[0],
                 obs.last_integer_values(index["plant"], [refs["plant"]["contact"]])[0]])
print(json.dumps(rows))
"""


@pytest.mark.slow
def test_libcosim_runs_the_ssp_certified_to_the_end(ssp_path):
    """The shipped SSP in libcosim with the defaults (Jacobi: one sample of command latency):
    the controller detects the latency and runs its latency-1 design (docs/latency.md)."""
    rows = run_json(LIBCOSIM_SSP_RUN, str(ssp_path), "625", timeout=900)     # 5 s
    z = [r[0] for r in rows]
    status = [r[1] for r in rows]
    assert max(abs(v - 1.0) for v in z[312:]) <= 0.02          # within 2 % from 2.5 s on
    assert sum(st == 0 for st in status) >= 0.99 * len(status)
    assert status[0] == 7 and all(st == 0 for st in status[1:])   # unknown, then certified
    assert all(r[2] == 0 for r in rows)                         # no planing contact


def test_ssp_parameter_bindings_reach_the_fmus(fmu_dir, tmp_path, libcosim_fmus):
    from buildtools.ssp import write_closed_loop_ssp

    ssp = write_closed_loop_ssp(fmu_dir, tmp_path / "small_cavity.ssp",
                                parameters={"plant": {"k_Rc": 0.8}, "controller": {"z_ref": 0.5}})
    out = _libcosim(str(ssp), steps=1)
    assert out["extra"]["z_ref"] == 0.5
    assert out["extra"]["Rc"] == pytest.approx(0.8 * libcosim_fmus["extra"]["Rc"], rel=1e-12)


def test_ssp_is_valid_ssp_1_0_without_system_connectors(ssp_path):
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(ssp_path), validate=True)
    assert [c.name for c in ssd.system.elements] == ["plant", "controller"]
    assert not ssd.system.connectors
    pairs = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    assert pairs == {("plant", v, "controller", v) for v in PLANT_OUT} | {("controller", v, "plant", v) for v in CTL_OUT}
    with zipfile.ZipFile(ssp_path) as z:
        assert {"resources/SupercavPlant.fmu", "resources/QMMController.fmu"} <= set(z.namelist())


# ------------------------------------------------------------------ cross-check artefacts

LIBCOSIM_CROSSCHECK = """
import json, sys
sys.path.insert(0, sys.argv[4])
from buildtools.crosscheck import read_csv
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
log_output_level(CosimLogLevel.WARNING)
fmu, in_csv, ref_csv = sys.argv[1:4]
in_names, in_rows = read_csv(in_csv)
ref_names, ref_rows = read_csv(ref_csv)
step = round(float(in_rows[1][0]) * 1e9)
ex = CosimExecution.from_step_size(step)
i = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name="m"))
variables = {v.name.decode(): v for v in ex.slave_variables(i)}
override = CosimManipulator.create_override()
ex.add_manipulator(override)
obs = CosimObserver.create_last_value()
ex.add_observer(obs)
inputs = [variables[n].reference for n in in_names[1:]]
for ref, value in zip(inputs, in_rows[0][1:]):
    ex.real_initial_value(i, ref, value)
def read(name):
    v = variables[name]
    if v.type == 0:
        return obs.last_real_values(i, [v.reference])[0]
    if v.type == 1:
        return float(obs.last_integer_values(i, [v.reference])[0])
    return float(obs.last_boolean_values(i, [v.reference])[0])
rows = []
for k in range(len(in_rows) - 1):
    override.slave_real_values(i, inputs, in_rows[k][1:])
    assert ex.step(1)
    rows.append([read(n) for n in ref_names[1:]])
print(json.dumps({"rows": rows, "ref": [r[1:] for r in ref_rows[1:]], "names": ref_names[1:]}))
"""


@pytest.mark.parametrize("model", ["SupercavPlant", "QMMController"])
def test_crosscheck_artefacts_are_well_formed(crosscheck_dir, model):
    from buildtools.crosscheck import read_csv

    folder = crosscheck_dir / model
    in_names, in_rows = read_csv(folder / f"{model}_in.csv")
    ref_names, ref_rows = read_csv(folder / f"{model}_ref.csv")
    assert in_names[0] == ref_names[0] == "time"
    assert (folder / f"{model}_in.csv").read_text().startswith('"time",')
    opt = dict(line.split(", ") for line in (folder / f"{model}_ref.opt").read_text().splitlines())
    assert set(opt) == {"StartTime", "StopTime", "StepSize", "RelTol"}
    assert float(ref_rows[-1][0]) == pytest.approx(float(opt["StopTime"]))
    assert len(ref_rows) == len(in_rows)
    assert "solve_time" not in ref_names
    assert all(math.isfinite(v) for row in ref_rows for v in row)


@pytest.mark.parametrize("model", ["SupercavPlant", "QMMController"])
def test_libcosim_reproduces_the_crosscheck_reference(fmu_dir, crosscheck_dir, model):
    folder = crosscheck_dir / model
    out = run_json(LIBCOSIM_CROSSCHECK, str(fmu_dir / f"{model}.fmu"), str(folder / f"{model}_in.csv"),
                   str(folder / f"{model}_ref.csv"), str(ROOT), timeout=900)
    assert len(out["rows"]) == len(out["ref"])
    assert _close(out["rows"], out["ref"]) <= JACOBI_RTOL, out["names"]


# ------------------------------------------------------------------ other tools

@pytest.mark.parametrize("model", ["SupercavPlant", "QMMController"])
def test_fmutool_check_finds_no_problem(fmu_dir, model):
    fmutool = Path(sys.executable).parent / "fmutool"
    if not fmutool.exists():
        pytest.skip("fmu-manipulation-toolbox not installed")
    proc = subprocess.run([str(fmutool), "-input", str(fmu_dir / f"{model}.fmu"), "-check"],
                          capture_output=True, text=True, timeout=300)
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0, text
    assert "seems to be compliant with FMI-2.0" in text and "No semantic error" in text, text
    assert not [ln for ln in text.splitlines() if "ERROR" in ln or "WARNING" in ln], text


@pytest.fixture(scope="module")
def c_host(tmp_path_factory) -> Path:
    from buildtools.shim import fmi_headers

    exe = tmp_path_factory.mktemp("c_host") / "c_host"
    subprocess.run(["gcc", "-O1", f"-I{fmi_headers()}", "-o", str(exe),
                    str(ROOT / "buildtools" / "c_host.c"), "-ldl"], check=True, timeout=120)
    return exe


@pytest.mark.parametrize("model, steps", [("SupercavPlant", 20), ("QMMController", 3)])
def test_c_host_runs_the_fmu_and_exits_cleanly(fmu_dir, c_host, tmp_path, model, steps):
    folder = tmp_path / model
    with zipfile.ZipFile(fmu_dir / f"{model}.fmu") as z:
        z.extractall(folder)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "LD_PRELOAD", "PYTHONHOME")}
    proc = subprocess.run([str(c_host), str(folder), model, str(steps), "0.008"], capture_output=True,
                          text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert proc.stdout.count("fmi2DoStep(c, t, h, fmi2True) -> 0") == steps
