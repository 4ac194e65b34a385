"""Accuracy of the 0.5 ms RK4 plant against much finer, independent solutions.

Scenario: trim at x = 0, plus a 1 deg cavitator kick at the communication points t_k < 0.1 s
(13 steps of 8 ms = 0.104 s), 0.4 s long.  The open-loop vehicle is unstable, so the kick sends it
into repeated planing contact on both walls (checked below, no larger kick needed).  Every 8 ms
state and the planing force must agree within 0.5 % of the signal's range with

* the same simulator at dt = 0.05 ms (internal step / 10), and
* scipy's DOP853 (rtol 1e-11) solving the DDE by the method of steps with dense output.
"""

from __future__ import annotations

import numpy as np
import pytest

from plant_helpers import dde_reference, kick_inputs, run_sim
from scv_plant import VehicleParams

TOL = 0.005  # fraction of each signal's range
NAMES = ("z", "w", "theta", "q", "F_p")


def _rel_err(sig: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.abs(sig - ref).max(axis=0) / np.ptp(ref, axis=0)


@pytest.fixture(scope="module", params=[1.0, 0.8], ids=["nominal", "k_Rc=0.8"])
def runs(request):
    p = VehicleParams(k_Rc=request.param)
    useq = kick_inputs(p)
    xs, extra, _ = run_sim(p, useq)
    fine, fine_extra, _ = run_sim(p, useq, dt=0.00005)
    ref_x, ref_fp = dde_reference(p, useq)
    coarse = np.column_stack([xs, extra[:, 0]])
    return {
        "coarse": coarse, "contact": extra[:, 1],
        "fine": np.column_stack([fine, fine_extra[:, 0]]),
        "ivp": np.column_stack([ref_x, ref_fp]),
    }


def test_scenario_has_planing_contact_on_both_walls(runs):
    c = runs["contact"]
    assert (c == 1).sum() >= 5 and (c == -1).sum() >= 5


@pytest.mark.parametrize("ref", ["fine", "ivp"])
def test_within_half_percent_of_range(runs, ref):
    err = _rel_err(runs["coarse"], runs[ref])
    assert (err < TOL).all(), dict(zip(NAMES, err))


def test_references_agree_with_each_other(runs):
    """Fine RK4 and DOP853 are independent: their agreement bounds the reference error."""
    err = _rel_err(runs["fine"], runs["ivp"])
    assert (err < 1e-4).all(), dict(zip(NAMES, err))
