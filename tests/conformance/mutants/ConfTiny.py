"""Tiny pythonfmu FMU for the conformance suite's mutation tests (no numpy).

y' = k u (explicit Euler per communication step) plus a hidden step counter that enters y, so an
FMU state that forgets the counter replays differently. ``FAULT`` is replaced when a mutant is
built (tests/conformance/test_mutations.py); ``none`` is the conformant control.
"""

import json

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real

FAULT = "none"


class ConfTiny(Fmi2Slave):
    author = "conformance mutation tests"
    description = "tiny integrator for conformance mutation tests"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.k = 1.0
        self.count = 0  # hidden state: not a registered variable
        self.initializing = False
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                    getter=self._get_y))
        self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))

    def _get_y(self):
        if FAULT == "state_machine" and self.initializing:
            raise RuntimeError("y is not available in Initialization Mode")  # 4.2.4 allows it
        return self.y

    def enter_initialization_mode(self):
        self.initializing = True

    def exit_initialization_mode(self):
        self.initializing = False

    def do_step(self, current_time, step_size):
        self.count += 1
        self.y += step_size * self.k * self.u + 1e-3 * self.count
        if FAULT == "nan_output" and self.count >= 2:
            self.y = float("nan")  # and still answer fmi2OK
        return True

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        if FAULT != "state_lossy":
            state["count"] = self.count
        return state

    @staticmethod
    def _fmu_state_to_bytes(state):
        data = json.dumps(state).encode("utf-8")
        return data[:-1] if FAULT == "state_bytes" else data  # truncated: not restorable
