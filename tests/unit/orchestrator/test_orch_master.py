"""The master loop against mock slaves: coupling semantics, time grid, events, failures."""

from __future__ import annotations

import numpy as np
import pytest
from orch_testkit import (CTRL_R, CTRL_U, CTRL_Y, PLANT_U, PLANT_Y, MockSlave, integrator,
                          loop_pair)

from orchestrator.master import Master, Observer
from orchestrator.plan import Assignment, Link, MasterConfig, TimedEvent
from orchestrator.recorder import Recorder
from orchestrator.slave import SlaveState, StepStatus

LINKS = (Link(PLANT_Y, CTRL_Y), Link(CTRL_U, PLANT_U))
H = 0.1


def config(n: int = 5, **kw) -> MasterConfig:
    kw.setdefault("order", ("controller", "plant"))
    return MasterConfig(start_time=kw.pop("t0", 0.0), step_size=kw.pop("h", H), n_steps=n,
                        links=LINKS, **kw)


def run(slaves, cfg, refs=(PLANT_Y, CTRL_U, CTRL_R), decimation=1):
    rec = Recorder(refs, cfg.n_steps, decimation)
    outcome = Master(slaves, cfg, [rec]).run()
    return outcome, rec.table()


def steps(log, name):
    return [(e[2], e[3]) for e in log if e[0] == name and e[1] == "step"]


def test_gauss_seidel_controller_first_applies_command_within_the_same_step():
    """u_k = r - y_k acts over [t_k, t_k + h): y_{k+1} = y_k + h (r - y_k)."""
    outcome, table = run(loop_pair(y0=0.2), config(n=6))
    y = [0.2]
    for _ in range(6):
        y.append(y[-1] + H * (1.0 - y[-1]))
    assert outcome.completed and outcome.steps_done == 6
    np.testing.assert_allclose(table.column("plant.y"), y, rtol=0, atol=1e-15)
    # the row at t_k holds u_{k-1} (the controller's output after its step from t_{k-1})
    np.testing.assert_allclose(table.column("controller.u")[1:], 1.0 - np.array(y[:-1]),
                               atol=1e-15)


def test_jacobi_gives_the_plant_a_one_step_delayed_command():
    """Jacobi: the plant steps with u_{k-1} (u_{-1} = the controller's initial output 0)."""
    outcome, table = run(loop_pair(y0=0.2), config(n=6, scheme="jacobi"))
    y, u_prev = [0.2], 0.0
    for _ in range(6):
        u = 1.0 - y[-1]
        y.append(y[-1] + H * u_prev)
        u_prev = u
    np.testing.assert_allclose(table.column("plant.y"), y, atol=1e-15)
    assert outcome.completed


def test_gauss_seidel_plant_first_is_jacobi_like_for_the_plant():
    """Order plant then controller: the plant uses u_{k-1}, the controller sees y_{k+1}."""
    log: list = []
    _, table = run(loop_pair(log, y0=0.2), config(n=4, order=("plant", "controller")))
    y, u_prev = [0.2], 0.0
    for _ in range(4):
        y.append(y[-1] + H * u_prev)
        u_prev = 1.0 - y[-1]
    np.testing.assert_allclose(table.column("plant.y"), y, atol=1e-15)
    names = [e[0] for e in log if e[1] == "step"]
    assert names[:2] == ["plant", "controller"]


def test_time_is_an_integer_step_count_never_accumulated():
    log: list = []
    t0, h, n = 0.1, 0.1, 1000
    Master(loop_pair(log), config(n=n, t0=t0, h=h)).run()
    times = [t for t, _ in steps(log, "plant")]
    assert times == [t0 + k * h for k in range(n)]           # exact equality
    assert all(hh == h for _, hh in steps(log, "plant"))
    acc = t0
    for _ in range(n - 1):
        acc += h
    assert acc != times[-1]  # what t += h would have produced differs


