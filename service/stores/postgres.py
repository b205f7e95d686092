"""The PostgreSQL store (psycopg 3 and its connection pool): jobs and maps shared by replicas.

Every replica reads and writes the same tables, so any replica answers for any job. The schema
is versioned and migrated at start-up (:mod:`service.stores.pg_schema`). Writes that must not
interleave across replicas take a transaction-level advisory lock: one per idempotency key
(two replicas given one key make one job) and one for stored maps (the listed-map limit, and
an unlisted map is never purged while a job being created refers to it). The pool checks a
connection before lending it, so the store reconnects by itself after a server restart.

Replicas share the queue: :meth:`PostgresStore.claim` takes queued jobs with ``FOR UPDATE
SKIP LOCKED`` and leases them to this replica (``owner``, ``lease_expires_at`` in the
server's time); only the owner renews, writes progress or ends a running job, and any replica
re-queues (or, past the attempts, fails) a job whose lease expired (:meth:`reap_expired`).

JSON columns are ``jsonb``; they are read back as text, as the SQLite store's are, so both
build their records the same way (:meth:`JobRecord.from_row`). A local worker process loads
grids through its own connection (:class:`PostgresGridReader`).
"""

from __future__ import annotations

import builtins
import json
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import psycopg
from psycopg.rows import DictRow, dict_row
from psycopg.types.string import TextLoader
from psycopg_pool import ConnectionPool

from service import json_text
from service.grid_codec import EncodedGrid, GridSource
from service.json_text import JsonText
from service.stores.base import (
    MAP_COLUMNS,
    UNFINISHED,
    IdempotencyConflict,
    JobRecord,
    MapGone,
    MapRecord,
    MapStoreFull,
    grid_from_row,
    lease_lost,
    replica_name,
)
from service.stores.pg_schema import migrate

MAPS_LOCK = 0x70617468706D6170  # "pathpmap": the advisory lock of map writes and purges
CONNECT_TIMEOUT_S = 30.0
GRID_COLUMNS = "width, height, cell_size, origin_x, origin_y, bits"

Connection = psycopg.Connection[DictRow]


def _configure(connection: Connection) -> None:
    """Read json and jsonb columns as text (the records decode them)."""
    for name in ("json", "jsonb"):
        connection.adapters.register_loader(name, TextLoader)


def _open(url: str) -> Connection:
    connection = psycopg.connect(url, autocommit=True, row_factory=dict_row, client_encoding="UTF8")
    _configure(connection)
    return connection


class PostgresGridReader:
    """A worker process's grid loader: its own connection, opened at the first load and
    opened again when the server dropped it (a restart)."""

    def __init__(self, url: str) -> None:
        self.url = url
        self._connection: Connection | None = None

    def __getstate__(self) -> dict[str, Any]:
        return {"url": self.url, "_connection": None}

    def __call__(self, map_id: str) -> EncodedGrid | None:
        if self._connection is None or self._connection.closed:
            self._connection = _open(self.url)
        try:
            return self._read(self._connection, map_id)
        except psycopg.OperationalError:
            self._connection.close()
            self._connection = _open(self.url)
            return self._read(self._connection, map_id)

    @staticmethod
    def _read(connection: Connection, map_id: str) -> EncodedGrid | None:
        row = connection.execute(
            f"SELECT {GRID_COLUMNS} FROM maps WHERE id = %s", (map_id,)
        ).fetchone()
        return None if row is None else grid_from_row(row)


