"""Shared fixtures: the seed's example, planned once per mode."""

from __future__ import annotations

import pytest

from host_sdk.services.planning import SEED_EXAMPLE_POLYGON_MM, PlanningResult, plan_grasps


@pytest.fixture(scope="module")
def seed_reproduction() -> PlanningResult:
    return plan_grasps(SEED_EXAMPLE_POLYGON_MM, 0.55, 10, "reproduction")


@pytest.fixture(scope="module")
def seed_exact() -> PlanningResult:
    return plan_grasps(SEED_EXAMPLE_POLYGON_MM, 0.55, 10, "exact")
