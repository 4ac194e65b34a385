"""The C shim (fmu_common/shim/) against pythonfmu alone, on a tiny probe FMU built here.

Each pythonfmu behaviour the shim closes is shown twice where that is safe to run: the baseline
(pythonfmu's binary alone, as shipped in the FMU under ``<id>_pythonfmu.so``) and the shimmed FMU.
Every FMU is loaded in a fresh interpreter or in the C host ``buildtools/c_host.c``.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from support import ROOT, run_json, run_python

from buildtools.shim import shim_fmu

pytestmark = pytest.mark.fmu

HARNESS = ROOT / "tests" / "conformance"
FMI_FUNCTIONS = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal", "fmi2GetInteger",
    "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
    "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus",
}

PROBE = '''
{imports}
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment


class {name}(Fmi2Slave):
    """y += h u k g per step; a Python exception when u == 13; a log line with '%' per step."""

    author = "supercav-cosim tests"
    description = "probe of the FMI shim"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=0.1)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u, self.k, self.g, self.y, self.n = 0.0, 2.0, 1.0, 0.0, 0
        self.flag, self.label = False, "a"
        C, V = Fmi2Causality, Fmi2Variability
        self.register_variable(Real("u", causality=C.input, variability=V.continuous))
        self.register_variable(Real("k", causality=C.parameter, variability=V.fixed))
        self.register_variable(Real("g", causality=C.parameter, variability=V.tunable))
        self.register_variable(Real("y", causality=C.output, variability=V.continuous))
        self.register_variable(Integer("n", causality=C.output, variability=V.discrete))
        self.register_variable(Boolean("flag", causality=C.parameter, variability=V.fixed))
        self.register_variable(String("label", causality=C.parameter, variability=V.fixed))

    def do_step(self, t, h):
        if self.u == 13.0:
            raise RuntimeError("unlucky input 13")
        {work}
        self.y += h * self.u * self.k * self.g
        self.n += 1
        self.log(f"step {{self.n}}: 100% done")
        return True
'''
U, K, G, Y, N = 0, 1, 2, 3, 4  # value references (pythonfmu numbers in registration order)


def _build_probe(folder: Path, linalg: bool) -> dict:
    name = "ShimProbeLinalg" if linalg else "ShimProbe"
    script = folder / ("shim_probe_linalg.py" if linalg else "shim_probe.py")
    script.write_text(PROBE.format(
        name=name, imports="import numpy as np\nimport scipy.linalg" if linalg else "",
        work="self.y += 0.0 * float(scipy.linalg.det(np.eye(3)))" if linalg else "pass"))
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d",
                           str(folder / "raw"), "--handle-state", "--serialize-state"],
                          capture_output=True, text=True, timeout=300, cwd=folder)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    raw = folder / "raw" / f"{name}.fmu"
    shimmed = folder / f"{name}.fmu"
    shutil.copyfile(raw, shimmed)
    shim_fmu(shimmed)
    dirs = {}
    for kind, fmu in (("raw", raw), ("shim", shimmed)):
        dirs[kind] = folder / f"unzipped_{kind}"
        with zipfile.ZipFile(fmu) as z:
            z.extractall(dirs[kind])
    return {"name": name, "raw": raw, "shim": shimmed, "dirs": dirs}


@pytest.fixture(scope="session")
def probe(tmp_path_factory) -> dict:
    return _build_probe(tmp_path_factory.mktemp("probe"), linalg=False)


@pytest.fixture(scope="session")
def probe_linalg(tmp_path_factory) -> dict:
    return _build_probe(tmp_path_factory.mktemp("probe_linalg"), linalg=True)


@pytest.fixture(scope="session")
def c_host(tmp_path_factory) -> Path:
    from buildtools.shim import fmi_headers

    exe = tmp_path_factory.mktemp("c_host") / "c_host"
    proc = subprocess.run(["gcc", "-O1", "-Wall", "-Wextra", "-Werror", f"-I{fmi_headers()}", "-o",
                           str(exe), str(ROOT / "buildtools" / "c_host.c"), "-ldl"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return exe


def harness(body: str, *args: str, **kw):
    return run_json(f"import sys\nsys.path.insert(0, {str(HARNESS)!r})\nfrom harness import *\n" + body,
                    *args, **kw)


# ------------------------------------------------------------------ Python exceptions

def test_python_exception_answers_error_and_the_instance_recovers(probe):
    out = harness(f"""
