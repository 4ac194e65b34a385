"""``scv_qmm.inputs.parse``: its short path for the usual sample gives what the full checks
(``checked``) give, for good inputs and for every kind of bad one."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from scv_qmm.inputs import X_MAX, Z_REF_MAX, checked, parse

_NAN, _INF = math.nan, math.inf
ENTRIES = (0.0, -0.0, 1.5, -2.25e-3, X_MAX, -X_MAX, np.nextafter(X_MAX, _INF), 2e6, _NAN, _INF,
           -_INF)
MEASUREMENTS = (
    *[(v, 0.1, -0.2, 0.3) for v in ENTRIES],
    *[(0.1, 0.2, 0.3, v) for v in ENTRIES],
    [0.1, 0.2, 0.3, 0.4], np.array([0.1, 0.2, 0.3, 0.4]), np.array([[0.1, 0.2], [0.3, 0.4]]),
    np.array([1, 2, 3, 4]), np.float32([0.1, 0.2, 0.3, 0.4]), (0.1, 0.2, 0.3), (0.1,) * 5, (),
    0.5, "abcd", ("1", "2", "3", "4"), (0.1, None, 0.3, 0.4), [[0.1, 0.2], [0.3]], object())
TIMES = (0.0, 0.008, -1.0, _NAN, _INF, "x", None)
REFS = (0.0, 1.0, -Z_REF_MAX, Z_REF_MAX, np.nextafter(Z_REF_MAX, _INF), _NAN, -_INF, "1.0", None)


def _same(a, b) -> bool:
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    ta, xa, za, pa = a
    tb, xb, zb, pb = b
    return (ta == tb and za == zb and xa.dtype == xb.dtype and xa.shape == xb.shape
            and np.array_equal(xa, xb) and pa is None and pb is None)


def test_the_short_path_gives_what_the_full_checks_give():
    cases = 0
    for x, t, z in itertools.product(MEASUREMENTS, TIMES, REFS):
        with np.errstate(all="ignore"):
            got, want = parse(t, x, z, None, False), checked(t, x, z, None, False)
        assert _same(got, want), (x, t, z, got, want)
        cases += 1
    assert cases == len(MEASUREMENTS) * len(TIMES) * len(REFS)


@pytest.mark.parametrize("x, reason", [((0.1, _NAN, 0.3, 0.4), "non-finite"),
                                       ((0.1, 2e6, 0.3, 0.4), "beyond"),
                                       ((0.1, 0.2), "4 entries"),
                                       ("abcd", "malformed")])
def test_bad_measurements_are_named(x, reason):
    assert reason in parse(0.0, x, 1.0, None, False)


def test_a_good_sample_is_a_float_vector_of_four():
    t, x, z, p = parse(0, (1, 2, 3, 4), 1, None, False)
    assert (t, z, p) == (0.0, 1.0, None) and x.dtype == float and x.tolist() == [1, 2, 3, 4]


def test_the_scheduling_input_is_parsed_only_when_asked():
    assert parse(0.0, (0.1,) * 4, 1.0, (0.2, _NAN), False)[3] is None
    assert "pi" in parse(0.0, (0.1,) * 4, 1.0, (0.2, _NAN), True)
    assert parse(0.0, (0.1,) * 4, 1.0, (0.2, 0.3), True)[3].tolist() == [0.2, 0.3]
