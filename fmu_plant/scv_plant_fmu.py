"""FMI 2.0 Co-Simulation adapter of the supercavitating-vehicle plant (``SupercavPlant``).

Only registers variables and maps FMI calls onto :mod:`scv_plant`; all physics live in the core.
Built by ``build_fmus.py``, which vendors the hardened FMI layer as ``scv_plant_fmi``.

Semantics
---------
* Inputs ``delta_f``, ``delta_c`` are held over each communication step (zero-order hold).
* Outputs are the state at the end of the step; the planing quantities (F_p, contact, pi1, pi3,
  h_imm, alpha, Delta) are evaluated at that time with the delayed state at t - tau.
* ``dt`` (default 0.5 ms) is the *maximum* internal RK4 step: a communication step ``h`` is
  integrated in ``n = ceil(h / dt)`` equal substeps of ``h / n`` (exactly ``dt`` when ``dt``
  divides ``h``), so every step ends exactly at ``t + h`` and any ``h > 0`` is accepted
  (canHandleVariableCommunicationStepSize = true; see docs/plant.md). When ``dt`` does not
  divide ``h``, the first such doStep of an instance logs a warning naming the substep used
  (and answers fmi2Warning); later ones are not reported again.
* Non-finite inputs are refused by the FMU's C shim at fmi2SetReal (fmi2Error; no shim, no FMI
  argument check: docs/fmi-import.md#windows); non-physical parameters are reported at
  fmi2ExitInitializationMode (fmi2Error) and every doStep is discarded until the instance is
  reset.
"""
from __future__ import annotations

import dataclasses
import math

from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status
from scv_plant_fmi.hardened import HardenedSlave as Fmi2Slave
from scv_plant_fmi.hardened import VarSpec

import scv_plant
import scv_plant.compiled


def _par(name, start, unit, description, vmin=None, vmax=None):
    return VarSpec(name, "Real", "parameter", "fixed", start, unit, description, vmin, vmax)


def _out(name, unit, description, kind="Real"):
    var = "discrete" if kind == "Integer" else "continuous"
    start = 0 if kind == "Integer" else 0.0
    return VarSpec(name, kind, "output", var, start, unit if kind == "Real" else None, description)


_D = scv_plant.VehicleParams()

VARIABLES = (
    VarSpec("delta_f", "Real", "input", "continuous", 0.0, "rad", "fin deflection", -math.pi / 2, math.pi / 2),
    VarSpec("delta_c", "Real", "input", "continuous", 0.0, "rad", "cavitator deflection", -math.pi / 2, math.pi / 2),
    _out("z", "m", "depth of the cavitator (positive down)"),
    _out("w", "m/s", "vertical velocity at the nose (positive down)"),
    _out("theta", "rad", "pitch angle (positive nose-up)"),
    _out("q", "rad/s", "pitch rate"),
    _out("F_p", "m/s2", "normalised planing force (force per mass unit m rho pi R^2 L)"),
    _out("contact", None, "planing contact: -1 top, 0 inside the cavity, +1 bottom", "Integer"),
    _out("pi1", "1/s2", "LPV scheduling parameter pi1 = V^2 gamma1 / (m L)"),
    _out("pi3", "1/s2", "LPV scheduling parameter pi3 = pi1 gamma2 / gamma3"),
    _out("h_imm", "1", "normalised immersion h' of the transom (0 inside the cavity)"),
    _out("alpha", "rad", "planing angle (0 inside the cavity)"),
    _out("Delta", "m", "transom offset from the delayed cavity axis z + L theta - z(t - tau)"),
    _out("Rc", "m", "cavity radius at the planing location (k_Rc applied)"),
    _out("dRc", "m/s", "cavity contraction rate dRc/dt at the planing location (k_Rc applied)"),
    _par("z0", 0.0, "m", "initial depth (pre-history is held at the initial state)"),
    _par("w0", 0.0, "m/s", "initial vertical velocity"),
    _par("theta0", 0.0, "rad", "initial pitch angle"),
    _par("q0", 0.0, "rad/s", "initial pitch rate"),
    _par("dt", 0.0005, "s", "maximum internal RK4 step: a communication step h takes n = ceil(h/dt) "
         "equal substeps h/n (= dt when dt divides h; a warning at the first step where it "
         "does not)", 0.0),
    _par("u_limit", 0.0, "rad", "optional actuator limit |delta| <= u_limit; 0 = inputs applied as given", 0.0),
) + tuple(
    # the vehicle parameters, declared from scv_plant.VehicleParams' fields (one place)
    VarSpec(f.name, "Real", "parameter", "fixed", getattr(_D, f.name), f.metadata["fmu"][0],
            f.metadata["fmu"][1], f.metadata["fmu"][2])
    if not isinstance(f.default, bool) else
    VarSpec(f.name, "Boolean", "parameter", "fixed", f.default, None, f.metadata["fmu"][1])
    for f in dataclasses.fields(scv_plant.VehicleParams))