p = Probe(sys.argv[1], "a"); other = Probe(sys.argv[1], "b", unzip=p.unzip)
p.init(); other.init()
p.call(p.slave.setReal, [{U}], [1.0]); p.step(); p.step()
state = p.slave.getFMUstate()
p.call(p.slave.setReal, [{U}], [13.0])
r = {{"raised": p.step(), "get_after": p.call(p.slave.getReal, [{Y}])}}
other.call(other.slave.setReal, [{U}], [1.0])
r["other"] = [other.step(), other.get(other.of("output"))]
r["restore"] = p.call(p.slave.setFMUstate, state)
r["after_restore"] = [p.call(p.slave.setReal, [{U}], [1.0]), p.step(), p.get(p.of("output"))]
p.slave.freeFMUstate(state)
r["reset"] = [p.call(p.slave.reset)] + p.init() + [p.call(p.slave.setReal, [{U}], [1.0]), p.step()]
r["y"] = p.get(p.of("output"))
p.close(); other.close()
q = Probe(sys.argv[1], "freed-after-exception", unzip=p.unzip); q.init()
q.call(q.slave.setReal, [{U}], [13.0]); q.step(); q.slave.freeInstance()
r["messages"] = p.messages
emit(r)
""", str(probe["shim"]))
    assert out["raised"] == 3 and out["get_after"] == 3        # fmi2Error, never fmi2Fatal
    assert out["other"] == [0, [0.2]]                            # another instance is unaffected
    assert out["restore"] == 0 and out["after_restore"] == [0, 0, [0.6000000000000001]]
    assert out["reset"] == [0, 0, 0, 0, 0, 0] and out["y"] == [0.2]
    text = "\n".join(m[2] for m in out["messages"])
    assert "RuntimeError('unlucky input 13')" in text and "answered fmi2Error instead" in text
    assert all(m[0] < 4 for m in out["messages"])


def test_baseline_pythonfmu_alone_answers_fatal_on_a_python_exception(probe):
    out = harness(f"""
import os
p = Probe(sys.argv[1], "a"); p.init()
p.call(p.slave.setReal, [{U}], [13.0])
emit({{"status": p.step(), "messages": p.messages}})
os._exit(0)  # pythonfmu released the instance's Python objects: freeing it would release them twice
""", str(probe["raw"]))
    assert out["status"] == 4
    assert out["messages"] == []   # even the fatal message is dropped while logging is off


# ------------------------------------------------------------------ logging

def test_errors_are_logged_with_logging_off_debug_messages_only_when_on(probe):
    out = harness(f"""
r = {{}}
for logging in (False, True):
    p = Probe(sys.argv[1], "log" + str(logging), logging=logging); p.init()
    p.call(p.slave.setReal, [{U}], [1.0]); p.step()
    p.call(p.slave.setReal, [{Y}], [1.0])
    r[str(logging)] = p.messages
    p.slave.freeInstance()
emit(r)
""", str(probe["shim"]))
    off, on = out["False"], out["True"]
    assert [m[0] for m in off] == [3] and "'y' is an output" in off[0][2]
    assert ["step 1: 100% done" in m[2] for m in on] == [True, False]   # '%' arrives intact
    assert on[1][0] == 3


def test_unknown_log_category_is_refused(probe):
    out = harness("""
p = Probe(sys.argv[1], "cat")
ok = p.call(p.slave.setDebugLogging, True, ["logStatusError"])
bad = p.call(p.slave.setDebugLogging, True, ["noSuchCategory"])
p.slave.freeInstance()
emit([ok, bad, p.messages[-1][2]])
""", str(probe["shim"]))
    assert out[:2] == [0, 3] and "noSuchCategory" in out[2]


# ------------------------------------------------------------------ variable and state rules

def test_set_and_get_follow_the_fmi_state_table(probe):
    out = harness(f"""
def fresh():
    p = Probe(sys.argv[1], "rules"); return p
r = {{}}
p = fresh()
r["set fixed k in instantiated"] = p.call(p.slave.setReal, [{K}], [3.0])
p.slave.setupExperiment(startTime=0.0); p.slave.enterInitializationMode()
r["set fixed k in initialization"] = p.call(p.slave.setReal, [{K}], [3.0])
r["get y in initialization"] = p.call(p.slave.getReal, [{Y}])
p.slave.exitInitializationMode()
r["set tunable g after init"] = p.call(p.slave.setReal, [{G}], [0.5])
r["Integer vr used as Real"] = p.call(p.slave.getReal, [{N}])
r["get in error state"] = p.call(p.slave.getInteger, [{N}])
r["doStep in error state"] = p.step()
p.slave.freeInstance()
p = fresh()
r["get y in instantiated"] = p.call(p.slave.getReal, [{Y}])
p.slave.freeInstance()
p = fresh()
r["set string parameter before init"] = p.call(p.slave.setString, [6], ["b"])
p.init(); p.call(p.slave.setReal, [{U}], [1.0])
r["step after a legal string set"] = p.step()
r["terminate"] = p.call(p.slave.terminate)
r["doStep after terminate"] = p.step()
p.slave.freeInstance()
emit(r)
""", str(probe["shim"]))
    assert out == {
        "set fixed k in instantiated": 0, "set fixed k in initialization": 0,
        "get y in initialization": 0, "set tunable g after init": 0,
        "set string parameter before init": 0, "Integer vr used as Real": 3,
        "get in error state": 0, "doStep in error state": 3, "get y in instantiated": 3,
        "step after a legal string set": 0, "terminate": 0, "doStep after terminate": 3,
    }


def test_instantiate_checks_guid_and_interface_type(probe):
    out = harness("""
