"""Closed loop on the nonlinear plant (plant core when available, LPV delay stand-in else)."""
from __future__ import annotations

import numpy as np
import pytest

from qmm_harness import LPVDelayPlant, closed_loop, make_plant
from scv_qmm import ControllerSettings, from_settings, Status

U20 = np.deg2rad(20.0)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["realtime_augmented", "realtime", "exact"])  # the first: default
@pytest.mark.parametrize("k_Rc", [1.0, 0.8, 1.2])
def test_default_configuration_runs_the_paper_step(k_Rc, mode):
    """1 m depth step from rest: settles within 2 %, no fallback, no planing, |delta| <= 20."""
    ctl = from_settings(ControllerSettings() if mode == "realtime_augmented"
                        else ControllerSettings(mode=mode))
    assert ctl.settings.mode == mode
    run = closed_loop(ctl, make_plant(k_Rc), z_target=1.0, T=2.5)
    assert run.t.size == 312                 # ran to the end (no divergence abort)
    assert np.all(run.status == Status.CERTIFIED), np.unique(run.status, return_counts=True)
    assert np.all(np.abs(run.u) <= U20 + 1e-12)
    ts = run.settling_time(1.0)
    assert ts < 1.2, ts                      # spec prototype: 0.86 s
    assert run.overshoot(1.0) < 0.1
    assert abs(run.x[-1, 0] - 1.0) < 1e-3
    assert run.last_contact() < 0            # no planing contact at all
    assert np.abs(run.u[:, 0]).max() < np.deg2rad(10.0)


def test_linear_stand_in_short_transient():
    """Fast check on the LPV delay stand-in: the first 0.4 s of the step is certified."""
    ctl = from_settings(ControllerSettings())
    run = closed_loop(ctl, LPVDelayPlant(1.0), z_target=1.0, T=0.4)
    assert np.all(run.status == Status.CERTIFIED)
    assert 0.2 < run.x[-1, 0] < 0.45        # quintic: z_r(0.4) = 0.317
    assert np.all(np.isfinite(run.u)) and np.all(np.abs(run.u) <= U20)


@pytest.mark.slow
def test_raw_paper_setup_without_gain_holds_trim():
    """Raw 1 m step: infeasible from k = 0, no certified gain ever -> trim, stays at z = 0."""
    ctl = from_settings(ControllerSettings(mode="realtime", reference="raw", initial_gain=False))
    run = closed_loop(ctl, make_plant(1.0), z_target=1.0, T=0.4)
    assert np.all(run.status == Status.NO_GAIN)
    assert np.abs(run.x[:, 0]).max() < 1e-9
    np.testing.assert_allclose(run.u, np.tile(ctl.model.u_trim, (run.t.size, 1)))


@pytest.mark.slow
def test_raw_paper_setup_with_last_gain_fallback_diverges():
    """Raw 1 m step with an initial certified gain: saturated fallback, violent planing."""
    ctl = from_settings(ControllerSettings(mode="realtime", reference="raw"))  # initial_gain
    run = closed_loop(ctl, make_plant(1.0), z_target=1.0, T=3.0)
    assert np.all(run.status != Status.CERTIFIED)
    assert np.all(np.isfinite(run.u)) and np.all(np.abs(run.u) <= U20 + 1e-12)
    assert run.last_contact() > 0
    assert np.abs(run.x[:, 0] - 1.0).max() > 5.0       # no convergence: divergence


@pytest.mark.slow
def test_rate_limited_reference_is_certified():
    ctl = from_settings(ControllerSettings(reference="rate_limit", rate=0.1))
    run = closed_loop(ctl, make_plant(1.0), z_target=1.0, T=0.8)
    assert np.all(run.status == Status.CERTIFIED)
    np.testing.assert_allclose(run.z_applied[-1], 0.1 * 0.8, atol=1e-3)
    assert abs(run.x[-1, 0] - run.z_applied[-1]) < 0.01


@pytest.mark.slow
def test_reference_governor_moves_only_as_far_as_certified():
    ctl = from_settings(ControllerSettings(reference="governor", governor_iters=6))
    run = closed_loop(ctl, make_plant(1.0), z_target=1.0, T=0.16)
    assert np.all(run.status == Status.CERTIFIED)
    assert np.all(np.diff(run.z_applied) >= 0) and 0.0 < run.z_applied[-1] < 1.0


@pytest.mark.slow
def test_disturbance_outside_the_certified_set_recovers_with_the_fallback():
    """w0 = 1 m/s (certified radius about 0.4 m/s): saturated last-gain fallback, brief
    planing, then certified again and back at the set point (evidence, not a guarantee)."""
    ctl = from_settings(ControllerSettings(mode="realtime"))
    run = closed_loop(ctl, make_plant(1.0, x0=(0.0, 1.0, 0.0, 0.0)), z_target=0.0, T=1.0)
    assert np.any(run.status != Status.CERTIFIED)
    assert np.all(run.status[-50:] == Status.CERTIFIED)
    assert np.abs(run.x[:, 0]).max() < 0.1 and abs(run.x[-1, 0]) < 1e-3
    assert np.all(np.abs(run.u) <= U20 + 1e-12)
