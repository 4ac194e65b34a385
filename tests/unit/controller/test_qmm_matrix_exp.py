"""``scv_qmm.matrix_exp.expm`` (Higham 2005, numpy) against ``scipy.linalg.expm``, and a run of
the default controller without scipy (start-up, issue 15)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from scv_qmm import ControllerSettings
from scv_qmm.matrix_exp import expm
from scv_qmm.polytope import Polytope
from scv_qmm.model import DesignModel


def test_expm_agrees_with_scipy_on_random_matrices():
    rng = np.random.default_rng(3)
    decades = set()
    for trial in range(600):
        n = int(rng.integers(1, 11))
        norm = 10.0 ** rng.uniform(-5, 2.5)             # every Pade degree, up to 6 squarings
        A = rng.standard_normal((n, n))
        A *= norm / np.abs(A).sum(axis=0).max()
        E, R = expm(A), sla.expm(A)
        scale = max(np.abs(R).max(), 1.0)
        assert np.abs(E - R).max() <= 1e-11 * scale * max(1.0, norm), (trial, n, norm)
        decades.add(min(int(np.log10(norm)) + 5, 7))
    assert len(decades) >= 6                            # the norms spread over the range


def test_expm_of_special_matrices():
    assert np.array_equal(expm(np.zeros((3, 3))), np.eye(3))
    D = np.diag([-2.0, 0.5, 3.0])
    assert np.allclose(expm(D), np.diag(np.exp([-2.0, 0.5, 3.0])), rtol=1e-14)
    N = np.array([[0.0, 1.0], [0.0, 0.0]])               # nilpotent: I + N
    assert np.allclose(expm(N), [[1.0, 1.0], [0.0, 1.0]], rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="square"):
        expm(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="not finite"):
        expm(np.array([[np.nan]]))


@pytest.mark.parametrize("kind", ["box", "hull"])
def test_the_vertex_models_agree_with_scipy(kind):
    """The controller's zero-order holds (norms up to ~260 with planing): relative 1e-13."""
    s = ControllerSettings(polytope=kind)
    pol = Polytope(kind, DesignModel.of(s.vehicle), s.Ts)
    for v in pol.models:
        n = v.Phi.shape[0]
        M = np.zeros((2 * n + 2, 2 * n + 2))
        M[:n, :n], M[:n, n:2 * n], M[:n, 2 * n:] = v.A, v.A_d, v.B
        R = sla.expm(M * s.Ts)
        for got, want in ((v.Phi, R[:n, :n]), (v.Gd, R[:n, n:2 * n]), (v.G, R[:n, 2 * n:])):
            assert np.abs(got - want).max() <= 1e-13 * np.abs(want).max()


def test_a_run_does_not_import_scipy():
    code = ("import sys; from scv_qmm import ControllerSettings; "
            "from scv_qmm.factory import make_controller; "
            "c = make_controller(ControllerSettings()); "
            "[c.step(0.008 * k, (0.0, 0.0, 0.0, 0.0), 1.0) for k in range(20)]; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('scipy', 'cvxpy')))")
    import scv_qmm
    env = {**os.environ, "PYTHONPATH": str(Path(scv_qmm.__file__).resolve().parents[1])}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env)
    assert out.stdout.strip() == "[]", out.stdout