from ctypes import byref
from pathlib import Path
from fmpy.fmi2 import fmi2CoSimulation, fmi2ModelExchange
p = Probe(sys.argv[1], "ok")
uri = (Path(p.unzip) / "resources").as_uri().encode()
bad_guid = p.slave.fmi2Instantiate(b"x", fmi2CoSimulation, b"{not-the-guid}", uri, byref(p.callbacks), 0, 0)
me = p.slave.fmi2Instantiate(b"y", fmi2ModelExchange, p.md.guid.encode(), uri, byref(p.callbacks), 0, 0)
emit({"bad_guid": bad_guid, "me": me, "messages": [m[2] for m in MESSAGES]})
""", str(probe["shim"]))
    assert out["bad_guid"] is None and out["me"] is None
    assert "GUID '{not-the-guid}'" in out["messages"][0]
    assert "Co-Simulation only" in out["messages"][1]


# ------------------------------------------------------------------ resource URIs

URI_CODE = """
from ctypes import byref
from pathlib import Path
from fmpy.fmi2 import fmi2CoSimulation
p = Probe(sys.argv[1], "owner", unzip=sys.argv[2])
uri = sys.argv[3].encode()
c = p.slave.fmi2Instantiate(b"uri", fmi2CoSimulation, p.md.guid.encode(), uri, byref(p.callbacks), 0, 0)
statuses = []
if c:
    owner, p.slave.component = p.slave.component, c
    statuses = p.init() + [p.step()]
    p.slave.fmi2FreeInstance(c)
    p.slave.component = owner
