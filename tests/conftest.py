"""Shared fixtures."""

from __future__ import annotations

import pytest

from planner_core.maps import BUILTIN_MAPS, GridMap


@pytest.fixture
def paper_map() -> GridMap:
    return BUILTIN_MAPS["paper_fig3"].grid


import os  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from typing import TYPE_CHECKING  # noqa: E402

from tests.live import LiveServer  # noqa: E402

if TYPE_CHECKING:
    from tests.postgres import PostgresServer


@pytest.fixture(scope="session")
def live_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """The integration tests' server: started here, or PLANNER_BASE_URL when set."""
    base_url = os.environ.get("PLANNER_BASE_URL")
    db = None if base_url else tmp_path_factory.mktemp("live") / "jobs.sqlite3"
    server = LiveServer(db, base_url)
    server.start()
    yield server
    server.stop()


@pytest.fixture(scope="session")
def postgres_server() -> Iterator[PostgresServer]:
    """A real PostgreSQL server for the session (tests/postgres.py); skipped where Debian's
    ``postgresql`` binaries are absent, unless PLANNER_REQUIRE_POSTGRES=1 (then failed)."""
    required = os.environ.get("PLANNER_REQUIRE_POSTGRES") == "1"
    try:
        from tests.postgres import PostgresServer, find_binaries
    except ImportError as exc:  # psycopg not installed
        if required:
            raise
        pytest.skip(f"psycopg is not installed ({exc}); pip install -e '.[test]'")
    binaries = find_binaries()
    if binaries is None:
        if required:
            pytest.fail("PLANNER_REQUIRE_POSTGRES=1 but no initdb: apt-get install postgresql")
        pytest.skip("no PostgreSQL server binaries (initdb): apt-get install postgresql")
    server = PostgresServer(binaries)
    server.start()
    yield server
    server.stop()