_REAL_OUTPUTS = tuple(v.name for v in VARIABLES if v.causality == "output" and v.kind == "Real")


class SupercavPlant(Fmi2Slave):
    """Pitch-plane supercavitating vehicle with the delayed planing force (memory effect)."""

    author = "supercav-cosim"
    description = ("Supercavitating vehicle (Dzielski-Kurdila benchmark) with the planing force's "
                   "memory effect tau = L/V, fixed-step RK4 with an internal delay buffer")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.008)
    VARIABLES = VARIABLES

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._sim = None
        self._substep_reported = False
        self._h_checked = None   # the last communication step checked against dt

    def _params(self) -> "scv_plant.VehicleParams":
        return scv_plant.VehicleParams(**{
            f.name: bool(getattr(self, f.name)) if isinstance(f.default, bool)
            else getattr(self, f.name) for f in dataclasses.fields(scv_plant.VehicleParams)})

    def on_initialize(self) -> list:
        params = self._params()
        problems = list(params.problems())
        if problems:
            return problems
        try:
            self._sim = scv_plant.PlantSimulator(
                params, x0=(self.z0, self.w0, self.theta0, self.q0), dt=self.dt,
                u_limit=self.u_limit if self.u_limit > 0.0 else None)
        except scv_plant.PlantError as exc:
            return [str(exc)]
        self._substep_reported = False
        self._h_checked = None
        self.report(f"contact-free chunks: {scv_plant.compiled.describe()}")
        self._publish()
        return []

    def _report_substep(self, h: float) -> None:
        """Warn once per instance when ``dt`` does not divide the communication step."""
        if h == self._h_checked or self._substep_reported:
            return                   # the same h as the last step: already checked
        self._h_checked = h
        n = scv_plant.substep_count(h, self.dt)
        if math.isclose(h / n, self.dt, rel_tol=1e-9):
            return
        self._substep_reported = True
        self.report(f"dt = {self.dt!r} s does not divide the communication step h = {h!r} s: "
                    f"integrated in {n} RK4 substeps of {h / n!r} s (the largest substep <= dt "
                    f"that divides h; docs/plant.md); later steps are not reported",
                    Fmi2Status.warning)

    def on_step(self, t: float, h: float):
        # u and h are not checked here: the shim refused non-finite or out-of-range inputs at
        # fmi2SetReal and h <= 0 at fmi2DoStep, and the core checks them again (the only check
        # where no shim is in front: pythonfmu's win64 binary, docs/fmi-import.md#windows)
        if h != self._h_checked and not self._substep_reported:
            self._report_substep(h)
        try:
            self._sim.step(u=(self.delta_f, self.delta_c), h=h)
        except scv_plant.PlantError as exc:
            return str(exc)
        # never a NaN/inf output with fmi2OK (the published values; contact is an int)
        if not all(map(math.isfinite, self._publish())):
            bad = [n for n in _REAL_OUTPUTS if not math.isfinite(getattr(self, n))]
            return (f"t={t + h:.6g}: outputs {', '.join(bad)} are not finite (the state left "
                    "the model's range); the step is discarded")
        return None

    def _publish(self) -> tuple:
        """Set the output variables from the core; returns their values (contact included)."""
        v = self._sim.output_values()[:13]   # PlantOutputs' order, without the delayed values
        (self.z, self.w, self.theta, self.q, self.F_p, self.contact, self.pi1, self.pi3,
         self.h_imm, self.alpha, self.Rc, self.dRc, self.Delta) = v
        return v

    def core_state(self) -> bytes:
        return self._sim.get_state()

    def restore_core_state(self, data: bytes) -> None:
        if self._sim is None:
            self._sim = scv_plant.PlantSimulator(
                self._params(), x0=(self.z0, self.w0, self.theta0, self.q0), dt=self.dt,
                u_limit=self.u_limit if self.u_limit > 0.0 else None)
        self._sim.set_state(data)
        self._publish()
