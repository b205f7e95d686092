"""The service on a real PostgreSQL server (PLANNER_DATABASE_URL over PLANNER_DB): a map
stored, a plan on it run end to end by a local worker (which loads the grid through its own
connection) to the same answer as on SQLite, and the job as another replica's store reads it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from service.main import create_app
from service.settings import Settings
from service.stores.postgres import PostgresStore
from tests.live import finish
from tests.postgres import PostgresServer

ROWS = [[0] * 12 for _ in range(8)]
for _row in range(0, 6):
    ROWS[_row][5] = 1  # a wall with a gap at the top
PLAN = {"start": {"x": 0.75, "y": 0.75}, "goal": {"x": 5.25, "y": 0.75}}


def _plan(settings: Settings) -> dict[str, Any]:
    """Store the map, plan on it by id (twice with one Idempotency-Key): the finished job."""
    with TestClient(create_app(settings)) as client:
        stored = client.post("/v1/maps", json={"occupancy": ROWS, "cell_size": 0.5})
        assert stored.status_code == 201, stored.text
        body = {**PLAN, "map": {"id": stored.json()["id"]}}
        body["optimizer"] = {"seed": 4, "iterations": 40}
        headers = {"Idempotency-Key": "plan-1"}
        posted = client.post("/v1/plans", json=body, headers=headers)
        again = client.post("/v1/plans", json=body, headers=headers)
        assert posted.status_code == 202 and again.json()["id"] == posted.json()["id"]
        job = finish(client, posted.headers["location"])
        assert client.get("/readyz").status_code == 200
    return job


def test_a_plan_on_a_stored_map_end_to_end_on_postgres(
    postgres_server: PostgresServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    url = postgres_server.url()
    sqlite_file = tmp_path / "jobs.sqlite3"
    monkeypatch.setenv("PLANNER_DATABASE_URL", url)
    monkeypatch.setenv("PLANNER_DB", str(sqlite_file))
    job = _plan(Settings(workers=1))
    assert job["status"] == "succeeded" and job["result"]["feasible"], job
    assert not sqlite_file.exists()  # PLANNER_DATABASE_URL took precedence
    other = PostgresStore(url)  # what a second replica reads
    try:
        record = other.get(job["id"], "plan")
        assert record is not None and record.status == "succeeded"
        assert record.result == job["result"] and record.attempts == 1
        assert other.map_count() == 1 and other.counts() == {("plan", "succeeded"): 1}
    finally:
        other.close()
    monkeypatch.delenv("PLANNER_DATABASE_URL")
    on_sqlite = _plan(Settings(workers=1))  # same request and seed: same answer
    assert sqlite_file.exists()
    for field in ("control_points", "cost", "path"):
        assert on_sqlite["result"][field] == job["result"][field], field
