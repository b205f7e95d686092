"""The SQLite store (stdlib sqlite3, WAL): the embedded default, one file on one machine.

Only the API process writes. Local worker processes open their own read-only connection to
load a map's grid (:class:`SqliteGridReader`) when their cache does not hold it.
"""

from __future__ import annotations

import builtins
import json
import sqlite3
import threading
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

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

SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT UNIQUE NOT NULL,
    kind TEXT NOT NULL,
    status TEXT NOT NULL,
    request TEXT NOT NULL,
    result TEXT,
    error TEXT,
    progress TEXT NOT NULL DEFAULT '{}',
    created_at REAL NOT NULL,
    started_at REAL,
    finished_at REAL,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    attempts INTEGER NOT NULL DEFAULT 0,
    worker_pid INTEGER
);
CREATE INDEX IF NOT EXISTS jobs_status ON jobs (status);
CREATE TABLE IF NOT EXISTS idempotency (
    key TEXT NOT NULL,
    kind TEXT NOT NULL,
    body_hash TEXT NOT NULL,
    job_id TEXT NOT NULL,
    created_at REAL NOT NULL,
    PRIMARY KEY (key, kind)
);
CREATE TABLE IF NOT EXISTS cell_results (
    job_id TEXT NOT NULL,
    cell INTEGER NOT NULL,
    result TEXT NOT NULL,
    PRIMARY KEY (job_id, cell)
);
CREATE TABLE IF NOT EXISTS maps (
    id TEXT PRIMARY KEY,
    name TEXT,
    source TEXT NOT NULL,
    width INTEGER NOT NULL,
    height INTEGER NOT NULL,
    cell_size REAL NOT NULL,
    origin_x REAL NOT NULL,
    origin_y REAL NOT NULL,
    blocked_cells INTEGER NOT NULL,
    bits BLOB NOT NULL,
    created_at REAL NOT NULL,
    listed INTEGER NOT NULL DEFAULT 0
);
"""
# Columns added since the first release of the schema (a database from then is upgraded).
ADDED_COLUMNS = {
    "map_id": "TEXT",
    "version": "INTEGER NOT NULL DEFAULT 0",
    "owner": "TEXT",
    "lease_expires_at": "REAL",
}


def connect(path: str) -> sqlite3.Connection:
    """A connection in WAL mode with a generous busy timeout."""
    connection = sqlite3.connect(path, timeout=30.0, isolation_level=None, check_same_thread=False)
    connection.row_factory = sqlite3.Row
    connection.execute("PRAGMA journal_mode=WAL")
    connection.execute("PRAGMA synchronous=NORMAL")
    connection.execute("PRAGMA busy_timeout=30000")
    return connection


def read_grid(connection: sqlite3.Connection, map_id: str) -> EncodedGrid | None:
    """A stored map's grid, listed or not (what a worker needs to run a queued job)."""
    row = connection.execute(
        "SELECT width, height, cell_size, origin_x, origin_y, bits FROM maps WHERE id = ?",
        (map_id,),
    ).fetchone()
    return None if row is None else grid_from_row(row)


class SqliteGridReader:
    """A worker process's grid loader: its own connection, opened at the first load."""

    def __init__(self, path: str, replica: str | None = None) -> None:
        self.path = path
        self.replica = replica or replica_name()
        self._connection: sqlite3.Connection | None = None

    def __getstate__(self) -> dict[str, Any]:
        return {"path": self.path, "_connection": None}

    def __call__(self, map_id: str) -> EncodedGrid | None:
        self._connection = self._connection or connect(self.path)
        return read_grid(self._connection, map_id)


