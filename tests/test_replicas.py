"""Two uvicorn replicas on one PostgreSQL schema (a real server, tests/postgres.py), each with
one local worker and a short lease: any replica answers for any job, one Idempotency-Key makes
one job, a replica killed with its workers loses no job, and a PostgreSQL restart is ridden out.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import psycopg
import pytest

from tests.live import CASE_I, LiveServer, finish, long_plan, parse_events, until_running
from tests.postgres import PostgresServer

LEASE = {"PLANNER_LEASE_S": "6", "PLANNER_LEASE_RENEW_S": "1", "PLANNER_WORKERS": "1"}
ROWS = [[0] * 12 for _ in range(8)]
for _row in range(0, 6):
    ROWS[_row][5] = 1  # a wall with a gap at the top


class Pair:
    """Two replicas, and the database they share."""

    def __init__(self, url: str, tmp: Path) -> None:
        self.url = url
        env = {**LEASE, "PLANNER_DATABASE_URL": url}
        self.servers = [LiveServer(tmp / f"unused-{n}.sqlite3", **env) for n in range(2)]

    def owner(self, job_id: str) -> LiveServer:
        """The replica holding a running job (its ``jobs.owner`` names its process id)."""
        with psycopg.connect(self.url) as db:
            row = db.execute("SELECT owner FROM jobs WHERE id = %s", (job_id,)).fetchone()
        assert row is not None and row[0] is not None, job_id
        return next(s for s in self.servers if s.process and f"-{s.process.pid}-" in row[0])

    def count(self, query: str, args: Any = ()) -> Any:
        with psycopg.connect(self.url) as db:
            row = db.execute(query, args).fetchone()
        assert row is not None
        return row[0]


@pytest.fixture(scope="module")
def pair(
    postgres_server: PostgresServer, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Pair]:
    """Shared by the tests in their order: the last one kills a replica."""
    made = Pair(postgres_server.url(), tmp_path_factory.mktemp("replicas"))
    threads = [threading.Thread(target=s.start) for s in made.servers]  # concurrent migrations
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    yield made
    for server in made.servers:
        server.stop(signal.SIGKILL)


def test_any_replica_answers_for_any_job(pair: Pair) -> None:
    one, other = (s.client() for s in pair.servers)
    stored = one.post("/v1/maps", json={"occupancy": ROWS, "cell_size": 0.5}).json()
    body = {"map": {"id": stored["id"]}, "start": {"x": 0.75, "y": 0.75}}
    body |= {"goal": {"x": 5.25, "y": 0.75}, "optimizer": {"seed": 4, "iterations": 40}}
    on_map = other.post("/v1/plans", json=body)  # a map stored through one, planned on the other
    assert on_map.status_code == 202, on_map.text
    assert finish(one, on_map.headers["location"])["result"]["feasible"]

    answers: list[httpx.Response] = []
    keyed = {**CASE_I, "optimizer": {"seed": 9, "iterations": 30}}
    threads = [
        threading.Thread(
            target=lambda c=c: answers.append(
                c.post("/v1/plans", json=keyed, headers={"Idempotency-Key": "both"})
            )
        )
        for c in (one, other)
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert {a.status_code for a in answers} == {202} and len({a.json()["id"] for a in answers}) == 1
    assert pair.count("SELECT count(*) FROM jobs") == 2  # the plan on the map, and this one

    # Two long plans: one runs on each replica (one worker each). Each is streamed and
    # cancelled through the replica not holding it.
    locations = [
        c.post("/v1/plans", json=long_plan(200_000)).headers["location"] for c in (one, other)
    ]
    for location in locations:
        until_running(one, location)
    for location in locations:
        holder = pair.owner(location.rsplit("/", 1)[1])
        through = pair.servers[1 - pair.servers.index(holder)].client()
        progress: list[str] = []
        with through.stream("GET", location + "/events") as stream:
            for line in stream.iter_lines():
                if line.startswith("id:"):
                    progress.append(line)
                if len(progress) == 2:
                    break
        assert len(progress) == 2 and progress[0] != progress[1]  # iterations move
        last_id = progress[-1].removeprefix("id:").strip()
        assert through.delete(location).status_code == 202
        with through.stream(
            "GET", location + "/events", headers={"Last-Event-ID": last_id}
        ) as stream:
            events = parse_events(stream.read().decode())
        assert events[-1]["event"] == "end" and last_id not in [e.get("id") for e in events]
        ended = finish(holder.client(), location, timeout=30)
        assert ended["status"] == "cancelled" and ended["attempts"] == 1, ended


def test_a_postgres_restart_is_ridden_out(pair: Pair, postgres_server: PostgresServer) -> None:
    clients = [s.client() for s in pair.servers]
    plans = [long_plan(2000) for _ in range(6)]
    for seed, body in enumerate(plans):
        body["optimizer"] = {**body["optimizer"], "seed": seed}
    locations = [
        clients[n % 2].post("/v1/plans", json=b).headers["location"] for n, b in enumerate(plans)
    ]
    until_running(clients[0], locations[0])
    postgres_server.restart()
    for server in pair.servers:
        server.wait_healthy(timeout=30)  # reconnected by themselves
    jobs = [finish(clients[n % 2], loc) for n, loc in enumerate(locations)]
    assert [j["status"] for j in jobs] == ["succeeded"] * 6, [j["error"] for j in jobs]
    ids = [job["id"] for job in jobs]
    stored = pair.count(f"SELECT count(*) FROM jobs WHERE id IN ({','.join(['%s'] * 6)})", ids)
    assert stored == 6  # each job once


def test_a_killed_replica_loses_no_job(pair: Pair) -> None:
    first = pair.servers[0].client()
    location = first.post("/v1/plans", json=long_plan(10_000)).headers["location"]
    until_running(first, location)
    victim = pair.owner(location.rsplit("/", 1)[1])
    survivor = pair.servers[1 - pair.servers.index(victim)]
    killed = time.monotonic()
    victim.stop(signal.SIGKILL)  # the server and its worker, at once
    job = finish(survivor.client(), location, timeout=90)
    took = time.monotonic() - killed
    # Its lease expired (6 s), the survivor re-queued and ran it, with the same seed.
    assert job["status"] == "succeeded" and job["attempts"] == 2, job
    assert took < 90
    quick = {**CASE_I, "optimizer": {"seed": 1, "iterations": 20}}
    after = survivor.client().post("/v1/plans", json=quick).headers["location"]
    assert finish(survivor.client(), after)["status"] == "succeeded"  # it keeps planning
