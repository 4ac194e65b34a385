"""Tiny test controller for the orchestrator's FMU-free system tests (pythonfmu, no numpy).

At each doStep from t: delta_f = clip(kp * (z_ref - z), -u_max, u_max) from the inputs at t,
status = 1 when clipped else 0, solve_time = 1e-3 (constant, for the metrics).
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String


class OrchTinyController(Fmi2Slave):
    author = "orchestrator tests"
    description = "tiny P controller for orchestrator tests"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.z = 0.0
        self.z_ref = 0.0
        self.delta_f = 0.0
        self.status = 0
        self.solve_time = 0.0
        self.kp = 10.0
        self.u_max = 1.0e9
        self.mode = "p"
        par, tunable = Fmi2Causality.parameter, Fmi2Variability.tunable
        self.register_variable(Real("z", causality=Fmi2Causality.input))
        self.register_variable(Real("z_ref", causality=Fmi2Causality.input))
        self.register_variable(Real("delta_f", causality=Fmi2Causality.output))
        self.register_variable(Integer("status", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete))
        self.register_variable(Real("solve_time", causality=Fmi2Causality.output))
        self.register_variable(Real("kp", causality=par, variability=tunable))
        self.register_variable(Real("u_max", causality=par, variability=tunable))
        self.register_variable(String("mode", causality=par, variability=Fmi2Variability.fixed))

    def exit_initialization_mode(self):
        self.log(f"controller initialised mode={self.mode}")

    def do_step(self, current_time, step_size):
        u = self.kp * (self.z_ref - self.z)
        if self.mode == "neg":
            u = -u
        self.status = 1 if abs(u) > self.u_max else 0
        self.delta_f = max(-self.u_max, min(self.u_max, u))
        self.solve_time = 1.0e-3
        return True