class SqliteStore:
    """Thread-safe access to the database file from the API process (a :class:`JobStore`)."""

    def __init__(self, path: str, replica: str | None = None) -> None:
        self.path = path
        self.replica = replica or replica_name()
        self._lock = threading.Lock()
        self._db = connect(path)
        self._db.executescript(SCHEMA)
        present = {row["name"] for row in self._db.execute("PRAGMA table_info(jobs)")}
        for name, declaration in ADDED_COLUMNS.items():
            if name not in present:
                self._db.execute(f"ALTER TABLE jobs ADD COLUMN {name} {declaration}")
        self._db.execute("CREATE INDEX IF NOT EXISTS jobs_map ON jobs (map_id)")

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def grid_reader(self) -> GridSource:
        return SqliteGridReader(self.path)

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield self._db
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")

    # -- jobs -------------------------------------------------------------------------------

    def create(
        self,
        kind: str,
        spec: dict[str, Any],
        idempotency: tuple[str, str] | None = None,
        map_id: str | None = None,
        inline_map: EncodedGrid | None = None,
    ) -> tuple[JobRecord, bool]:
        """Insert a queued job; with an idempotency ``(key, body_hash)``, reuse the earlier one.

        ``map_id`` names the stored map the job plans on (MapGone when it is not listed);
        an ``inline_map`` is stored (unlisted) in the same transaction. Returns the job and
        whether it was created now.
        """
        now = time.time()
        with self._transaction() as db:
            if idempotency is not None:
                key, body_hash = idempotency
                row = db.execute(
                    "SELECT body_hash, job_id FROM idempotency WHERE key = ? AND kind = ?",
                    (key, kind),
                ).fetchone()
                if row is not None:
                    if row["body_hash"] != body_hash:
                        raise IdempotencyConflict(key)
                    existing = db.execute(
                        "SELECT * FROM jobs WHERE id = ?", (row["job_id"],)
                    ).fetchone()
                    if existing is not None:
                        return JobRecord.from_row(existing), False
            if inline_map is not None:
                _insert_map(db, inline_map, None, "inline", now, listed=False)
            elif map_id is not None:
                listed = db.execute("SELECT listed FROM maps WHERE id = ?", (map_id,)).fetchone()
                if listed is None or not listed[0]:
                    raise MapGone(map_id)
            job_id = uuid.uuid4().hex
            db.execute(
                "INSERT INTO jobs (id, kind, status, request, created_at, map_id) "
                "VALUES (?, ?, 'queued', ?, ?, ?)",
                (job_id, kind, json.dumps(spec), now, map_id),
            )
            if idempotency is not None:
                db.execute(
                    "INSERT OR REPLACE INTO idempotency VALUES (?, ?, ?, ?, ?)",
                    (idempotency[0], kind, idempotency[1], job_id, now),
                )
            row = db.execute("SELECT * FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return JobRecord.from_row(row), True

    def find_idempotent(self, kind: str, key: str, body_hash: str) -> JobRecord | None:
        """The job an idempotency key made; IdempotencyConflict if the body differs."""
        with self._lock:
            row = self._db.execute(
                "SELECT body_hash, job_id FROM idempotency WHERE key = ? AND kind = ?", (key, kind)
            ).fetchone()
        if row is None:
            return None
        if row["body_hash"] != body_hash:
            raise IdempotencyConflict(key)
        return self.get(row["job_id"])

    def get(
        self, job_id: str, kind: str | None = None, with_result: bool = True
    ) -> JobRecord | None:
        with self._lock:
            row = self._db.execute("SELECT * FROM jobs WHERE id = ?", (job_id,)).fetchone()
        if row is None or (kind is not None and row["kind"] != kind):
            return None
        return JobRecord.from_row(row, with_result)

    def list(
        self, kind: str, limit: int, offset: int, status: str | None = None
    ) -> tuple[list[JobRecord], int]:
        where, args = "kind = ?", [kind]
        if status is not None:
            where += " AND status = ?"
            args.append(status)
        with self._lock:
            total = self._db.execute(f"SELECT COUNT(*) FROM jobs WHERE {where}", args).fetchone()[0]
            rows = self._db.execute(
                f"SELECT * FROM jobs WHERE {where} ORDER BY seq DESC LIMIT ? OFFSET ?",
                [*args, limit, offset],
            ).fetchall()
        return [JobRecord.from_row(r, with_result=False) for r in rows], int(total)

    def counts(self) -> dict[tuple[str, str], int]:
        with self._lock:
            rows = self._db.execute(
                "SELECT kind, status, COUNT(*) FROM jobs GROUP BY kind, status"
            ).fetchall()
        return {(r[0], r[1]): int(r[2]) for r in rows}

    def queued_count(self) -> int:
        with self._lock:
            row = self._db.execute("SELECT COUNT(*) FROM jobs WHERE status = 'queued'").fetchone()
        return int(row[0])

    def requeue_unfinished(self) -> int:
        """At start-up: every running job becomes queued again (one process owns the file)."""
        with self._transaction() as db:
            changed = db.execute(
                "UPDATE jobs SET status = 'queued', progress = '{}', worker_pid = NULL, "
                "started_at = NULL, owner = NULL, lease_expires_at = NULL, "
                "version = version + 1 WHERE status = 'running'"
            ).rowcount
            _purge_maps(db)
        return int(changed)

    def claim(self, count: int, lease_s: float) -> builtins.list[JobRecord]:
        now = time.time()
        with self._transaction() as db:
            ids = [
                r[0]
                for r in db.execute(
                    "SELECT id FROM jobs WHERE status = 'queued' ORDER BY seq LIMIT ?", (count,)
                )
            ]
            rows = []
            for job_id in ids:
                db.execute(
                    "UPDATE jobs SET status = 'running', started_at = ?, "
                    "attempts = attempts + 1, owner = ?, lease_expires_at = ?, "
                    "version = version + 1 WHERE id = ?",
                    (now, self.replica, now + lease_s, job_id),
                )
                rows.append(db.execute("SELECT * FROM jobs WHERE id = ?", (job_id,)).fetchone())
        return [JobRecord.from_row(r, with_result=False) for r in rows]

    def renew(self, job_ids: builtins.list[str], lease_s: float) -> dict[str, bool]:
        held = {}
        with self._transaction() as db:
            for job_id in job_ids:
                row = db.execute(
                    "UPDATE jobs SET lease_expires_at = ? WHERE id = ? AND owner = ? "
                    "AND status = 'running' RETURNING cancel_requested",
                    (time.time() + lease_s, job_id, self.replica),
                ).fetchone()
                if row is not None:
                    held[job_id] = bool(row[0])
        return held

    def reap_expired(self, max_attempts: int) -> tuple[builtins.list[str], builtins.list[str]]:
        now = time.time()
        with self._transaction() as db:
            expired = db.execute(
                "SELECT id, owner, attempts FROM jobs WHERE status = 'running' "
                "AND lease_expires_at < ? ORDER BY seq",
                (now,),
            ).fetchall()
            again, failed = [], []
            for row in expired:
                if row["attempts"] < max_attempts:
                    again.append(row["id"])
                    db.execute(
                        "UPDATE jobs SET status = 'queued', progress = '{}', worker_pid = NULL, "
                        "started_at = NULL, owner = NULL, lease_expires_at = NULL, "
                        "version = version + 1 WHERE id = ?",
                        (row["id"],),
                    )
                else:
                    failed.append(row["id"])
                    db.execute(
                        "UPDATE jobs SET status = 'failed', error = ?, finished_at = ?, "
                        "owner = NULL, lease_expires_at = NULL, version = version + 1 "
                        "WHERE id = ?",
                        (lease_lost(row["owner"], row["attempts"]), now, row["id"]),
                    )
                    db.execute("DELETE FROM cell_results WHERE job_id = ?", (row["id"],))
            if failed:
                _purge_maps(db)
        return again, failed

    def requeue(self, job_id: str) -> None:
        """Running back to queued (shutdown); finished benchmark cells are kept."""
        with self._transaction() as db:
            db.execute(
                "UPDATE jobs SET status = 'queued', worker_pid = NULL, progress = '{}', "
                "owner = NULL, lease_expires_at = NULL, version = version + 1 "
                "WHERE id = ? AND status = 'running' AND owner = ?",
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
        """A queued job, or a running one this process holds, to a terminal state."""
        with self._transaction() as db:
            changed = db.execute(
                "UPDATE jobs SET status = ?, result = ?, error = ?, finished_at = ?, "
                "progress = COALESCE(?, progress), owner = NULL, lease_expires_at = NULL, "
                "version = version + 1 WHERE id = ? "
                "AND (status = 'queued' OR (status = 'running' AND owner = ?))",
                (
                    status,
                    None if result is None else json_text.dumps(result),
                    error,
                    time.time(),
                    None if progress is None else json.dumps(progress),
                    job_id,
                    self.replica,
                ),
            ).rowcount
            if changed:
                db.execute("DELETE FROM cell_results WHERE job_id = ?", (job_id,))
                _purge_maps(db)
        return bool(changed)

    def request_cancel(self, job_id: str) -> None:
        with self._transaction() as db:
            db.execute("UPDATE jobs SET cancel_requested = 1 WHERE id = ?", (job_id,))

    def set_progress(self, job_id: str, progress: dict[str, Any]) -> bool:
        """A running job's latest progress; whether a cancel was requested."""
        with self._transaction() as db:
            row = db.execute(
                "UPDATE jobs SET progress = ?, version = version + 1 "
                "WHERE id = ? AND status = 'running' AND owner = ? RETURNING cancel_requested",
                (json.dumps(progress), job_id, self.replica),
            ).fetchone()
        return row is not None and bool(row[0])

    def set_worker(self, job_id: str, pid: int | None) -> None:
        """The process id of the worker that last started a task of the job."""
        with self._transaction() as db:
            db.execute("UPDATE jobs SET worker_pid = ? WHERE id = ?", (pid, job_id))

    def save_cell(self, job_id: str, cell: int, result: dict[str, Any]) -> None:
        """A finished benchmark cell, kept until its job ends (a restart does not re-run it)."""
        with self._transaction() as db:
            db.execute(
                "INSERT OR REPLACE INTO cell_results VALUES (?, ?, ?)",
                (job_id, cell, json.dumps(result)),
            )

    def finished_cells(self, job_id: str) -> dict[int, dict[str, Any]]:
        with self._lock:
            rows = self._db.execute(
                "SELECT cell, result FROM cell_results WHERE job_id = ?", (job_id,)
            ).fetchall()
        return {int(r["cell"]): json.loads(r["result"]) for r in rows}

    def purge(self, older_than: float) -> int:
        """Delete finished jobs (and their idempotency keys) finished before ``older_than``."""
        with self._transaction() as db:
            ids = [
                r[0]
                for r in db.execute(
                    "SELECT id FROM jobs WHERE status IN ('succeeded', 'failed', 'cancelled') "
                    "AND finished_at < ?",
                    (older_than,),
                )
            ]
            for job_id in ids:
                db.execute("DELETE FROM idempotency WHERE job_id = ?", (job_id,))
                db.execute("DELETE FROM jobs WHERE id = ?", (job_id,))
        return len(ids)

    def ping(self) -> None:
        with self._lock:
            self._db.execute("SELECT 1").fetchone()

    # -- maps -------------------------------------------------------------------------------

    def store_map(
        self, grid: EncodedGrid, name: str | None, source: str, limit: int
    ) -> tuple[MapRecord, bool]:
        """List a map (stored once per content); whether it is newly listed.

        MapStoreFull when ``limit`` maps are listed already.
        """
        now = time.time()
        with self._transaction() as db:
            row = db.execute("SELECT listed FROM maps WHERE id = ?", (grid.id,)).fetchone()
            created = row is None or not row["listed"]
            if created:
                count = db.execute("SELECT COUNT(*) FROM maps WHERE listed = 1").fetchone()[0]
                if count >= limit:
                    raise MapStoreFull(limit)
                if row is None:
                    _insert_map(db, grid, name, source, now, listed=True)
                else:
                    db.execute(
                        "UPDATE maps SET listed = 1, name = ?, source = ?, created_at = ? "
                        "WHERE id = ?",
                        (name, source, now, grid.id),
                    )
            record = db.execute(
                f"SELECT {MAP_COLUMNS} FROM maps WHERE id = ?", (grid.id,)
            ).fetchone()
        return MapRecord.from_row(record), created

    def map_record(self, map_id: str) -> MapRecord | None:
        """A listed map's metadata."""
        with self._lock:
            row = self._db.execute(
                f"SELECT {MAP_COLUMNS} FROM maps WHERE id = ? AND listed = 1", (map_id,)
            ).fetchone()
        return None if row is None else MapRecord.from_row(row)

    def is_listed(self, map_id: str) -> bool:
        with self._lock:
            row = self._db.execute(
                "SELECT 1 FROM maps WHERE id = ? AND listed = 1", (map_id,)
            ).fetchone()
        return row is not None

    def map_count(self) -> int:
        """How many maps are listed."""
        with self._lock:
            return int(self._db.execute("SELECT COUNT(*) FROM maps WHERE listed = 1").fetchone()[0])

    def grid(self, map_id: str) -> EncodedGrid | None:
        """Any stored map's grid, listed or not (jobs already queued on it)."""
        with self._lock:
            return read_grid(self._db, map_id)

    def list_maps(self) -> builtins.list[MapRecord]:
        """Listed maps, newest first."""
        with self._lock:
            rows = self._db.execute(
                f"SELECT {MAP_COLUMNS} FROM maps WHERE listed = 1 ORDER BY created_at DESC"
            ).fetchall()
        return [MapRecord.from_row(r) for r in rows]

    def delete_map(self, map_id: str) -> bool:
        """Unlist a map; its grid stays while unfinished jobs refer to it. False if unknown."""
        with self._transaction() as db:
            changed = db.execute(
                "UPDATE maps SET listed = 0 WHERE id = ? AND listed = 1", (map_id,)
            ).rowcount
            _purge_maps(db)
        return bool(changed)


def _insert_map(
    db: sqlite3.Connection,
    grid: EncodedGrid,
    name: str | None,
    source: str,
    now: float,
    *,
    listed: bool,
) -> None:
    db.execute(
        "INSERT OR IGNORE INTO maps (id, name, source, width, height, cell_size, origin_x, "
        "origin_y, blocked_cells, bits, created_at, listed) "
        "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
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
            int(listed),
        ),
    )


def _purge_maps(db: sqlite3.Connection) -> None:
    """Drop unlisted maps that no unfinished job refers to."""
    db.execute(
        "DELETE FROM maps WHERE listed = 0 AND id NOT IN (SELECT map_id FROM jobs "
        "WHERE map_id IS NOT NULL AND status IN " + UNFINISHED + ")"
    )