p.slave.freeInstance()
emit({"instance": bool(c), "statuses": statuses, "messages": [m[2] for m in MESSAGES]})
"""


def _uri_cases(unzipped: Path) -> dict:
    res = unzipped / "resources"
    return {
        "file:///": res.as_uri(),
        "file:/": "file:" + str(res),
        "file://localhost/": "file://localhost" + str(res),
        "plain path": str(res),
        "trailing slash": res.as_uri() + "/",
    }


@pytest.fixture(scope="session")
def odd_folder(probe, tmp_path_factory) -> Path:
    """The probe unzipped under a folder name that needs percent-encoding."""
    folder = tmp_path_factory.mktemp("uri") / "dir with space & 100%"
    shutil.copytree(probe["dirs"]["shim"], folder)
    return folder


@pytest.mark.parametrize("form", ["file:///", "file:/", "file://localhost/", "plain path", "trailing slash"])
def test_resource_uri_forms_are_accepted(probe, form):
    uri = _uri_cases(probe["dirs"]["shim"])[form]
    out = harness(URI_CODE, str(probe["shim"]), str(probe["dirs"]["shim"]), uri)
    assert out["instance"] and out["statuses"] == [0, 0, 0, 0], out


def test_percent_encoded_resource_uri_is_decoded(probe, odd_folder):
    uri = (odd_folder / "resources").as_uri()
    assert "%20" in uri and "%25" in uri
    out = harness(URI_CODE, str(probe["shim"]), str(odd_folder), uri)
    assert out["instance"] and out["statuses"] == [0, 0, 0, 0], out


@pytest.mark.parametrize("case, message", [
    ("missing folder", "does not exist"),
    ("not a resources folder", "has no slavemodule.txt"),
    ("remote host", "names a remote host"),
    ("relative", "not an absolute file URI"),
    ("http", "is not a file URI"),
])
def test_bad_resource_location_gives_null_and_a_message(probe, case, message):
    res = probe["dirs"]["shim"] / "resources"
    uri = {"missing folder": (res.parent / "no_such_folder").as_uri(),
           "not a resources folder": res.parent.as_uri(),
           "remote host": "file://server/share/resources", "relative": "file:resources",
           "http": "http://example.invalid/resources"}[case]
    out = harness(URI_CODE, str(probe["shim"]), str(probe["dirs"]["shim"]), uri)
    assert not out["instance"]
    assert any(message in m for m in out["messages"]), out["messages"]


@pytest.mark.parametrize("form", ["file:/", "file://localhost/"])
def test_baseline_pythonfmu_alone_crashes_on_valid_uri_forms(probe, form):
    uri = _uri_cases(probe["dirs"]["raw"])[form]
    code = f"import sys\nsys.path.insert(0, {str(HARNESS)!r})\nfrom harness import *\n" + URI_CODE
    proc = run_python(code, str(probe["raw"]), str(probe["dirs"]["raw"]), uri)
    assert proc.returncode < 0, "pythonfmu 0.7.0 segfaults here; if it no longer does, update docs/fmi-import.md"


# ------------------------------------------------------------------ the shared library itself

def _dynamic_symbols(lib: Path) -> list:
    proc = subprocess.run(["objdump", "-T", str(lib)], capture_output=True, text=True, check=True)
    return proc.stdout.splitlines()


@pytest.mark.skipif(shutil.which("objdump") is None, reason="objdump (binutils) not installed")
def test_shim_exports_the_fmi2_functions_and_needs_no_newer_glibc(probe):
    lib = probe["dirs"]["shim"] / "binaries" / "linux64"
    shim = _dynamic_symbols(lib / "ShimProbe.so")
    exported = {ln.split()[-1] for ln in shim if " .text" in ln and " g " in ln}
    assert exported == FMI_FUNCTIONS

    def newest(lines):
        versions = [ln.split("GLIBC_")[1].split()[0].rstrip(")") for ln in lines if "GLIBC_" in ln]
        return max(tuple(int(x) for x in v.split(".")) for v in versions)

    assert newest(shim) <= newest(_dynamic_symbols(lib / "ShimProbe_pythonfmu.so"))


def test_fmu_layout_keeps_pythonfmu_binaries(probe):
    with zipfile.ZipFile(probe["raw"]) as raw, zipfile.ZipFile(probe["shim"]) as shimmed:
        names = set(shimmed.namelist())
        assert names == set(raw.namelist()) | {"binaries/linux64/ShimProbe_pythonfmu.so"}
        assert shimmed.read("binaries/linux64/ShimProbe_pythonfmu.so") == raw.read("binaries/linux64/ShimProbe.so")
        assert shimmed.read("binaries/win64/ShimProbe.dll") == raw.read("binaries/win64/ShimProbe.dll")


# ------------------------------------------------------------------ C host

def _host_env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "LD_PRELOAD", "VIRTUAL_ENV")}
    env.update(extra)
    return env


def _run_host(c_host, folder: Path, name: str, *args: str, env=None, prefix=()) -> subprocess.CompletedProcess:
    return subprocess.run([*prefix, str(c_host), str(folder), name, *args], capture_output=True,
                          text=True, timeout=600, env=env or _host_env())


def test_c_host_runs_and_exits_cleanly_without_any_environment(c_host, probe_linalg):
    """numpy + scipy.linalg in the FMU: the shim loads libpython itself and exits cleanly."""
    for _ in range(2):
        proc = _run_host(c_host, probe_linalg["dirs"]["shim"], probe_linalg["name"], "10", "0.1", "0:r=1")
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        assert "host exits with 0" in proc.stdout


def test_c_host_with_ld_preload_exits_cleanly(c_host, probe_linalg):
    import sysconfig

    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
    site = [p for p in sys.path if p.endswith("site-packages")]
    env = _host_env(LD_PRELOAD=str(libpython), PYTHONPATH=os.pathsep.join(site))
    proc = _run_host(c_host, probe_linalg["dirs"]["shim"], probe_linalg["name"], "10", "0.1", "0:r=1", env=env)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]


def test_c_host_reports_refusals_with_logging_off(c_host, probe):
    proc = _run_host(c_host, probe["dirs"]["shim"], probe["name"], "2", "0.0")
    assert proc.returncode == 1
    assert "communicationStepSize must be > 0" in proc.stdout


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind not installed")
def test_exit_use_after_free_of_pythonfmu_is_gone_with_the_shim(c_host, probe, tmp_path):
    """pythonfmu alone: its ELF destructor resets a static shared_ptr after the C++ static
    destructors already destroyed it (the cause of the C hosts' exit abort)."""
    logs = {}
    for kind in ("raw", "shim"):
        log = tmp_path / f"valgrind_{kind}.txt"
        env = _host_env(PYTHONMALLOC="malloc")
        if kind == "raw":
            import sysconfig

            env["LD_PRELOAD"] = str(Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME"))
        proc = _run_host(c_host, probe["dirs"][kind], probe["name"], "3", "0.1", "0:r=1", env=env,
                         prefix=("valgrind", f"--log-file={log}"))
        assert "host exits with 0" in proc.stdout, proc.stdout[-2000:]
        logs[kind] = log.read_text()
    raw_errors = [ln for ln in logs["raw"].splitlines() if "Invalid " in ln]
    assert raw_errors and "finalizePythonInterpreter" in logs["raw"]
    bad = [ln for ln in logs["shim"].splitlines() if "Invalid read" in ln or "Invalid write" in ln or "Invalid free" in ln]
    assert not bad, logs["shim"]
