"""The factory is the one place where a mode name becomes parts; the pipeline never looks at it."""
from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from scv_qmm import ControllerSettings, from_settings, make_controller
from scv_qmm.backup import AugmentedBackup
from scv_qmm.exact import ExactStrategy
from scv_qmm.factory import PARTS
from scv_qmm.online import OnlineSolve
from scv_qmm.realtime import RealtimeStrategy
from scv_qmm.settings import MODES

PKG = Path(__file__).resolve().parents[3] / "fmu_controller" / "scv_qmm"
SOLVERS = {"exact": ExactStrategy, "realtime": RealtimeStrategy, None: type(None)}


def test_every_mode_has_parts_and_only_modes_do():
    assert set(PARTS) == set(MODES)


@pytest.mark.parametrize("mode", sorted(MODES))
def test_each_mode_is_built_from_its_parts(mode):
    solver, with_sets = PARTS[mode]
    ctl = from_settings(ControllerSettings(mode=mode, reference="raw"))
    assert isinstance(ctl.solver, SOLVERS[solver])
    assert isinstance(ctl.online, OnlineSolve if solver else type(None))
    assert isinstance(ctl.backup, AugmentedBackup if with_sets else type(None))
    r = ctl.step(0.0, np.zeros(4), 0.001)                     # 1 mm step at rest
    assert r.status == 0 and np.all(np.isfinite(r.u))


def test_the_pipeline_never_reads_the_mode_name():
    """No ``.mode`` read and no comparison with a mode name in the step pipeline's modules
    (messages may name the mode; the CERTIFIES declaration is read at construction)."""
    for name in ("controller.py", "online.py", "backup.py"):
        tree = ast.parse((PKG / name).read_text())
        strings = [n for n in ast.walk(tree) if isinstance(n, ast.JoinedStr)]
        in_msg = {id(x) for js in strings for x in ast.walk(js)}
        reads = [n.lineno for n in ast.walk(tree) if isinstance(n, ast.Attribute)
                 and n.attr == "mode" and id(n) not in in_msg]
        compares = [n.lineno for n in ast.walk(tree) if isinstance(n, ast.Compare)
                    and any(isinstance(c, ast.Constant) and c.value in MODES
                            for c in ast.walk(n))]
        assert not reads and not compares, (name, reads, compares)


def test_the_composed_controller_reads_the_pipeline_through_its_public_view():
    """The latency composition touches no private attribute of the latency-0 law."""
    tree = ast.parse((PKG / "latency_controller.py").read_text())
    private = [n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)
               and isinstance(n.value, ast.Attribute) and n.value.attr == "law0"
               and n.attr.startswith("_")]
    private += [n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)
                and isinstance(n.value, ast.Name) and n.value.id == "law0"
                and n.attr.startswith("_")]
    assert private == []
    ctl = make_controller(ControllerSettings())
    r = ctl.step(0.0, np.zeros(4), 1.0)
    law0 = ctl.law0
    assert law0.reference is not None and law0.model_k is not None and r.status == 7
    assert law0.deviation().shape == (4 * (law0.d + 1),)
