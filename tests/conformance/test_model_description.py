"""modelDescription rules (no binary is loaded): each check of ``md_checks.CHECKS`` on each FMU."""
from __future__ import annotations

import pytest

from levels import PASS, describe
from md_checks import CHECKS

pytestmark = pytest.mark.fmu


@pytest.mark.parametrize("check", CHECKS, ids=[c.id for c in CHECKS])
def test_model_description_check(conformance, conformance_level, check):
    result = conformance(check)
    assert result.outcome == PASS or check.level > conformance_level, describe(check, result)
