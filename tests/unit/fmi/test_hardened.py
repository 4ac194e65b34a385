"""The Python FMI layer (``fmu_common/hardened.py``) in-process, without building an FMU.

One FMI guard authority (issue 13): the C shim owns the call sequence, time and argument checks
and the state container; this layer keeps variable registration, containment of exceptions
(logged error, next doStep discarded, never fmi2Fatal) and the core-state hook. It is imported
and driven here directly, the way pythonfmu calls it.
"""
from __future__ import annotations

import sys
import types

import pytest
from pythonfmu.enums import Fmi2Status

from fmu_common.hardened import STATE_FORMAT, HardenedSlave, VarSpec, bind_packages


class Counter(HardenedSlave):
    """A tiny adapter: x += u * h per step; its 'core' is a list of the times it stepped at."""

    VARIABLES = (
        VarSpec("u", "Real", "input", "continuous", 0.0),
        VarSpec("x", "Real", "output", "continuous", 0.0),
        VarSpec("n", "Integer", "output", "discrete", 0),
        VarSpec("gain", "Real", "parameter", "fixed", 1.0, min=0.0),
        VarSpec("law", "String", "parameter", "fixed", "linear", choices=("linear", "square")),
    )
    fail_init = ()
    raise_in_step = False

    def on_initialize(self):
        self.times = []
        return list(self.fail_init)

    def on_step(self, t, h):
        if self.raise_in_step:
            raise RuntimeError("core exploded")
        self.times.append(t)
        self.x += self.gain * (self.u if self.law == "linear" else self.u ** 2) * h
        self.n += 1
        return None

    def core_state(self):
        return ",".join(repr(t) for t in self.times).encode()

    def restore_core_state(self, data):
        self.times = [float(t) for t in data.decode().split(",") if t]


def _vr(slave, name):
    return next(vr for vr, spec in slave._by_vr.items() if spec.name == name)


def _errors(slave):
    return [m.msg for m in slave.log_queue if m.status >= Fmi2Status.error]


@pytest.fixture
def slave():
    s = Counter(instance_name="c")
    s.exit_initialization_mode()
    return s


def test_variables_are_registered_once_in_declaration_order_with_their_types():
    s = Counter(instance_name="c")
    assert [s.vars[vr].name for vr in sorted(s.vars)] == ["u", "x", "n", "gain", "law"]
    s.set_real([_vr(s, "u")], [2])                  # converted to the declared type
    s.set_string([_vr(s, "law")], ["square"])
    assert s.get_real([_vr(s, "u")]) == [2.0] and type(s.u) is float
    assert s.get_string([_vr(s, "law")]) == ["square"]
    assert s.get_integer([_vr(s, "n")]) == [0]


def test_a_string_parameter_outside_its_choices_is_refused_and_nothing_is_set():
    s = Counter(instance_name="c")
    s.set_string([_vr(s, "law")], ["cubic"])
    assert s.law == "linear"
    assert any("'law' = 'cubic' is not one of linear, square" in m for m in _errors(s))


def test_unknown_or_mistyped_value_references_are_logged_errors_not_exceptions(slave):
    assert slave.get_real([999]) == [0.0]
    slave.set_integer([_vr(slave, "u")], [1])
    errors = _errors(slave)
    assert any("unknown value reference 999" in m for m in errors)
    assert any("'u' is a Real, not a Integer" in m for m in errors)
    assert slave.do_step(0.0, 0.1) is False          # the errors discard the next step
    assert slave.do_step(0.0, 0.1) is True


def test_the_cached_get_set_paths_answer_as_the_checked_ones(slave):
    """A list of value references is checked once and cached; a list that would fail, or a
    value that does not convert, still gets the checked path's error and default."""
    u, x, n = _vr(slave, "u"), _vr(slave, "x"), _vr(slave, "n")
    for _ in range(3):                               # first call fills the cache, then cached
        slave.set_real([u], [2])
        assert slave.get_real([u, x]) == [2.0, 0.0] and type(slave.u) is float
        assert slave.get_real([x]) == [0.0] and slave.get_integer([n]) == [0]
        assert slave.get_real([]) == []
    assert _errors(slave) == []
    assert slave.get_real([u, n]) == [0.0, 0.0]      # n is an Integer: refused, defaults
    assert any("'n' is a Integer, not a Real" in m for m in _errors(slave))
    slave.set_real([u, x], [5.0, "not a number"])    # the checked path's outcome (below)
    assert any("fmi2SetReal failed: ValueError" in m for m in _errors(slave))
    assert slave.u == 5.0 and slave.x == 0.0
    slave.set_string([_vr(slave, "law")], ["cubic"])  # choices: always the checked path
    assert slave.law == "linear"
    slave.u = None                                   # a value that does not convert
    assert slave.get_real([u]) == [0.0]
    assert any("fmi2GetReal failed: TypeError" in m for m in _errors(slave))


