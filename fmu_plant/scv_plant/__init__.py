"""Numpy-only physics core of the supercavitating-vehicle plant (no FMI imports).

Longitudinal Dzielski-Kurdila benchmark with the planing force's memory effect (delay
``tau = L/V``), gravity, trim, the time-delay LPV scheduling parameters and a fixed-step RK4
simulator with its own delay history.  The contract is ``shared/spec/vehicle-model.md``; the
design and measured accuracy are in ``docs/plant.md``.

References
----------
.. [1] J. Dzielski and A. Kurdila, "A benchmark control problem for supercavitating vehicles and
   an initial investigation of solutions", Journal of Vibration and Control 9 (2003) 791-804.
.. [2] B. Vanek, J. Bokor, G. Balas and R. Arndt, "Longitudinal motion control of a high-speed
   supercavitation vehicle", Journal of Vibration and Control 13 (2007) 159-184.
"""

from .cavity import logvinovich
from .dynamics import rhs, trim_inputs, trim_state
from .errors import InputError, ParameterError, PlantError, StateError
from .history import DelayBuffer, hermite
from .integrator import rk4_step, substep_count
from .lpv import PI1_BOX, PI3_BOX, LPVMatrices, lpv_matrices, scheduling
from .params import (
    PlantConstants, VehicleParams, cavity, damping_matrix, gravity_force, input_matrix,
    mass_matrix,
)
from .planing import BOTTOM, INSIDE, TOP, Planing, gamma1, planing, planing_force
from .simulator import PlantOutputs, PlantSimulator

__all__ = [
    "VehicleParams", "PlantSimulator", "PlantOutputs", "PlantError", "ParameterError",
    "InputError", "StateError", "trim_inputs", "trim_state", "cavity", "logvinovich", "planing",
    "planing_force", "Planing", "gamma1", "rhs", "lpv_matrices", "LPVMatrices", "scheduling",
    "mass_matrix", "damping_matrix", "input_matrix", "gravity_force", "PlantConstants",
    "DelayBuffer", "hermite", "rk4_step", "substep_count", "BOTTOM", "TOP", "INSIDE", "PI1_BOX",
    "PI3_BOX",
]
