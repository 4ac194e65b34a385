"""FMI 2.0 Co-Simulation adapter of the Quasi-Min-Max robust MPC (``QMMController``).

Only registers variables and maps FMI calls onto :mod:`scv_qmm`; the controller lives in the core.
Built by ``build_fmus.py``, which vendors the hardened FMI layer as ``scv_qmm_fmi``.

Sampling semantics
------------------
``doStep(t_k, h)`` reads the inputs (measured state, z_ref) as set for t_k, computes the sample
and publishes the command. A Gauss-Seidel master (either order) applies it in the sample of its
measurement (command latency 0), a Jacobi master one sample later (latency 1); with
``command_latency = 'auto'`` (default) the controller detects which and runs the design
certified for it (docs/latency.md). The communication step must equal the sample time ``Ts``; any other step is
refused (fmi2Discard with a logged reason). After initialisation, before the first sample, the
outputs hold the trim command with status ``NOT_STARTED``.

Non-finite inputs: the FMU's C shim refuses a non-finite value at fmi2SetReal with fmi2Error
(the value is not taken), for every Real variable: the shim is the one authority on FMI argument
rules. Where there is no shim (pythonfmu's win64 binary, docs/fmi-import.md#windows) no FMI
argument is checked; a non-finite measurement then reaches the core, which answers with its
documented bounded command and status BAD_INPUT (never NaN).
"""
from __future__ import annotations

import contextlib
import math
import warnings

from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status
from scv_qmm_fmi.hardened import HardenedSlave as Fmi2Slave
from scv_qmm_fmi.hardened import VarSpec

import scv_qmm
import scv_qmm.kernels
from scv_qmm.datafiles import using_data_dir
from scv_qmm.factory import make_controller

_S = scv_qmm.ControllerSettings()


def _par(name, start, unit, description, vmin=None, vmax=None, variability="fixed"):
    return VarSpec(name, "Real", "parameter", variability, start, unit, description, vmin, vmax)


def _str(name, start, description, choices):
    return VarSpec(name, "String", "parameter", "fixed", start, None, description, choices=choices)


def _in(name, unit, description, vmin=None, vmax=None):
    return VarSpec(name, "Real", "input", "continuous", 0.0, unit, description, vmin, vmax)


def _out(name, unit, description, kind="Real"):
    start = {"Real": 0.0, "Integer": 0, "Boolean": False}[kind]
    var = "continuous" if kind == "Real" else "discrete"
    return VarSpec(name, kind, "output", var, start, unit if kind == "Real" else None, description)


def _parameters() -> tuple[tuple, dict]:
    """The FMU parameters declared from the settings' metadata (scv_qmm/setting_groups.py):
    ``(VarSpecs, {setting: FMU names})``; a vector setting becomes one scalar per entry."""
    specs, names = [], {}
    for f in scv_qmm.settings.setting_fields():
        if f.metadata["fmu"] is None:
            continue
        unit, text, *vmin = f.metadata["fmu"]
        start = getattr(_S, f.name)
        if f.metadata["entries"]:
            names[f.name] = tuple(f"{f.name}_{e}" for e in f.metadata["entries"])
            specs += [_par(n, start[i], unit, text.format(e), *vmin)
                      for i, (n, e) in enumerate(zip(names[f.name], f.metadata["entries"]))]
            continue
        names[f.name] = f.name
        if isinstance(f.default, bool):
            specs.append(VarSpec(f.name, "Boolean", "parameter", "fixed", start, None, text))
        elif isinstance(f.default, int):
            specs.append(VarSpec(f.name, "Integer", "parameter", "fixed", start, None, text))
        elif f.metadata["choices"]:
            specs.append(_str(f.name, start, text, f.metadata["choices"]))
        else:
            specs.append(_par(f.name, start, unit, text, *vmin))
    return tuple(specs), names


_PARAMETERS, _SETTING_NAMES = _parameters()

VARIABLES = (
    _in("z", "m", "measured depth"),
    _in("w", "m/s", "measured vertical velocity"),
    _in("theta", "rad", "measured pitch angle"),
    _in("q", "rad/s", "measured pitch rate"),
    _in("z_ref", "m", "commanded depth", -scv_qmm.controller.Z_REF_MAX,
        scv_qmm.controller.Z_REF_MAX),
    _in("pi1_in", "1/s2", "scheduling parameter pi1 from the plant (used when scheduling = 'input')"),
    _in("pi3_in", "1/s2", "scheduling parameter pi3 from the plant (used when scheduling = 'input')"),
    _out("delta_f", "rad", "commanded fin deflection including trim and feed-forward"),
    _out("delta_c", "rad", "commanded cavitator deflection including trim and feed-forward"),
    _out("gamma", "1", "QMM performance bound of the last sample"),
    _out("solve_time", "s", "wall time of the last sample's computation"),
    _out("status", None, "0 = the applied command is certified for this sample; see docs/controller.md", "Integer"),
    _out("z_ref_applied", "m", "reference actually used (differs when shaped or governed)"),
    _out("governed", None, "the reference was shaped or governed at this sample", "Boolean"),
    _out("pi1", "1/s2", "scheduling parameter pi1 used at this sample"),
    _out("pi3", "1/s2", "scheduling parameter pi3 used at this sample"),
    _out("aug_level", "1", "augmented modes: certifying nested set (0 = outermost, fractional = "
         "interpolated); -1 when no augmented set certified the sample or in other modes"),
) + _PARAMETERS


