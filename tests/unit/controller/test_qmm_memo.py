"""``scv_qmm.memo``: the per-process memo of the construction-time checks gives what the checks
give, hands out copies, and checks any changed input afresh (a tampered set after a clean
construction in the same process still fails)."""
from __future__ import annotations

import shutil

import numpy as np
import pytest

from scv_qmm import ControllerSettings, SettingsError, from_settings
from scv_qmm import augmented as aug
from scv_qmm.memo import digest, pure
from scv_qmm.realtime_shapes import shape_certificate

from test_qmm_augmented import DESIGN_FILES, _rewrite


def test_the_key_is_the_exact_bytes_of_every_argument():
    a = np.arange(6.0).reshape(2, 3)
    assert digest(a, 1.0, [a, (2, 3)]) == digest(a.copy(), 1.0, [a.copy(), (2, 3)])
    b = a.copy()
    b[1, 2] = np.nextafter(b[1, 2], np.inf)                    # one bit
    others = [digest(b, 1.0), digest(a.reshape(3, 2), 1.0), digest(a.astype(np.float32), 1.0),
              digest(a, -0.0), digest(a, 0.0), digest(a, 1), digest((a,), 1.0), digest([a], 1.0)]
    assert len({digest(a, 1.0), *others}) == len(others) + 1
    with pytest.raises(TypeError, match="cannot key"):
        digest(object())


def test_a_memoised_function_is_called_once_per_input_and_hands_out_copies():
    calls = []

    @pure(dict)
    def f(x):
        calls.append(x.copy())
        return {"sum": float(x.sum())}

    x = np.ones(3)
    first = f(x)
    first["sum"] = -1.0                                         # a caller changes its copy
    assert f(x) == {"sum": 3.0} and len(calls) == 1
    x[0] = 2.0                                                  # the same array, changed
    assert f(x) == {"sum": 4.0} and len(calls) == 2 and len(f.cache) == 2


def test_shape_certificates_from_the_memo_equal_fresh_ones():
    ctl = from_settings(ControllerSettings(mode="realtime"))
    st = ctl.solver
    table, args = st.table, (st.vertices, st.Q1h, st.Rh, st.Nb, st.tol)
    for i in range(len(table)):
        got = shape_certificate(table.Q[i], table.W[i], table.Y[i], table.X[i], *args)
        fresh = shape_certificate.__wrapped__(table.Q[i], table.W[i], table.Y[i], table.X[i],
                                              *args)
        assert got == fresh


def test_a_set_tampered_after_a_clean_construction_still_fails(tmp_path, monkeypatch):
    from_settings(ControllerSettings(mode="augmented", polytope="box"))   # the memo is warm
    for p in DESIGN_FILES:
        shutil.copy(p, tmp_path / p.name)
    monkeypatch.setattr(aug, "DATA_DIR", tmp_path)
    _rewrite(tmp_path / "augmented_box.npz", F=lambda F: 3.0 * F)
    with pytest.raises(SettingsError, match=r"stored set 0 of augmented_box\.npz fails its "
                                            r"eigenvalue check"):
        from_settings(ControllerSettings(mode="augmented", polytope="box"))
