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
from scv_qmm.datafiles import using_data_dir
from scv_qmm.factory import make_controller

_S = scv_qmm.ControllerSettings()
_MODES = scv_qmm.settings.MODES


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
    _par("Ts", _S.Ts, "s", "sample time (the communication step must equal it)", 0.0),
    _par("u_max", _S.u_max, "rad", "absolute input bound |delta| <= u_max (both channels)", 0.0),
    _par("q1_z", _S.q1[0], "1", "state weight Q1 on z", 0.0),
    _par("q1_w", _S.q1[1], "1", "state weight Q1 on w", 0.0),
    _par("q1_theta", _S.q1[2], "1", "state weight Q1 on theta", 0.0),
    _par("q1_q", _S.q1[3], "1", "state weight Q1 on q", 0.0),
    _par("r_f", _S.r[0], "1", "input weight R on delta_f", 0.0),
    _par("r_c", _S.r[1], "1", "input weight R on delta_c", 0.0),
    _str("polytope", _S.polytope, "vertex set of the LPV model: 'box' (the paper's) or 'hull'",
         ("box", "hull")),
    _str("reference", _S.reference, "reference shaping: quintic, rate_limit, governor or raw",
         ("quintic", "rate_limit", "governor", "raw")),
    _str("scheduling", _S.scheduling, "where pi1/pi3 come from: 'measured' (own cavity model) or 'input'",
         ("measured", "input")),
    _str("fallback", _S.fallback, "law when a sample is not certified: last_gain (saturated F x) or trim",
         ("last_gain", "trim")),
    _str("mode", _S.mode, "online mode: 'realtime_augmented' (default: certified precomputed "
         "shapes backed by the augmented-state sets; latency 0 and 1), 'realtime' (the "
         "shapes alone), 'exact' (LMIs solved every sample), 'augmented' (offline nested "
         "augmented-state sets), 'exact_augmented' (exact backed by the sets); "
         "realtime and exact certify latency 0 only", _MODES),
    _str("command_latency", _S.command_latency, "samples between the measurement and the "
         "command taking effect: 'auto' (detected; the design certified for it runs), '0' "
         "(Gauss-Seidel masters) or '1' (Jacobi masters, targets that latch at the next tick)",
         ("auto", "0", "1")),
    VarSpec("initial_gain", "Boolean", "parameter", "fixed", _S.initial_gain, None,
            "certify a fallback gain at initialisation so 'last_gain' has one from k = 0"),
    VarSpec("governor_iters", "Integer", "parameter", "fixed", _S.governor_iters, None,
            "bisection steps of the reference governor"),
    _par("k_Rc", _S.k_Rc, "1", "cavity-radius scale assumed by the design model", 0.0),
    _par("Tm", _S.Tm, "s", "shortest manoeuvre time of the quintic reference", 0.0),
    _par("ff_fraction", _S.ff_fraction, "1", "largest share of the input margin the quintic "
         "feed-forward may take (larger steps get longer manoeuvres)", 0.0),
    _par("rate", _S.rate, "m/s", "rate limit of the rate-limited reference", 0.0),
    _par("V", _S.V, "m/s", "design-model forward speed", 0.0),
    _par("L", _S.L, "m", "design-model vehicle length", 0.0),
    _par("R", _S.R, "m", "design-model vehicle radius", 0.0),
    _par("Rn", _S.Rn, "m", "design-model cavitator radius", 0.0),
    _par("m", _S.m, "1", "design-model density ratio", 0.0),
    _par("n", _S.n, "1", "design-model fin effectiveness", 0.0),
    _par("sigma", _S.sigma, "1", "design-model cavitation number", 0.0),
    _par("Cx0", _S.Cx0, "1", "design-model cavitator drag coefficient", 0.0),
    _par("g", _S.g, "m/s2", "design-model gravitational acceleration"),
)

_REAL_OUTPUTS = tuple(v.name for v in VARIABLES if v.causality == "output" and v.kind == "Real")
_SETTING_NAMES = ("Ts", "u_max", "polytope", "reference", "scheduling", "fallback", "mode",
                  "command_latency", "initial_gain", "governor_iters", "k_Rc", "Tm",
                  "ff_fraction", "rate",
                  "V", "L", "R", "Rn", "m", "n", "sigma", "Cx0", "g")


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

    def _own_data(self):
        """Context reading the core's tables from this instance's resources, not the module's."""
        if self.resource_dir is None:
            return contextlib.nullcontext()
        return using_data_dir(self.resource_dir / "scv_qmm" / "data")

    def _settings(self) -> "scv_qmm.ControllerSettings":
        values = {name: getattr(self, name) for name in _SETTING_NAMES}
        values["q1"] = (self.q1_z, self.q1_w, self.q1_theta, self.q1_q)
        values["r"] = (self.r_f, self.r_c)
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
        if not math.isclose(h, self.Ts, rel_tol=1e-9, abs_tol=1e-12):
            return (f"communication step {h} s differs from the sample time Ts = {self.Ts} s; "
                    f"this controller computes exactly one sample per doStep")
        pi = (self.pi1_in, self.pi3_in) if self.scheduling == "input" else None
        r = self._ctl.step(t, x_meas=(self.z, self.w, self.theta, self.q), z_ref=self.z_ref, pi=pi)
        self.delta_f, self.delta_c = float(r.u[0]), float(r.u[1])
        self.gamma, self.solve_time, self.status = float(r.gamma), float(r.solve_time), int(r.status)
        self.z_ref_applied, self.governed = float(r.z_ref_applied), bool(r.governed)
        self.pi1, self.pi3 = float(r.pi[0]), float(r.pi[1])
        self.aug_level = float(r.aug_level)
        bad = [n for n in _REAL_OUTPUTS if not math.isfinite(getattr(self, n))]
        if bad:                      # never a NaN/inf output with fmi2OK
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
