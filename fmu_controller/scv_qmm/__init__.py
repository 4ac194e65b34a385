"""Quasi-min-max robust MPC core of the supercavitating-vehicle controller (numpy/scipy/cvxpy).

Public API::

    from scv_qmm import ControllerSettings, make_controller
    ctl = make_controller(ControllerSettings())   # every mode, certified at latency 0 and 1
    r = ctl.step(t_k, x_meas=(z, w, theta, q), z_ref=1.0)   # command for [t_k, t_k+Ts)

``from_settings(settings)`` builds the latency-0 pipeline of a mode alone
(:class:`QMMController`); ``make_controller`` composes it with the latency-1 design and the
latency detector. Both are in :mod:`scv_qmm.factory`, the one place where a mode name becomes
parts.

The package ships its own design model and never imports the plant core.

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
.. [2] Y. Lu, Y. Arkun, "Quasi-Min-Max MPC algorithms for LPV systems", Automatica 36 (2000).
.. [3] M. V. Kothare, V. Balakrishnan, M. Morari, "Robust constrained model predictive
   control using linear matrix inequalities", Automatica 32 (1996).
"""
from .controller import QMMController
from .factory import from_settings, make_controller
from .settings import ControllerSettings, SettingsError
from .status import Status, StepResult

__all__ = ["ControllerSettings", "QMMController", "SettingsError", "Status", "StepResult",
           "from_settings", "make_controller"]