def test_the_cache_of_value_reference_lists_is_bounded(slave):
    u, x = _vr(slave, "u"), _vr(slave, "x")
    slave.u, slave.x = 1.0, 2.0
    for i in range(3 * slave._CACHED_LISTS):         # distinct lists: the cache restarts
        assert slave.get_real([u] * (i % 7) + [x]) == [1.0] * (i % 7) + [2.0]
    assert len(slave._readers["Real"]) <= slave._CACHED_LISTS
    assert _errors(slave) == []


def test_the_log_queue_pythonfmu_reads_is_the_instances(slave):
    assert slave._get_log_queue() is slave.log_queue
    slave.report("hello")
    assert [m.msg for m in slave._get_log_queue()][-1] == "[c] hello"


def test_an_exception_in_the_core_is_contained_and_the_step_discarded(slave):
    slave.raise_in_step = True
    assert slave.do_step(0.0, 0.1) is False          # pythonfmu: fmi2Discard, not fmi2Fatal
    assert any("doStep failed: RuntimeError: core exploded" in m for m in _errors(slave))
    slave.raise_in_step = False
    assert slave.do_step(0.0, 0.1) is True           # contained: the instance goes on


def test_initialisation_problems_are_reported_and_no_step_runs_without_a_core():
    s = Counter(instance_name="c")
    s.fail_init = ("gain makes no sense",)
    s.exit_initialization_mode()
    assert "[c] gain makes no sense" in _errors(s)
    assert s.do_step(0.0, 0.1) is False              # the pending error
    assert s.do_step(0.0, 0.1) is False              # still no core
    assert any("not initialised successfully" in m for m in _errors(s))
    fresh = Counter(instance_name="d")
    assert fresh.do_step(0.0, 0.1) is False          # doStep before initialisation


def test_the_call_sequence_and_time_rules_are_the_shims_not_this_layers(slave):
    """No second copy of the FMI rules: a time gap and a step of any size reach the core as the
    host gave them (the shim refuses them before this layer is called, tests/conformance)."""
    slave.u = 1.0
    assert slave.do_step(0.0, 0.1) is True
    assert slave.do_step(5.0, 0.25) is True          # a gap: the shim's to refuse
    assert slave.times == [0.0, 5.0]
    assert slave.x == pytest.approx(0.35)


def test_the_fmu_state_carries_the_variables_and_the_core_state(slave):
    slave.u = 1.0
    slave.do_step(0.0, 0.1)
    blob = slave._fmu_state_to_bytes(slave._get_fmu_state())
    slave.do_step(0.1, 0.1)
    slave.u = 7.0
    slave._set_fmu_state(slave._fmu_state_from_bytes(blob))
    assert (slave.u, slave.x, slave.n, slave.times) == (1.0, pytest.approx(0.1), 1, [0.0])
    assert slave._get_fmu_state()["format"] == STATE_FORMAT


def test_a_state_of_another_model_or_garbage_is_refused_and_changes_nothing(slave):
    slave.u = 3.0
    slave._set_fmu_state(slave._fmu_state_from_bytes(b"\x00garbage"))
    other = slave._get_fmu_state() | {"model": "SomethingElse", "vars": {"u": 9.0}}
    slave._set_fmu_state(other)
    assert slave.u == 3.0
    errors = _errors(slave)
    assert any("unknown format" in m for m in errors)
    assert any("FMU state of 'SomethingElse' given to Counter" in m for m in errors)


def test_bind_packages_points_a_cached_package_at_a_folder_that_exists(tmp_path):
    gone = tmp_path / "first" / "scvtest_pkg"
    live = tmp_path / "second" / "scvtest_pkg"
    host = tmp_path / "site-packages" / "scvtest_host"   # installed by the host: not an FMU's
    for folder in (live, host, live.parent / "scvtest_host"):
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "__init__.py").write_text("")
    (live.parent / "slavemodule.txt").write_text("Counter")
    (live / "lazy.py").write_text("VALUE = 42\n")
    pkg = types.ModuleType("scvtest_pkg")
    pkg.__path__ = [str(gone)]                       # imported from a folder since deleted
    mine = types.ModuleType("scvtest_host")
    mine.__path__ = [str(host)]
    sys.modules.update(scvtest_pkg=pkg, scvtest_host=mine)
    try:
        assert bind_packages(tmp_path / "second") == ["scvtest_pkg"]
        assert pkg.__path__ == [str(live)]
        assert mine.__path__ == [str(host)]
        import importlib
        assert importlib.import_module("scvtest_pkg.lazy").VALUE == 42
    finally:
        for name in ("scvtest_pkg", "scvtest_pkg.lazy", "scvtest_host"):
            sys.modules.pop(name, None)
