"""Fixtures of the plant-core tests (helpers live in ``plant_helpers``)."""

from __future__ import annotations

import pytest

from scv_plant import VehicleParams


@pytest.fixture(scope="session")
def nominal() -> VehicleParams:
    return VehicleParams()
