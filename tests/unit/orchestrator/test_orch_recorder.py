"""The master's data movement (one get per instance and type and point) and the streaming
recorder (chunks spooled to an unnamed file, the same table as held in memory)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from orch_testkit import CTRL_R, CTRL_U, CTRL_Y, PLANT_U, PLANT_Y, MockSlave, loop_pair

from orchestrator.master import Master
from orchestrator.plan import Link, MasterConfig, VarRef
from orchestrator.recorder import Recorder

LINKS = (Link(PLANT_Y, CTRL_Y), Link(CTRL_U, PLANT_U))


class Counting(MockSlave):
    """A mock that counts its get calls."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.gets = 0

    def get(self, var_type: str, vrs: Any) -> list[Any]:
        self.gets += 1
        return super().get(var_type, vrs)


def counting_pair(log: list) -> dict[str, Counting]:
    pair = loop_pair(log, y0=0.2)
    return {n: Counting(n, s.values, s._step, log) for n, s in pair.items()}


def cfg(n: int, scheme: str = "gauss-seidel") -> MasterConfig:
    return MasterConfig(start_time=0.0, step_size=0.1, n_steps=n, order=("controller", "plant"),
                        scheme=scheme, links=LINKS)


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_one_get_per_instance_and_type_at_a_point_and_one_set_per_input_group(scheme):
    """Two recorders and the transfers share the point read. Gauss-Seidel reads the
    controller again after it stepped (the plant's command), all of its point slice, and the
    next point does not read it once more: two gets per step either way."""
    log: list = []
    slaves = counting_pair(log)
    n = 20
    recs = [Recorder((PLANT_Y, CTRL_U, CTRL_R), n), Recorder((PLANT_Y, CTRL_R), n)]
    Master(slaves, cfg(n, scheme), recs).run()
    setup = len(LINKS)                       # initialisation: each connection once
    gets = sum(s.gets for s in slaves.values()) - setup
    assert gets == 2 * n + 2                 # + the point after the last step (GS: t0's)
    sets = [e for e in log if e[1] == "set"]
    assert len(sets) == 2 * n + 2            # per step one per target; + initialisation
    assert slaves["controller"].gets - 1 == n + 1   # its link at initialisation: 1


@pytest.mark.parametrize("decimation", [1, 3, 7])
def test_spooled_recording_equals_the_in_memory_one(tmp_path, decimation):
    refs = (PLANT_Y, CTRL_U, CTRL_R)
    tables = []
    for chunk in (10_000, 10, 1):
        rec = Recorder(refs, 500, decimation, spool_dir=tmp_path, chunk_rows=chunk)
        Master(loop_pair(y0=0.2), cfg(500), [rec]).run()
        tables.append(rec.table())
        assert np.array_equal(rec.table().values, tables[-1].values)   # table() twice
    for t in tables[1:]:
        np.testing.assert_array_equal(t.time, tables[0].time)
        np.testing.assert_array_equal(t.values, tables[0].values)
    assert len(tables[0].time) == 500 // decimation + 1 + (500 % decimation != 0)
    assert list(tmp_path.iterdir()) == []    # the spool has no name: nothing to leave behind


def test_a_short_run_never_touches_the_disk_and_an_early_stop_keeps_its_rows(tmp_path):
    rec = Recorder((PLANT_Y,), 6, spool_dir=tmp_path)
    Master(loop_pair(), cfg(6), [rec]).run()
    assert rec._spool is None and len(rec.table().time) == 7
    slaves = loop_pair()
    slaves["plant"] = MockSlave("plant", {0: 0.0, 1: 0.0}, None, fail={"fmi2DoStep": 3},
                                fail_at=2.05)
    rec = Recorder((PLANT_Y, VarRef("plant", "u", 0, "Real")), 100, chunk_rows=4,
                   spool_dir=tmp_path)
    out = Master(slaves, cfg(100), [rec]).run()
    assert out.stop.status == "error" and out.steps_done == 21
    np.testing.assert_allclose(rec.table().time, 0.1 * np.arange(22), atol=1e-12)


class Feedthrough(MockSlave):
    """A controller whose output ``u`` is read from its inputs at every get (direct
    feedthrough): a value set by an event changes what a get returns before any doStep."""

    def get(self, var_type: str, vrs: Any) -> list[Any]:
        self.values[2] = self.values[1] - self.values[0] + 10.0 * self.values.get(3, 0.0)
        return super().get(var_type, vrs)


@pytest.mark.parametrize("multiples", [{}, {"controller": 2}, {"plant": 3}])
@pytest.mark.parametrize("feedthrough", [False, True])
def test_skipping_the_fresh_slice_at_the_next_point_records_what_full_reads_record(
        monkeypatch, multiples, feedthrough):
    """The next point does not read a slice read fresh after its instance's doStep: every
    recorded value and every transfer must be what a master reading the whole point at every
    step records, also with multirate instances and with events (one on a feedthrough input)."""
    from orchestrator import exchange
    from orchestrator.plan import TimedEvent

    k_in = VarRef("controller", "k", 3, "Real")
    events = (TimedEvent(step=4, time=0.4, assignments=()),
              TimedEvent(step=7, time=0.7, assignments=())) if not feedthrough else ()

    def tables(full: bool) -> tuple:
        pair = loop_pair(y0=0.2)
        c = pair["controller"]
        kind = Feedthrough if feedthrough else MockSlave
        pair["controller"] = kind("controller", {**c.values, 3: 0.0}, c._step, c.log)
        from orchestrator.plan import Assignment
        evs = events or (TimedEvent(step=5, time=0.5, assignments=(Assignment(k_in, 0.3),)),)
        cfg_ = MasterConfig(start_time=0.0, step_size=0.1, n_steps=12,
                            order=("controller", "plant"), links=LINKS, events=evs,
                            multiples=multiples)
        rec = Recorder((PLANT_Y, CTRL_U, CTRL_R, k_in), 12)
        if full:
            build = exchange.Exchange._build

            def full_reads(self, stepping):
                s = build(self, stepping)
                return exchange.Schedule(s.pre, s.steps, self.point_reads)
            monkeypatch.setattr(exchange.Exchange, "_build", full_reads)
        Master(pair, cfg_, [rec]).run()
        monkeypatch.undo()
        return rec.table().time, rec.table().values

    (t_skip, v_skip), (t_full, v_full) = tables(False), tables(True)
    np.testing.assert_array_equal(t_skip, t_full)
    np.testing.assert_array_equal(v_skip, v_full)