def test_initialisation_sequence_and_value_phases():
    log: list = []
    slaves = loop_pair(log)
    pre = (Assignment(CTRL_R, 0.5),)
    init = (Assignment(PLANT_Y, 0.3),)
    Master(slaves, config(n=1, pre_init=pre, init=init)).run()
    calls = [(e[0], e[1]) + ((e[2],) if e[1] == "set" else ()) for e in log]
    i_setup = calls.index(("plant", "setup"))
    i_pre = calls.index(("controller", "set", (1,)))
    i_enter = calls.index(("plant", "enter"))
    i_init = calls.index(("plant", "set", (1,)))
    i_exit = calls.index(("controller", "exit"))
    assert i_setup < i_pre < calls.index(("controller", "enter")) < i_enter < i_init < i_exit
    assert log[0] == ("controller", "setup", 0.0, 0.1)
    # outputs propagated once after initialisation: controller.y holds the plant's initial y
    first_step = next(i for i, e in enumerate(log) if e[1] == "step")
    assert ("controller", "set", (0,), (0.3,)) in log[i_exit:first_step]


def test_event_is_applied_before_the_step_at_its_time_and_shows_in_that_row():
    log: list = []
    ev = TimedEvent(step=3, time=0.3, assignments=(Assignment(CTRL_R, 2.0),))
    _, table = run(loop_pair(log, r0=1.0), config(n=5, events=(ev,)))
    np.testing.assert_array_equal(table.column("controller.r"), [1, 1, 1, 2, 2, 2])
    i_set = log.index(("controller", "set", (1,), (2.0,)))
    ctrl_steps = [i for i, e in enumerate(log) if e[:2] == ("controller", "step")]
    assert log[ctrl_steps[2]][2] == pytest.approx(0.2) and ctrl_steps[2] < i_set < ctrl_steps[3]
    assert log[ctrl_steps[3]][2] == pytest.approx(0.3)


def test_event_at_start_acts_on_the_first_step():
    ev = TimedEvent(step=0, time=0.0, assignments=(Assignment(CTRL_R, 1.0),))
    _, table = run(loop_pair(r0=0.0), config(n=2, events=(ev,)))
    assert table.column("controller.r")[0] == 1.0
    assert table.column("plant.y")[1] == pytest.approx(H * 1.0)


def test_decimation_keeps_every_nth_point_and_the_last():
    _, table = run(loop_pair(), config(n=10), decimation=3)
    np.testing.assert_allclose(table.time, [0.0, 0.3, 0.6, 0.9, 1.0], atol=1e-15)
    _, full = run(loop_pair(), config(n=10))
    np.testing.assert_array_equal(table.values, full.values[[0, 3, 6, 9, 10]])


def test_multirate_instance_steps_every_m_base_steps_with_m_h():
    log: list = []
    Master(loop_pair(log), config(n=6, multiples={"controller": 2})).run()
    assert steps(log, "controller") == [(0.0, 0.2), (0.2, 0.2), (0.4, 0.2)]
    assert len(steps(log, "plant")) == 6


def test_discard_stops_cleanly_with_partial_results():
    log: list = []
    slaves = loop_pair(log)

    def discard_late(slave, t, h):
        if t >= 0.3 - 1e-12:
            return StepStatus.DISCARD
        integrator(slave, t, h)
        return None

    slaves["plant"] = MockSlave("plant", {0: 0.0, 1: 0.0}, discard_late, log)
    outcome, table = run(slaves, config(n=10))
    assert not outcome.completed
    assert outcome.steps_done == 3 and outcome.final_time == pytest.approx(0.3)
    assert outcome.stop.instance == "plant" and outcome.stop.status == "discard"
    assert outcome.stop.time == pytest.approx(0.3) and "[0.3, 0.4)" in outcome.stop.message
    np.testing.assert_allclose(table.time, [0.0, 0.1, 0.2, 0.3])
    assert ("plant", "terminate") in log and ("controller", "terminate") in log
    assert slaves["plant"].state is SlaveState.TERMINATED


