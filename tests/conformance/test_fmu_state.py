"""FMU state: get/set round trip, serialisation restored in another process, garbage refused."""
from __future__ import annotations

import pytest

from levels import PASS, describe
from runtime_checks import CHECKS

pytestmark = pytest.mark.fmu
STATE = [c for c in CHECKS if c.group == "state"]


@pytest.mark.parametrize("check", STATE, ids=[c.id for c in STATE])
def test_fmu_state_check(conformance, conformance_level, check):
    result = conformance(check)
    assert result.outcome == PASS or check.level > conformance_level, describe(check, result)
