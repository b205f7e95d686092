"""Shared fixtures."""

from __future__ import annotations

import pytest

from planner_core.maps import BUILTIN_MAPS, GridMap


@pytest.fixture
def paper_map() -> GridMap:
    return BUILTIN_MAPS["paper_fig3"].grid


import os  # noqa: E402
from collections.abc import Iterator  # noqa: E402

from tests.live import LiveServer  # noqa: E402


@pytest.fixture(scope="session")
def live_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """The integration tests' server: started here, or PLANNER_BASE_URL when set."""
    base_url = os.environ.get("PLANNER_BASE_URL")
    db = None if base_url else tmp_path_factory.mktemp("live") / "jobs.sqlite3"
    server = LiveServer(db, base_url)
    server.start()
    yield server
    server.stop()
