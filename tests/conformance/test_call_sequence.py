"""FMI 2.0 CS call sequences: the legal path, illegal calls refused, reset, several instances.

Each scenario runs in a fresh interpreter (``harness.py``); a crash (segfault, abort) fails the
check through the subprocess' exit status.
"""
from __future__ import annotations

import pytest

from levels import PASS, describe
from runtime_checks import CHECKS

pytestmark = pytest.mark.fmu
SEQUENCE = [c for c in CHECKS if c.group == "sequence"]


@pytest.mark.parametrize("check", SEQUENCE, ids=[c.id for c in SEQUENCE])
def test_call_sequence_check(conformance, conformance_level, check):
    result = conformance(check)
    assert result.outcome == PASS or check.level > conformance_level, describe(check, result)
