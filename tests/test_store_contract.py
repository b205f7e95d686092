"""The job-store contract, run against both stores with no mock: the SQLite file and a real
PostgreSQL server (tests/postgres.py). Each test gets an empty store."""

from __future__ import annotations

import json
import pickle
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from service.grid_codec import EncodedGrid
from service.json_text import JsonText
from service.stores.base import (
    IdempotencyConflict,
    JobStore,
    MapGone,
    MapStoreFull,
)
from service.stores.sqlite import SqliteStore
from tests.postgres import PostgresServer

SPEC = {"version": 2, "kind": "plan", "map": {"builtin": "paper_fig3"}}
LEASE_S = 30.0


def _grid(seed: int, width: int = 12, height: int = 9) -> EncodedGrid:
    blocked = np.random.default_rng(seed).random((height, width)) < 0.3
    bits = np.packbits(blocked.reshape(-1)).tobytes()
    return EncodedGrid(width, height, 0.05, (-1.0, 2.5), bits)


@pytest.fixture(params=["sqlite", "postgres"])
def replicas(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[list[JobStore]]:
    """Two stores on one database, as two replicas (two processes) open it."""
    opened: list[JobStore] = []
    if request.param == "sqlite":
        opened = [SqliteStore(str(tmp_path / "jobs.sqlite3"), f"r{n}") for n in range(2)]
    else:
        from service.stores.postgres import PostgresStore

        server: PostgresServer = request.getfixturevalue("postgres_server")
        url = server.url()
        opened = [PostgresStore(url, f"r{n}") for n in range(2)]
    yield opened
    for each in opened:
        each.close()


@pytest.fixture
def store(replicas: list[JobStore]) -> JobStore:
    return replicas[0]


def test_create_get_list_and_counts(store: JobStore) -> None:
    made = [store.create("plan", {**SPEC, "n": n})[0] for n in range(3)]
    bench, created = store.create("benchmark", {"kind": "benchmark"})
    assert created and bench.status == "queued" and bench.attempts == 0
    job = store.get(made[0].id)
    assert job is not None and job.spec == {**SPEC, "n": 0} and job.progress == {}
    assert job.result is None and job.cancel_requested is False
    assert store.get(made[0].id, "benchmark") is None and store.get("f" * 32) is None
    page, total = store.list("plan", 2, 0)
    assert total == 3 and [r.id for r in page] == [made[2].id, made[1].id]
    page, total = store.list("plan", 2, 2)
    assert [r.id for r in page] == [made[0].id]
    assert store.list("plan", 10, 0, status="running") == ([], 0)
    assert store.counts() == {("plan", "queued"): 3, ("benchmark", "queued"): 1}
    store.ping()


def test_run_progress_finish_once(store: JobStore) -> None:
    job, _ = store.create("plan", SPEC)
    [claimed] = store.claim(5, LEASE_S)
    assert claimed.id == job.id and claimed.status == "running" and store.claim(1, LEASE_S) == []
    store.set_worker(job.id, 4242)
    assert not store.set_progress(job.id, {"iteration": 3})  # no cancel requested
    running = store.get(job.id)
    assert running is not None and running.status == "running" and running.attempts == 1
    assert running.progress == {"iteration": 3} and running.started_at is not None
    assert running.version > job.version
    result = {"status": "succeeded", "cost": {"total": 1.5}, "nan": None}
    assert store.finish(job.id, "succeeded", result, progress={"iteration": 9})
    assert not store.finish(job.id, "failed", error="too late")  # a result is written once
    done = store.get(job.id)
    assert done is not None and done.status == "succeeded" and done.result == result
    assert done.progress == {"iteration": 9} and done.error is None
    assert done.finished_at is not None
    assert store.get(job.id, with_result=False).result is None  # type: ignore[union-attr]
    store.set_progress(job.id, {"iteration": 1})  # ignored once ended
    assert store.get(job.id).progress == {"iteration": 9}  # type: ignore[union-attr]


def test_a_result_written_as_json_text_reads_back_as_the_same_value(store: JobStore) -> None:
    """A worker's result arrives as JSON text (JsonText): stored without re-encoding, read
    back as text a GET splices in, and as the value it encodes."""
    job, _ = store.create("plan", SPEC)
    assert [claimed.id for claimed in store.claim(1, LEASE_S)] == [job.id]
    text = '{"status":"succeeded","path":{"x":[0.1,2.5e-07,3.0]},"min_clearance":null}'
    assert store.finish(job.id, "succeeded", JsonText(text))
    done = store.get(job.id)
    assert done is not None and done.result == json.loads(text)
    assert done.result_json is not None and json.loads(done.result_json) == json.loads(text)


def test_idempotency_keys(store: JobStore) -> None:
    first, created = store.create("plan", SPEC, ("key-1", "hash-a"))
    again, created_again = store.create("plan", SPEC, ("key-1", "hash-a"))
    assert created and not created_again and again.id == first.id
    assert store.find_idempotent("plan", "key-1", "hash-a").id == first.id  # type: ignore[union-attr]
    assert store.find_idempotent("plan", "key-2", "hash-a") is None
    assert store.find_idempotent("benchmark", "key-1", "hash-a") is None  # keys are per kind
    with pytest.raises(IdempotencyConflict):
        store.find_idempotent("plan", "key-1", "hash-b")
    with pytest.raises(IdempotencyConflict):
        store.create("plan", SPEC, ("key-1", "hash-b"))
    assert store.counts() == {("plan", "queued"): 1}


def test_cancel_requeue_and_restart(store: JobStore) -> None:
    running, _ = store.create("plan", SPEC)
    ended, _ = store.create("plan", SPEC)
    assert [r.id for r in store.claim(2, LEASE_S)] == [running.id, ended.id]
    queued, _ = store.create("plan", SPEC)
    assert store.queued_count() == 1
    store.finish(ended.id, "failed", error="boom")
    store.request_cancel(queued.id)
    assert store.get(queued.id).cancel_requested  # type: ignore[union-attr]
    store.requeue(running.id)
    back = store.get(running.id)
    assert back is not None and back.status == "queued" and back.attempts == 1
    assert [r.id for r in store.claim(1, LEASE_S)] == [running.id]  # oldest first
    store.set_progress(running.id, {"iteration": 2})
    # SQLite: one process owns the file, so a restart takes back every running job;
    # PostgreSQL: another replica's running jobs stay its own until their lease expires.
    one_process = isinstance(store, SqliteStore)
    assert store.requeue_unfinished() == (1 if one_process else 0)
    restarted = store.get(running.id)
    assert restarted is not None and restarted.status == ("queued" if one_process else "running")
    assert store.get(ended.id).status == "failed"  # type: ignore[union-attr]
    assert store.finish(queued.id, "cancelled", error="cancelled on request")


def test_benchmark_cells_kept_until_the_job_ends(store: JobStore) -> None:
    job, _ = store.create("benchmark", {"kind": "benchmark"})
    store.claim(1, LEASE_S)
    store.save_cell(job.id, 0, {"best": 1.0})
    store.save_cell(job.id, 3, {"best": 2.0})
    store.save_cell(job.id, 3, {"best": 0.5})  # a re-run cell replaces its result
    store.requeue(job.id)
    assert store.finished_cells(job.id) == {0: {"best": 1.0}, 3: {"best": 0.5}}
    store.finish(job.id, "succeeded", {"cells": 2})
    assert store.finished_cells(job.id) == {}


def test_stored_maps_by_content_hash(store: JobStore) -> None:
    grid = _grid(1)
    record, created = store.store_map(grid, "lab", "json", limit=2)
    assert created and record.id == grid.id and record.name == "lab"
    assert (record.width, record.height, record.origin) == (12, 9, (-1.0, 2.5))
    assert record.blocked_cells == grid.blocked_cells and record.bytes == len(grid.bits)
    again, created_again = store.store_map(_grid(1), "other name", "png", limit=2)
    assert not created_again and again.id == grid.id and again.name == "lab"
    assert store.grid(grid.id) == grid and store.map_record(grid.id) == record
    assert store.is_listed(grid.id) and store.map_count() == 1
    store.store_map(_grid(2), None, "yaml", limit=2)
    assert [m.id for m in store.list_maps()] == [_grid(2).id, grid.id]
    with pytest.raises(MapStoreFull):
        store.store_map(_grid(3), None, "json", limit=2)
    reader = pickle.loads(pickle.dumps(store.grid_reader()))  # as a worker process gets it
    assert reader(grid.id) == grid and reader("0" * 32) is None


def test_jobs_keep_their_maps_until_they_end(store: JobStore) -> None:
    stored = _grid(4)
    store.store_map(stored, "lab", "json", limit=10)
    job, _ = store.create("plan", SPEC, map_id=stored.id)
    assert store.delete_map(stored.id) and not store.delete_map(stored.id)
    assert not store.is_listed(stored.id) and store.map_record(stored.id) is None
    assert store.grid(stored.id) == stored  # the queued job still plans on it
    with pytest.raises(MapGone):
        store.create("plan", SPEC, map_id=stored.id)
    inline = _grid(5)
    on_inline, _ = store.create("plan", SPEC, inline_map=inline)
    assert store.grid(inline.id) == inline and not store.is_listed(inline.id)
    assert store.map_count() == 0 and store.list_maps() == []
    store.finish(job.id, "succeeded", {})
    store.finish(on_inline.id, "cancelled")
    assert store.grid(stored.id) is None and store.grid(inline.id) is None


def test_purge_finished_jobs_and_their_keys(store: JobStore) -> None:
    old, _ = store.create("plan", SPEC, ("key-old", "h"))
    kept, _ = store.create("plan", SPEC)
    store.finish(old.id, "succeeded", {})
    cutoff = time.time() + 1
    assert store.purge(cutoff) == 1
    assert store.get(old.id) is None and store.get(kept.id) is not None
    assert store.find_idempotent("plan", "key-old", "h") is None
    fresh, created = store.create("plan", SPEC, ("key-old", "h"))
    assert created and fresh.id != old.id


def test_postgres_schema_migrates_once_under_concurrent_starts(
    postgres_server: PostgresServer,
) -> None:
    import psycopg

    from service.stores.pg_schema import LATEST
    from service.stores.postgres import PostgresStore

    url = postgres_server.url()
    stores: list[PostgresStore] = []
    errors: list[BaseException] = []

    def start() -> None:
        try:
            stores.append(PostgresStore(url, max_connections=2))
        except BaseException as exc:  # collected: the assertion below names it
            errors.append(exc)

    threads = [threading.Thread(target=start) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == [] and len(stores) == 4
    job, _ = stores[0].create("plan", SPEC)
    assert all(s.get(job.id) == job for s in stores)  # one schema, seen by every "replica"
    for opened in stores:
        opened.close()
    with psycopg.connect(url) as connection:
        versions = connection.execute("SELECT version FROM schema_version").fetchall()
    assert versions == [(v,) for v in range(1, LATEST + 1)]


def test_claims_are_exclusive_and_only_the_holder_writes(replicas: list[JobStore]) -> None:
    one, other = replicas
    made = {one.create("plan", {**SPEC, "n": n})[0].id for n in range(12)}
    taken: list[list[str]] = [[], []]

    def claim_all(index: int) -> None:
        while claimed := replicas[index].claim(1, LEASE_S):
            taken[index].extend(r.id for r in claimed)

    threads = [threading.Thread(target=claim_all, args=(i,)) for i in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(taken[0] + taken[1]) == sorted(made)  # each job taken once
    mine = one.create("plan", SPEC)[0].id
    one.claim(1, LEASE_S)
    theirs = other.create("plan", SPEC)[0].id
    other.claim(1, LEASE_S)
    assert one.renew([mine, theirs], LEASE_S) == {mine: False}  # a lease is its holder's
    assert not one.finish(theirs, "failed", error="not mine")  # nor is the result
    assert not one.set_progress(theirs, {"iteration": 5})
    assert other.get(theirs).status == "running"  # type: ignore[union-attr]
    one.request_cancel(theirs)  # through any replica: the holder reads it
    assert other.renew([theirs], LEASE_S) == {theirs: True}
    assert other.set_progress(theirs, {"iteration": 6})  # read with its progress too
    assert other.finish(theirs, "cancelled", error="cancelled on request")


def test_expired_leases_are_requeued_then_failed(replicas: list[JobStore]) -> None:
    dead, survivor = replicas
    job, _ = dead.create("plan", SPEC)
    assert survivor.reap_expired(2) == ([], [])
    dead.claim(1, 0.05)  # the replica dies: nobody renews
    time.sleep(0.2)
    assert survivor.renew([job.id], LEASE_S) == {}  # not the survivor's to renew
    assert survivor.reap_expired(2) == ([job.id], [])
    again = survivor.claim(1, 0.05)
    assert [r.id for r in again] == [job.id] and again[0].attempts == 2
    time.sleep(0.2)
    assert dead.reap_expired(2) == ([], [job.id])
    failed = survivor.get(job.id)
    assert failed is not None and failed.status == "failed" and failed.finished_at is not None
    assert failed.error is not None and "(r1) stopped renewing its lease" in failed.error
    assert "started 2 times" in failed.error and survivor.claim(1, LEASE_S) == []
