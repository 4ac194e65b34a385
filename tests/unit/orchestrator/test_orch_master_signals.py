"""The master with mock slaves under orchestrator.signals: a signal during an FMI call is held
off and delivered between steps; every slave is terminated (issue 16)."""

from __future__ import annotations

import os
import signal

import pytest
from orch_testkit import CTRL_U, PLANT_U, PLANT_Y, CTRL_Y, loop_pair

from orchestrator import signals
from orchestrator.master import Master
from orchestrator.plan import Link, MasterConfig


def config(n_steps: int = 50) -> MasterConfig:
    return MasterConfig(start_time=0.0, step_size=0.1, n_steps=n_steps,
                        order=("controller", "plant"),
                        links=(Link(PLANT_Y, CTRL_Y), Link(CTRL_U, PLANT_U)))


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_inside_do_step_stops_the_run_after_that_step(signum):
    log: list = []
    slaves = loop_pair(log)
    inner = slaves["plant"]._step

    def step_and_signal(slave, t, h):
        inner(slave, t, h)
        if abs(t - 0.7) < 1e-9:
            os.kill(os.getpid(), signum)        # arrives while "inside the FMU"
            log.append(("plant", "after-kill", t))

    slaves["plant"]._step = step_and_signal
    with signals.deferred():
        outcome = Master(slaves, config()).run()
    assert outcome.stop is not None and outcome.stop.status == "interrupted"
    assert outcome.stop.signum == signum and outcome.stop.instance is None
    assert outcome.steps_done == 8 and outcome.final_time == pytest.approx(0.8)
    assert ("plant", "after-kill", pytest.approx(0.7)) in log   # the step itself completed
    assert [e for e in log if e[1] == "terminate"] == [("controller", "terminate"),
                                                       ("plant", "terminate")]
    assert signals.pending() is None


def test_a_signal_nobody_consumed_is_raised_when_the_block_ends():
    with pytest.raises(signals.Interrupted) as err:
        with signals.deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            assert signals.pending() == signal.SIGTERM
    assert err.value.signum == signal.SIGTERM and signals.exit_status(err.value.signum) == 143


def test_outside_a_run_a_signal_raises_at_once_and_a_second_one_inside_too():
    with pytest.raises(signals.Interrupted):
        with signals.handled():
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10**6):
                pass
    with pytest.raises(signals.Interrupted):
        with signals.deferred():
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)          # the way out of a hung FMU
            for _ in range(10**6):
                pass
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