_REAL_OUTPUTS = tuple(v.name for v in VARIABLES if v.causality == "output" and v.kind == "Real")
assert _REAL_OUTPUTS == ("delta_f", "delta_c", "gamma", "solve_time", "z_ref_applied", "pi1",
                         "pi3", "aug_level"), "QMMController.on_step publishes them in this order"


class QMMController(Fmi2Slave):
    """Quasi-Min-Max robust MPC on the time-delay LPV model of the supercavitating vehicle."""

    author = "supercav-cosim"
    description = ("Quasi-Min-Max robust model-predictive controller on the time-delay LPV model; "
                   "every command certified against the sample's LMIs, with a documented fallback. "
                   "Modes: realtime (default; certified precomputed shapes, closed-form step), "
                   "exact (LMIs solved every sample with cvxpy + Clarabel), augmented (offline "
                   "nested augmented-state sets), realtime_augmented / exact_augmented (the "
                   "online step backed by those sets)")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.008)
    VARIABLES = VARIABLES

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._ctl = None
        self._h_ok = None    # (h, Ts) of the last communication step accepted

    def _own_data(self):
        """Context reading the core's tables from this instance's resources, not the module's."""
        if self.resource_dir is None:
            return contextlib.nullcontext()
        return using_data_dir(self.resource_dir / "scv_qmm" / "data")

    def _settings(self) -> "scv_qmm.ControllerSettings":
        values = {name: (getattr(self, fmu) if isinstance(fmu, str) else
                         tuple(getattr(self, n) for n in fmu))
                  for name, fmu in _SETTING_NAMES.items()}
        return scv_qmm.ControllerSettings(**values)

    def on_initialize(self) -> list:
        try:
            settings = self._settings()
            with warnings.catch_warnings(record=True) as caught, self._own_data():
                warnings.simplefilter("always")   # e.g. a table for other settings
                self._ctl = make_controller(settings)
        except (ValueError, OSError) as exc:  # SettingsError (a ValueError), shipped tables
            return [str(exc)]
        for w in caught:                     # to the FMU logger (and the importer's log file)
            self.report(f"warning: {w.message}", Fmi2Status.warning)
        self.report(f"per-sample arithmetic: {scv_qmm.kernels.describe()}")
        self._h_ok = None
        self._publish_initial()
        return []

    def _publish_initial(self) -> None:
        u = self._ctl.initial_command()
        self.delta_f, self.delta_c = float(u[0]), float(u[1])
        self.gamma, self.solve_time = 0.0, 0.0
        self.status = int(scv_qmm.Status.NOT_STARTED)
        self.z_ref_applied, self.governed = float(self.z_ref), False
        self.aug_level = -1.0

    def on_step(self, t: float, h: float):
        if (h, self.Ts) != self._h_ok:   # else the step accepted last time: checked then
            if not math.isclose(h, self.Ts, rel_tol=1e-9, abs_tol=1e-12):
                return (f"communication step {h} s differs from the sample time Ts = {self.Ts} "
                        f"s; this controller computes exactly one sample per doStep")
            self._h_ok = (h, self.Ts)
        pi = (self.pi1_in, self.pi3_in) if self.scheduling == "input" else None
        r = self._ctl.step(t, x_meas=(self.z, self.w, self.theta, self.q), z_ref=self.z_ref, pi=pi)
        u, p = r.u, r.pi
        reals = (float(u[0]), float(u[1]), float(r.gamma), float(r.solve_time),
                 float(r.z_ref_applied), float(p[0]), float(p[1]), float(r.aug_level))
        (self.delta_f, self.delta_c, self.gamma, self.solve_time, self.z_ref_applied,
         self.pi1, self.pi3, self.aug_level) = reals          # the order of _REAL_OUTPUTS
        self.status, self.governed = int(r.status), bool(r.governed)
        if not all(map(math.isfinite, reals)):   # never a NaN/inf output with fmi2OK
            bad = [n for n, v in zip(_REAL_OUTPUTS, reals) if not math.isfinite(v)]
            return f"t={t:.3f}: outputs {', '.join(bad)} are not finite; the sample is discarded"
        for warn, msg in self._ctl.pop_notices():
            if warn:
                self.report(f"t={t:.3f}: warning: {msg}", Fmi2Status.warning)
            else:
                self.report(f"t={t:.3f}: {msg}")
        if r.status != 0:
            self.report(f"t={t:.3f}: status {int(r.status)} ({scv_qmm.Status(r.status).name}): "
                        f"{r.detail}")
        return None

    def core_state(self) -> bytes:
        return self._ctl.get_state()

    def restore_core_state(self, data: bytes) -> None:
        if self._ctl is None:
            with self._own_data():
                self._ctl = make_controller(self._settings())
        self._ctl.set_state(data)
