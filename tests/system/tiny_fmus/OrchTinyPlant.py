"""Tiny test plant for the orchestrator's FMU-free system tests (pythonfmu, no numpy).

z' = k * delta_f (explicit Euler over each communication step), contact = 1 while z > z_contact.
``discard_at`` / ``fail_at`` (>= 0) make doStep discard (return False) or raise (fmi2Fatal) once
the communication point reaches that time. ``busy_s`` (> 0) makes each doStep spin in Python
code for that long, so that a signal arrives inside an FMI call (the signal tests).
``kill_parent_at`` (>= 0) kills the process that started this one with SIGKILL once the
communication point reaches that time (a Dask worker lost in the middle of its task); with
``kill_marker`` set, only when that file does not exist yet (it is created first), so a re-run
of the same task goes through.
"""

import os
import signal
import time

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status


class OrchTinyPlant(Fmi2Slave):
    author = "orchestrator tests"
    description = "tiny integrator plant for orchestrator tests"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.delta_f = 0.0
        self.z = 0.0
        self.contact = 0
        self.k = 1.0
        self.z0 = 0.0
        self.z_contact = 1.0e9
        self.discard_at = -1.0
        self.fail_at = -1.0
        self.label = "none"
        self.busy_s = 0.0
        self.kill_parent_at = -1.0
        self.kill_marker = ""
        par = Fmi2Causality.parameter
        fixed, tunable = Fmi2Variability.fixed, Fmi2Variability.tunable
        self.register_variable(Real("delta_f", causality=Fmi2Causality.input))
        self.register_variable(Real("z", causality=Fmi2Causality.output))
        self.register_variable(Integer("contact", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete))
        self.register_variable(Real("k", causality=par, variability=tunable))
        self.register_variable(Real("z0", causality=par, variability=fixed))
        self.register_variable(Real("z_contact", causality=par, variability=fixed))
        self.register_variable(Real("discard_at", causality=par, variability=fixed))
        self.register_variable(Real("fail_at", causality=par, variability=fixed))
        self.register_variable(String("label", causality=par, variability=fixed))
        self.register_variable(Real("busy_s", causality=par, variability=fixed))
        self.register_variable(Real("kill_parent_at", causality=par, variability=fixed))
        self.register_variable(String("kill_marker", causality=par, variability=fixed))

    def exit_initialization_mode(self):
        self.z = self.z0
        self.log(f"initialised z0={self.z0} label={self.label}")

    def do_step(self, current_time, step_size):
        if 0.0 <= self.discard_at <= current_time + 1e-12:
            self.log(f"discarding the step at t={current_time}", Fmi2Status.discard)
            return False
        if 0.0 <= self.fail_at <= current_time + 1e-12:
            raise RuntimeError(f"tiny plant failure at t={current_time}")
        if 0.0 <= self.kill_parent_at <= current_time + 1e-12:
            self.kill_parent_at = -1.0
            if not self.kill_marker or not os.path.exists(self.kill_marker):
                if self.kill_marker:
                    open(self.kill_marker, "w").close()
                os.kill(os.getppid(), signal.SIGKILL)
        until = time.perf_counter() + self.busy_s
        while time.perf_counter() < until:   # Python bytecode: a handler would run in here
            pass
        self.z += step_size * self.k * self.delta_f
        self.contact = 1 if self.z > self.z_contact else 0
        return True
