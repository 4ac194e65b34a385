"""From settings to parts: the one place where a mode name becomes a controller.

:func:`from_settings` builds the latency-0 pipeline (:class:`~scv_qmm.controller.QMMController`)
of ``settings.mode``; :func:`make_controller` composes it with the latency-1 design and the
latency detector (:class:`~scv_qmm.latency_controller.LatencyAwareController`), which is what
the FMU and every user runs. The mode table :data:`PARTS` is read here, at construction, and
nowhere else.

Design time stays apart from run time: when the shipped real-time table does not fit the
settings, :func:`solver_for` calls the design module (:mod:`scv_qmm.realtime_design`, cvxpy)
explicitly and warns (:class:`~scv_qmm.realtime.RealtimeTableWarning`, logged by the FMU);
the step path never imports it.
"""
from __future__ import annotations

import functools
import time
import warnings

from .backup import AugmentedBackup, load_for
from .controller import QMMController
from .exact import ExactStrategy
from .latency_controller import CERTIFIES, LATENCY1_POLYTOPE, LatencyAwareController
from .model import DesignModel
from .online import OnlineSolve
from .polytope import Polytope
from .realtime import RealtimeStrategy, RealtimeTableWarning
from .realtime_table import REGENERATE, design_mismatch, load_table, table_path
from .reference import ConstantPlanner, QuinticPlanner, RateLimitPlanner
from .settings import ControllerSettings, SettingsError
from .solver import Solver

__all__ = ["PARTS", "from_settings", "make_controller", "solver_for", "planner_for"]

PARTS = {"exact": ("exact", False), "realtime": ("realtime", False),
         "augmented": (None, True), "exact_augmented": ("exact", True),
         "realtime_augmented": ("realtime", True)}
"""``mode`` -> (online solver or None, backed by the stored augmented sets)."""


def validated(settings: ControllerSettings | None) -> ControllerSettings:
    """``settings`` (default ``ControllerSettings()``) if valid, else :class:`SettingsError`
    listing every problem."""
    s = ControllerSettings() if settings is None else settings
    if not isinstance(s, ControllerSettings):
        raise SettingsError(f"settings must be ControllerSettings, got {type(s).__name__}")
    probs = s.problems()
    if probs:
        raise SettingsError("invalid ControllerSettings: " + "; ".join(probs))
    return s


def design_model(s: ControllerSettings) -> DesignModel:
    """The controller's design model of the settings' vehicle."""
    return DesignModel.of(s.vehicle)


def from_settings(settings: ControllerSettings | None = None) -> QMMController:
    """The latency-0 pipeline of ``settings.mode`` (validated; :class:`SettingsError` else)."""
    t0 = time.perf_counter()
    s = validated(settings)
    model = design_model(s)
    polytope = Polytope(s.polytope, model, s.Ts)
    vertices = [(v.Phi, v.Gd, v.G) for v in polytope.models]
    solver_name, with_sets = PARTS[s.mode]
    online = None
    if solver_name is not None:
        online = OnlineSolve(solver_for(solver_name, s, vertices), vertices, s.delay,
                             s.cert_tol, s.norm_floor,
                             ConstantPlanner(model, s.u_max_vec).point(0.0), s.u_max_vec)
    backup = AugmentedBackup(load_for(s, polytope), s.fallback) if with_sets else None
    ctl = QMMController(s, model, polytope, online, backup, planner_for(s, model),
                        s.governor_iters if s.reference == "governor" else None, s.fallback)
    if s.initial_gain:
        ctl.initial_gain()
    ctl.build_time = time.perf_counter() - t0
    return ctl


def make_controller(settings: ControllerSettings | None = None) -> LatencyAwareController:
    """The controller for ``settings``: every mode, every ``command_latency``."""
    t0 = time.perf_counter()
    law0 = from_settings(settings)
    s = law0.settings
    law1 = None
    if 1 in CERTIFIES[s.mode]:
        s1 = s.replace(polytope=LATENCY1_POLYTOPE)
        design = load_for(s1, Polytope(LATENCY1_POLYTOPE, law0.model, s.Ts), latency=1)
        law1 = AugmentedBackup(design, s.fallback, name="latency-1 set")
    ctl = LatencyAwareController(law0, law1)
    ctl.build_time = time.perf_counter() - t0
    return ctl


def solver_for(name: str, s: ControllerSettings, vertices: list[tuple]) -> Solver:
    """The solver part ``name`` (``"exact"`` or ``"realtime"``) for the settings."""
    if name == "exact":
        return ExactStrategy.from_settings(s, vertices)
    path = table_path(s.polytope)
    table = load_table(path)
    diff = design_mismatch(table, s, vertices)
    if diff:
        from . import realtime_design  # design time, explicitly: needs the exact solver (cvxpy)
        warnings.warn(RealtimeTableWarning(
            f"realtime: the shipped table {path.name} was built for other settings "
            f"({'; '.join(diff)}); computing a {min(16, len(table.seeds))}-shape table "
            f"from its seeds at construction (about 1 s, certified, gamma not within the "
            f"shipped table's 2 %); ship a table for these settings with `{REGENERATE} "
            f"--polytope {s.polytope} --set NAME=VALUE ...` and rebuild the FMUs"),
            stacklevel=3)
        table = realtime_design.quick_table(s, vertices, table.seeds)
    return RealtimeStrategy.from_table(s, vertices, table)


def planner_for(s: ControllerSettings, model: DesignModel):
    """A maker of fresh reference planners of ``s.reference`` (the shaper part)."""
    u_max = s.u_max_vec
    if s.reference == "quintic":
        return functools.partial(QuinticPlanner, model, u_max, s.Tm, s.ff_fraction)
    if s.reference == "rate_limit":
        return functools.partial(RateLimitPlanner, model, u_max, s.rate, s.Ts)
    return functools.partial(ConstantPlanner, model, u_max)
