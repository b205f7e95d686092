"""The SQLite job store (stdlib sqlite3, WAL): jobs, results and idempotency keys.

The API process and the worker processes open their own connections; workers only write a
job's ``progress`` and ``started_at`` and read its ``cancel_requested`` flag.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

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
"""

TERMINAL = ("succeeded", "failed", "cancelled")


def connect(path: str) -> sqlite3.Connection:
    """A connection in WAL mode with a generous busy timeout."""
    connection = sqlite3.connect(path, timeout=30.0, isolation_level=None, check_same_thread=False)
    connection.row_factory = sqlite3.Row
    connection.execute("PRAGMA journal_mode=WAL")
    connection.execute("PRAGMA synchronous=NORMAL")
    connection.execute("PRAGMA busy_timeout=30000")
    return connection


@dataclass
class JobRecord:
    """One row of ``jobs``, with JSON columns decoded."""

    id: str
    kind: str
    status: str
    request: dict[str, Any]
    result: dict[str, Any] | None
    error: str | None
    progress: dict[str, Any]
    created_at: float
    started_at: float | None
    finished_at: float | None
    cancel_requested: bool
    attempts: int

    @classmethod
    def from_row(cls, row: sqlite3.Row, with_result: bool = True) -> JobRecord:
        return cls(
            id=row["id"],
            kind=row["kind"],
            status=row["status"],
            request=json.loads(row["request"]),
            result=json.loads(row["result"]) if with_result and row["result"] else None,
            error=row["error"],
            progress=json.loads(row["progress"] or "{}"),
            created_at=row["created_at"],
            started_at=row["started_at"],
            finished_at=row["finished_at"],
            cancel_requested=bool(row["cancel_requested"]),
            attempts=row["attempts"],
        )


class IdempotencyConflict(Exception):
    """The key was used before with a different request body."""


class JobStore:
    """Thread-safe access to the job database from the API process."""

    def __init__(self, path: str) -> None:
        self.path = path
        self._lock = threading.Lock()
        self._db = connect(path)
        self._db.executescript(SCHEMA)

    def close(self) -> None:
        with self._lock:
            self._db.close()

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

    def create(
        self,
        kind: str,
        request: dict[str, Any],
        idempotency: tuple[str, str] | None = None,
    ) -> tuple[JobRecord, bool]:
        """Insert a queued job; with an idempotency ``(key, body_hash)``, reuse the earlier one.

        Returns the job and whether it was created now.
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
            job_id = uuid.uuid4().hex
            db.execute(
                "INSERT INTO jobs (id, kind, status, request, created_at) "
                "VALUES (?, ?, 'queued', ?, ?)",
                (job_id, kind, json.dumps(request), now),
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

    def ids_with_status(self, *statuses: str) -> list[str]:
        marks = ",".join("?" for _ in statuses)
        with self._lock:
            rows = self._db.execute(
                f"SELECT id FROM jobs WHERE status IN ({marks}) ORDER BY seq", statuses
            ).fetchall()
        return [r[0] for r in rows]

    def requeue_unfinished(self) -> list[str]:
        """At start-up: jobs left queued or running become queued again, in their order."""
        with self._transaction() as db:
            db.execute(
                "UPDATE jobs SET status = 'queued', progress = '{}', worker_pid = NULL, "
                "started_at = NULL WHERE status IN ('queued', 'running')"
            )
            rows = db.execute("SELECT id FROM jobs WHERE status = 'queued' ORDER BY seq").fetchall()
        return [r[0] for r in rows]

    def mark_running(self, job_id: str) -> bool:
        """Queued to running; False when the job is no longer queued (cancelled meanwhile)."""
        with self._transaction() as db:
            changed = db.execute(
                "UPDATE jobs SET status = 'running', started_at = ?, attempts = attempts + 1 "
                "WHERE id = ? AND status = 'queued'",
                (time.time(), job_id),
            ).rowcount
        return bool(changed)

    def requeue(self, job_id: str) -> None:
        with self._transaction() as db:
            db.execute(
                "UPDATE jobs SET status = 'queued', worker_pid = NULL, progress = '{}' "
                "WHERE id = ? AND status = 'running'",
                (job_id,),
            )

    def finish(
        self,
        job_id: str,
        status: str,
        result: dict[str, Any] | None = None,
        error: str | None = None,
    ) -> bool:
        """Running/queued to a terminal state; False when already terminal."""
        with self._transaction() as db:
            changed = db.execute(
                "UPDATE jobs SET status = ?, result = ?, error = ?, finished_at = ? "
                "WHERE id = ? AND status IN ('queued', 'running')",
                (
                    status,
                    None if result is None else json.dumps(result),
                    error,
                    time.time(),
                    job_id,
                ),
            ).rowcount
        return bool(changed)

    def request_cancel(self, job_id: str) -> None:
        with self._transaction() as db:
            db.execute("UPDATE jobs SET cancel_requested = 1 WHERE id = ?", (job_id,))

    def set_progress(self, job_id: str, progress: dict[str, Any]) -> None:
        """Progress relayed by the manager (for workers that cannot reach the database)."""
        with self._transaction() as db:
            db.execute(
                "UPDATE jobs SET progress = ? WHERE id = ? AND status = 'running'",
                (json.dumps(progress), job_id),
            )

    def worker_pid(self, job_id: str) -> int | None:
        with self._lock:
            row = self._db.execute("SELECT worker_pid FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return None if row is None else row[0]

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


class WorkerStore:
    """What a worker process does with the database: progress out, cancellation in."""

    def __init__(self, path: str, job_id: str) -> None:
        self.job_id = job_id
        self._db = connect(path)

    def started(self, pid: int) -> None:
        self._db.execute("UPDATE jobs SET worker_pid = ? WHERE id = ?", (pid, self.job_id))

    def progress(self, progress: dict[str, Any]) -> bool:
        """Write progress; True when a cancellation was requested."""
        self._db.execute(
            "UPDATE jobs SET progress = ? WHERE id = ?", (json.dumps(progress), self.job_id)
        )
        row = self._db.execute(
            "SELECT cancel_requested FROM jobs WHERE id = ?", (self.job_id,)
        ).fetchone()
        return bool(row is None or row[0])

    def close(self) -> None:
        self._db.close()
