"""Shared fixtures."""

from __future__ import annotations

import pytest

from planner_core.grid_map import BUILTIN_MAPS, GridMap


@pytest.fixture
def paper_map() -> GridMap:
    return BUILTIN_MAPS["paper_fig3"].grid