@pytest.mark.parametrize("status, name", [(3, "error"), (4, "fatal")])
def test_error_status_stops_names_instance_and_time_and_skips_its_terminate(status, name):
    log: list = []
    slaves = loop_pair(log)
    slaves["plant"] = MockSlave("plant", {0: 0.0, 1: 0.0}, integrator, log,
                                fail={"fmi2DoStep": status}, fail_at=0.5)
    outcome, table = run(slaves, config(n=10))
    assert outcome.stop.status == name and outcome.stop.instance == "plant"
    assert outcome.stop.time == pytest.approx(0.5) and outcome.stop.function == "fmi2DoStep"
    assert outcome.steps_done == 5 and len(table.time) == 6
    assert ("plant", "terminate") not in log and ("controller", "terminate") in log
    assert slaves["plant"].state is SlaveState.FAILED


def test_failure_in_initialisation_leaves_no_rows_and_terminates_only_initialised_slaves():
    log: list = []
    slaves = loop_pair(log)
    slaves["plant"].fail = {"fmi2ExitInitializationMode": 3}
    outcome, table = run(slaves, config(n=3))
    assert outcome.stop.phase == "initialisation" and outcome.steps_done == 0
    assert len(table.time) == 0
    # the controller had left initialisation mode: it is terminated; the failed plant is not
    assert [e for e in log if e[1] == "terminate"] == [("controller", "terminate")]


class _Interrupt(Observer):
    def on_sample(self, k, time):
        if k == 2:
            raise KeyboardInterrupt


def test_ctrl_c_is_an_orderly_stop():
    log: list = []
    rec = Recorder((PLANT_Y,), 5)
    outcome = Master(loop_pair(log), config(n=5), [rec, _Interrupt()]).run()
    assert outcome.stop.status == "interrupted" and outcome.steps_done == 2
    assert ("plant", "terminate") in log
    assert len(rec.table().time) == 3


def test_observer_calls_cover_every_point():
    seen = []

    class Spy(Observer):
        def on_start(self, master):
            seen.append("start")

        def on_sample(self, k, time):
            seen.append((k, round(time, 12)))

        def on_finish(self, outcome):
            seen.append(("finish", outcome.completed))

    Master(loop_pair(), config(n=2), [Spy()]).run()
    assert seen == ["start", (0, 0.0), (1, 0.1), (2, 0.2), ("finish", True)]


def test_order_must_match_the_slaves():
    with pytest.raises(ValueError, match="does not match"):
        Master(loop_pair(), config(order=("controller",)))


def test_integer_and_real_links_are_batched_per_type():
    log: list = []
    a = MockSlave("a", {0: 1.5, 1: 7}, None, log)
    b = MockSlave("b", {0: 0.0, 1: 0}, None, log)
    from orchestrator.plan import VarRef
    links = (Link(VarRef("a", "x", 0, "Real"), VarRef("b", "x", 0, "Real")),
             Link(VarRef("a", "n", 1, "Integer"), VarRef("b", "n", 1, "Integer")))
    cfg = MasterConfig(start_time=0.0, step_size=1.0, n_steps=1, order=("a", "b"), links=links)
    Master({"a": a, "b": b}, cfg).run()
    assert b.values == {0: 1.5, 1: 7}


def test_max_steps_does_the_first_steps_only_and_terminates_every_slave():
    """What --check's probe runs: the full experiment set up, one step of every instance."""
    log: list = []
    slaves = loop_pair(log)
    rec = Recorder((PLANT_Y,), 6)
    outcome = Master(slaves, config(n=6, multiples={"controller": 2}), [rec]).run(max_steps=1)
    assert outcome.steps_done == 1 and not outcome.completed and outcome.stop is None
    assert steps(log, "controller") == [(0.0, 0.2)] and steps(log, "plant") == [(0.0, 0.1)]
    setup = [e for e in log if e[1] == "setup"]
    assert [e[3] for e in setup] == pytest.approx([0.6, 0.6])     # the scenario's stop time
    assert all(s.state is SlaveState.TERMINATED for s in slaves.values())
    assert len(rec.table().time) == 1                            # t0 only, nothing after