class PostgresStore:
    """A :class:`JobStore` on PostgreSQL; ``replica`` names this process in ``jobs.owner``."""

    def __init__(self, url: str, replica: str | None = None, max_connections: int = 8) -> None:
        self.url = url
        self.replica = replica or replica_name()
        self._pool: ConnectionPool[Connection] = ConnectionPool(
            url,
            min_size=1,
            max_size=max_connections,
            # text as UTF-8 whatever the database's encoding (a SQL_ASCII database would
            # otherwise hand text columns back as bytes)
            kwargs={"autocommit": True, "row_factory": dict_row, "client_encoding": "UTF8"},
            configure=_configure,
            check=ConnectionPool.check_connection,
            open=False,
            name="pathplan",
        )
        self._pool.open(wait=True, timeout=CONNECT_TIMEOUT_S)
        with self._pool.connection() as connection:
            migrate(connection)

    def close(self) -> None:
        self._pool.close()

    def grid_reader(self) -> GridSource:
        return PostgresGridReader(self.url)

    @contextmanager
    def _transaction(self) -> Iterator[Connection]:
        with self._pool.connection() as connection, connection.transaction():
            yield connection

    def _one(self, query: str, args: tuple[Any, ...] = ()) -> DictRow | None:
        with self._pool.connection() as connection:
            return connection.execute(query, args).fetchone()

    # -- jobs -------------------------------------------------------------------------------

    def create(
        self,
        kind: str,
        spec: dict[str, Any],
        idempotency: tuple[str, str] | None = None,
        map_id: str | None = None,
        inline_map: EncodedGrid | None = None,
    ) -> tuple[JobRecord, bool]:
        now = time.time()
        with self._transaction() as db:
            if idempotency is not None:
                key, body_hash = idempotency
                db.execute("SELECT pg_advisory_xact_lock(hashtextextended(%s, 0))", (kind + key,))
                row = db.execute(
                    "SELECT body_hash, job_id FROM idempotency WHERE key = %s AND kind = %s",
                    (key, kind),
                ).fetchone()
                if row is not None:
                    if row["body_hash"] != body_hash:
                        raise IdempotencyConflict(key)
                    existing = db.execute(
                        "SELECT * FROM jobs WHERE id = %s", (row["job_id"],)
                    ).fetchone()
                    if existing is not None:
                        return JobRecord.from_row(existing), False
            if inline_map is not None or map_id is not None:
                db.execute("SELECT pg_advisory_xact_lock(%s)", (MAPS_LOCK,))
            if inline_map is not None:
                _insert_map(db, inline_map, None, "inline", now, listed=False)
            elif map_id is not None:
                listed = db.execute("SELECT listed FROM maps WHERE id = %s", (map_id,)).fetchone()
                if listed is None or not listed["listed"]:
                    raise MapGone(map_id)
            job_id = uuid.uuid4().hex
            created = db.execute(
                "INSERT INTO jobs (id, kind, status, request, created_at, map_id) "
                "VALUES (%s, %s, 'queued', %s::jsonb, %s, %s) RETURNING *",
                (job_id, kind, json.dumps(spec), now, map_id),
            ).fetchone()
            if idempotency is not None:
                db.execute(
                    "INSERT INTO idempotency VALUES (%s, %s, %s, %s, %s) "
                    "ON CONFLICT (key, kind) DO UPDATE SET body_hash = excluded.body_hash, "
                    "job_id = excluded.job_id, created_at = excluded.created_at",
                    (idempotency[0], kind, idempotency[1], job_id, now),
                )
        assert created is not None
        return JobRecord.from_row(created), True

    def find_idempotent(self, kind: str, key: str, body_hash: str) -> JobRecord | None:
        row = self._one(
            "SELECT body_hash, job_id FROM idempotency WHERE key = %s AND kind = %s", (key, kind)
        )
        if row is None:
            return None
        if row["body_hash"] != body_hash:
            raise IdempotencyConflict(key)
        return self.get(row["job_id"])

    def get(
        self, job_id: str, kind: str | None = None, with_result: bool = True
    ) -> JobRecord | None:
        row = self._one("SELECT * FROM jobs WHERE id = %s", (job_id,))
        if row is None or (kind is not None and row["kind"] != kind):
            return None
        return JobRecord.from_row(row, with_result)

    def list(
        self, kind: str, limit: int, offset: int, status: str | None = None
    ) -> tuple[builtins.list[JobRecord], int]:
        where, args = "kind = %s", [kind]
        if status is not None:
            where += " AND status = %s"
            args.append(status)
        with self._pool.connection() as db:
            total = db.execute(f"SELECT count(*) AS n FROM jobs WHERE {where}", args).fetchone()
            rows = db.execute(
                f"SELECT * FROM jobs WHERE {where} ORDER BY seq DESC LIMIT %s OFFSET %s",
                [*args, limit, offset],
            ).fetchall()
        assert total is not None
        return [JobRecord.from_row(r, with_result=False) for r in rows], int(total["n"])

    def counts(self) -> dict[tuple[str, str], int]:
        with self._pool.connection() as db:
            rows = db.execute(
                "SELECT kind, status, count(*) AS n FROM jobs GROUP BY kind, status"
            ).fetchall()
        return {(r["kind"], r["status"]): int(r["n"]) for r in rows}

    def queued_count(self) -> int:
        row = self._one("SELECT count(*) AS n FROM jobs WHERE status = 'queued'")
        return 0 if row is None else int(row["n"])

    def requeue_unfinished(self) -> int:
        with self._transaction() as db:
            _purge_maps(db)
        return 0

    def claim(self, count: int, lease_s: float) -> builtins.list[JobRecord]:
        with self._pool.connection() as db:
            rows = db.execute(
                "WITH picked AS (SELECT id FROM jobs WHERE status = 'queued' ORDER BY seq "
                "LIMIT %s FOR UPDATE SKIP LOCKED) "
                "UPDATE jobs SET status = 'running', started_at = %s, attempts = attempts + 1, "
                "owner = %s, lease_expires_at = now() + make_interval(secs => %s), "
                "version = version + 1 FROM picked WHERE jobs.id = picked.id RETURNING jobs.*",
                (count, time.time(), self.replica, lease_s),
            ).fetchall()
        rows.sort(key=lambda r: r["seq"])
        return [JobRecord.from_row(r, with_result=False) for r in rows]

    def renew(self, job_ids: builtins.list[str], lease_s: float) -> dict[str, bool]:
        with self._pool.connection() as db:
            rows = db.execute(
                "UPDATE jobs SET lease_expires_at = now() + make_interval(secs => %s) "
                "WHERE id = ANY(%s) AND owner = %s AND status = 'running' "
                "RETURNING id, cancel_requested",
                (lease_s, job_ids, self.replica),
            ).fetchall()
        return {r["id"]: bool(r["cancel_requested"]) for r in rows}

    def reap_expired(self, max_attempts: int) -> tuple[builtins.list[str], builtins.list[str]]:
        with self._transaction() as db:
            expired = db.execute(
                "SELECT id, owner, attempts FROM jobs WHERE status = 'running' "
                "AND lease_expires_at < now() ORDER BY seq FOR UPDATE SKIP LOCKED"
            ).fetchall()
            again = [r["id"] for r in expired if r["attempts"] < max_attempts]
            failed = [r for r in expired if r["attempts"] >= max_attempts]
            db.execute(
                "UPDATE jobs SET status = 'queued', progress = '{}', worker_pid = NULL, "
                "started_at = NULL, owner = NULL, lease_expires_at = NULL, "
                "version = version + 1 WHERE id = ANY(%s)",
                (again,),
            )
            for row in failed:
                db.execute(
                    "UPDATE jobs SET status = 'failed', error = %s, finished_at = %s, "
                    "owner = NULL, lease_expires_at = NULL, version = version + 1 "
                    "WHERE id = %s",
                    (lease_lost(row["owner"], row["attempts"]), time.time(), row["id"]),
                )
            ended = [r["id"] for r in failed]
            db.execute("DELETE FROM cell_results WHERE job_id = ANY(%s)", (ended,))
            if ended:
                _purge_maps(db)
        return again, ended

    def requeue(self, job_id: str) -> None:
        self._one(
            "UPDATE jobs SET status = 'queued', worker_pid = NULL, progress = '{}', "
            "owner = NULL, lease_expires_at = NULL, version = version + 1 "
            "WHERE id = %s AND status = 'running' AND owner = %s RETURNING id",
            (job_id, self.replica),
        )

    def finish(
        self,
        job_id: str,
        status: str,
        result: dict[str, Any] | JsonText | None = None,
        error: str | None = None,
        progress: dict[str, Any] | None = None,
    ) -> bool:
        with self._transaction() as db:
            changed = db.execute(
                "UPDATE jobs SET status = %s, result = %s::jsonb, error = %s, finished_at = %s, "
                "progress = coalesce(%s::jsonb, progress), owner = NULL, "
                "lease_expires_at = NULL, version = version + 1 WHERE id = %s "
                "AND (status = 'queued' OR (status = 'running' AND owner = %s)) RETURNING id",
                (
                    status,
                    None if result is None else json_text.dumps(result),
                    error,
                    time.time(),
                    None if progress is None else json.dumps(progress),
                    job_id,
                    self.replica,
                ),
            ).fetchone()
            if changed is not None:
                db.execute("DELETE FROM cell_results WHERE job_id = %s", (job_id,))
                _purge_maps(db)
        return changed is not None

    def request_cancel(self, job_id: str) -> None:
        self._one("UPDATE jobs SET cancel_requested = true WHERE id = %s RETURNING id", (job_id,))

    def set_progress(self, job_id: str, progress: dict[str, Any]) -> bool:
        row = self._one(
            "UPDATE jobs SET progress = %s::jsonb, version = version + 1 "
            "WHERE id = %s AND status = 'running' AND owner = %s RETURNING cancel_requested",
            (json.dumps(progress), job_id, self.replica),
        )
        return row is not None and bool(row["cancel_requested"])

    def set_worker(self, job_id: str, pid: int | None) -> None:
        self._one("UPDATE jobs SET worker_pid = %s WHERE id = %s RETURNING id", (pid, job_id))

    def save_cell(self, job_id: str, cell: int, result: dict[str, Any]) -> None:
        self._one(
            "INSERT INTO cell_results VALUES (%s, %s, %s::jsonb) ON CONFLICT (job_id, cell) "
            "DO UPDATE SET result = excluded.result RETURNING cell",
            (job_id, cell, json.dumps(result)),
        )

    def finished_cells(self, job_id: str) -> dict[int, dict[str, Any]]:
        with self._pool.connection() as db:
            rows = db.execute(
                "SELECT cell, result FROM cell_results WHERE job_id = %s", (job_id,)
            ).fetchall()
        return {int(r["cell"]): json.loads(r["result"]) for r in rows}

    def purge(self, older_than: float) -> int:
        with self._transaction() as db:
            rows = db.execute(
                "DELETE FROM jobs WHERE status IN ('succeeded', 'failed', 'cancelled') "
                "AND finished_at < %s RETURNING id",
                (older_than,),
            ).fetchall()
            ids = [r["id"] for r in rows]
            db.execute("DELETE FROM idempotency WHERE job_id = ANY(%s)", (ids,))
        return len(ids)

    def ping(self) -> None:
        self._one("SELECT 1 AS one")

    # -- maps -------------------------------------------------------------------------------

    def store_map(
        self, grid: EncodedGrid, name: str | None, source: str, limit: int
    ) -> tuple[MapRecord, bool]:
        now = time.time()
        with self._transaction() as db:
            db.execute("SELECT pg_advisory_xact_lock(%s)", (MAPS_LOCK,))
            row = db.execute("SELECT listed FROM maps WHERE id = %s", (grid.id,)).fetchone()
            created = row is None or not row["listed"]
            if created:
                count = db.execute("SELECT count(*) AS n FROM maps WHERE listed").fetchone()
                if count is not None and count["n"] >= limit:
                    raise MapStoreFull(limit)
                if row is None:
                    _insert_map(db, grid, name, source, now, listed=True)
                else:
                    db.execute(
                        "UPDATE maps SET listed = true, name = %s, source = %s, "
                        "created_at = %s WHERE id = %s",
                        (name, source, now, grid.id),
                    )
            record = db.execute(
                f"SELECT {MAP_COLUMNS} FROM maps WHERE id = %s", (grid.id,)
            ).fetchone()
        assert record is not None
        return MapRecord.from_row(record), created

    def map_record(self, map_id: str) -> MapRecord | None:
        row = self._one(f"SELECT {MAP_COLUMNS} FROM maps WHERE id = %s AND listed", (map_id,))
        return None if row is None else MapRecord.from_row(row)

    def is_listed(self, map_id: str) -> bool:
        row = self._one("SELECT 1 AS one FROM maps WHERE id = %s AND listed", (map_id,))
        return row is not None

    def map_count(self) -> int:
        row = self._one("SELECT count(*) AS n FROM maps WHERE listed")
        return 0 if row is None else int(row["n"])

    def grid(self, map_id: str) -> EncodedGrid | None:
        row = self._one(f"SELECT {GRID_COLUMNS} FROM maps WHERE id = %s", (map_id,))
        return None if row is None else grid_from_row(row)

    def list_maps(self) -> builtins.list[MapRecord]:
        with self._pool.connection() as db:
            rows = db.execute(
                f"SELECT {MAP_COLUMNS} FROM maps WHERE listed ORDER BY created_at DESC"
            ).fetchall()
        return [MapRecord.from_row(r) for r in rows]

    def delete_map(self, map_id: str) -> bool:
        with self._transaction() as db:
            db.execute("SELECT pg_advisory_xact_lock(%s)", (MAPS_LOCK,))
            changed = db.execute(
                "UPDATE maps SET listed = false WHERE id = %s AND listed RETURNING id", (map_id,)
            ).fetchone()
            _purge_maps(db)
        return changed is not None


def _insert_map(
    db: Connection, grid: EncodedGrid, name: str | None, source: str, now: float, *, listed: bool
) -> None:
    db.execute(
        "INSERT INTO maps (id, name, source, width, height, cell_size, origin_x, origin_y, "
        "blocked_cells, bits, created_at, listed) "
        "VALUES (%s, %s, %s, %s, %s, %s, %s, %s, %s, %s, %s, %s) ON CONFLICT (id) DO NOTHING",
        (
            grid.id,
            name,
            source,
            grid.width,
            grid.height,
            grid.cell_size,
            grid.origin[0],
            grid.origin[1],
            grid.blocked_cells,
            grid.bits,
            now,
            listed,
        ),
    )


def _purge_maps(db: Connection) -> None:
    """Drop unlisted maps that no unfinished job refers to (under the maps lock)."""
    db.execute("SELECT pg_advisory_xact_lock(%s)", (MAPS_LOCK,))
    db.execute(
        "DELETE FROM maps WHERE NOT listed AND NOT EXISTS (SELECT 1 FROM jobs "
        "WHERE jobs.map_id = maps.id AND jobs.status IN " + UNFINISHED + ")"
    )
