"""What the service asks of a job store, and the records a store returns.

Two stores implement :class:`JobStore`: :class:`service.stores.sqlite.SqliteStore` (the
embedded default, one file) and :class:`service.stores.postgres.PostgresStore` (PostgreSQL,
shared by several API replicas). A job's ``spec`` is what the worker consumes
(:mod:`service.specs`); a plan's map is stored once in ``maps`` by its content-hash id and the
spec refers to it by id, also for an inline map. A map is ``listed`` when a client stored it
with ``POST /v1/maps``; unlisted maps (inline maps, deleted maps) stay while an unfinished job
refers to them and are purged after.
"""

from __future__ import annotations

import builtins
import functools
import json
import os
import socket
import uuid
from dataclasses import dataclass
from typing import Any, Protocol

from service.grid_codec import EncodedGrid, GridSource
from service.json_text import JsonText

TERMINAL = ("succeeded", "failed", "cancelled")
UNFINISHED = "('queued', 'running')"


def replica_name() -> str:
    """This process's name among the replicas: host, process id and a random suffix."""
    return f"{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex[:6]}"


def lease_lost(owner: str | None, attempts: int) -> str:
    """The reason of a job failed because its lease expired once too often."""
    return (
        f"the replica running it ({owner}) stopped renewing its lease; "
        f"started {attempts} times without finishing"
    )


class Row(Protocol):
    """A database row read by column name (``sqlite3.Row``, a psycopg ``dict_row``)."""

    def __getitem__(self, key: str, /) -> Any: ...


@dataclass
class JobRecord:
    """One job, with its JSON columns decoded (``spec`` is the worker's job spec); the result
    is kept as its JSON text (``result_json``, what a GET sends) and decoded on first use."""

    id: str
    kind: str
    status: str
    spec: dict[str, Any]
    result_json: str | None
    error: str | None
    progress: dict[str, Any]
    created_at: float
    started_at: float | None
    finished_at: float | None
    cancel_requested: bool
    attempts: int
    version: int

    @classmethod
    def from_row(cls, row: Row, with_result: bool = True) -> JobRecord:
        """From a row whose JSON columns (``request``, ``result``, ``progress``) are text."""
        return cls(
            id=row["id"],
            kind=row["kind"],
            status=row["status"],
            spec=json.loads(row["request"]),
            result_json=row["result"] if with_result and row["result"] else None,
            error=row["error"],
            progress=json.loads(row["progress"] or "{}"),
            created_at=row["created_at"],
            started_at=row["started_at"],
            finished_at=row["finished_at"],
            cancel_requested=bool(row["cancel_requested"]),
            attempts=row["attempts"],
            version=row["version"],
        )

    @functools.cached_property
    def result(self) -> dict[str, Any] | None:
        return None if self.result_json is None else json.loads(self.result_json)


@dataclass(frozen=True)
class MapRecord:
    """A stored map's metadata (its grid stays in the database)."""

    id: str
    name: str | None
    source: str
    width: int
    height: int
    cell_size: float
    origin: tuple[float, float]
    blocked_cells: int
    bytes: int
    created_at: float

    @classmethod
    def from_row(cls, row: Row) -> MapRecord:
        return cls(
            id=row["id"],
            name=row["name"],
            source=row["source"],
            width=row["width"],
            height=row["height"],
            cell_size=row["cell_size"],
            origin=(row["origin_x"], row["origin_y"]),
            blocked_cells=row["blocked_cells"],
            bytes=row["size"],
            created_at=row["created_at"],
        )


MAP_COLUMNS = (
    "id, name, source, width, height, cell_size, origin_x, origin_y, blocked_cells, "
    "length(bits) AS size, created_at"
)


def grid_from_row(row: Row) -> EncodedGrid:
    return EncodedGrid(
        row["width"],
        row["height"],
        row["cell_size"],
        (row["origin_x"], row["origin_y"]),
        bytes(row["bits"]),
    )


class IdempotencyConflict(Exception):
    """The key was used before with a different request body."""


class MapGone(Exception):
    """The job's stored map was deleted (or never stored)."""


class MapStoreFull(Exception):
    """``max_stored_maps`` maps are stored already."""


class JobStore(Protocol):
    """Jobs, their results, progress and cancellation, idempotency keys, finished benchmark
    cells and stored maps; called from the API process (blocking, thread-safe)."""

    def close(self) -> None: ...

    def grid_reader(self) -> GridSource:
        """A picklable grid loader for a local worker process (it opens its own connection)."""
        ...

    # -- jobs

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
        ...

    def find_idempotent(self, kind: str, key: str, body_hash: str) -> JobRecord | None:
        """The job an idempotency key made; IdempotencyConflict if the body differs."""
        ...

    def get(
        self, job_id: str, kind: str | None = None, with_result: bool = True
    ) -> JobRecord | None: ...

    def list(
        self, kind: str, limit: int, offset: int, status: str | None = None
    ) -> tuple[builtins.list[JobRecord], int]:
        """A page of jobs of ``kind``, newest first, and how many there are."""
        ...

    def counts(self) -> dict[tuple[str, str], int]:
        """Jobs by ``(kind, status)``."""
        ...

    def queued_count(self) -> int:
        """How many jobs wait to be claimed (by any replica)."""
        ...

    def requeue_unfinished(self) -> int:
        """At start-up: running jobs that no live process can hold become queued again; how
        many. SQLite: every one (one process owns the file). PostgreSQL: none, as another
        replica's jobs stay its own until their lease expires (:meth:`reap_expired`)."""
        ...

    def claim(self, count: int, lease_s: float) -> builtins.list[JobRecord]:
        """Take up to ``count`` queued jobs, oldest first, for this process: running, owned,
        leased for ``lease_s`` seconds, ``attempts`` counted; without their results. Two
        replicas never take the same job (PostgreSQL: ``FOR UPDATE SKIP LOCKED``)."""
        ...

    def renew(self, job_ids: builtins.list[str], lease_s: float) -> dict[str, bool]:
        """Extend the lease of those jobs this process still holds: each one held, with
        whether a cancel was requested (through any replica); a job missing is lost."""
        ...

    def reap_expired(self, max_attempts: int) -> tuple[builtins.list[str], builtins.list[str]]:
        """Running jobs whose lease expired (their process died): re-queued while they were
        started fewer than ``max_attempts`` times, else failed with a reason naming the
        lease. The ids re-queued and the ids failed."""
        ...

    def requeue(self, job_id: str) -> None:
        """Running (held by this process) back to queued (shutdown); benchmark cells kept."""

    def finish(
        self,
        job_id: str,
        status: str,
        result: dict[str, Any] | JsonText | None = None,
        error: str | None = None,
        progress: dict[str, Any] | None = None,
    ) -> bool:
        """A queued job, or a running one this process holds, to a terminal state (with the
        final progress); False otherwise (ended, or held by another replica)."""
        ...

    def request_cancel(self, job_id: str) -> None: ...

    def set_progress(self, job_id: str, progress: dict[str, Any]) -> bool:
        """A running job's latest progress, as the job manager holding it aggregates it;
        whether a cancel was requested (through any replica)."""
        ...

    def set_worker(self, job_id: str, pid: int | None) -> None:
        """The process id of the worker that last started a task of the job."""

    def save_cell(self, job_id: str, cell: int, result: dict[str, Any]) -> None:
        """A finished benchmark cell, kept until its job ends (a restart does not re-run it)."""

    def finished_cells(self, job_id: str) -> dict[int, dict[str, Any]]: ...

    def purge(self, older_than: float) -> int:
        """Delete finished jobs (and their idempotency keys) finished before ``older_than``."""
        ...

    def ping(self) -> None:
        """Raise when the database does not answer."""

    # -- maps

    def store_map(
        self, grid: EncodedGrid, name: str | None, source: str, limit: int
    ) -> tuple[MapRecord, bool]:
        """List a map (stored once per content); whether it is newly listed.

        MapStoreFull when ``limit`` maps are listed already.
        """
        ...

    def map_record(self, map_id: str) -> MapRecord | None:
        """A listed map's metadata."""
        ...

    def is_listed(self, map_id: str) -> bool: ...

    def map_count(self) -> int:
        """How many maps are listed."""
        ...

    def grid(self, map_id: str) -> EncodedGrid | None:
        """Any stored map's grid, listed or not (jobs already queued on it)."""
        ...

    def list_maps(self) -> builtins.list[MapRecord]:
        """Listed maps, newest first."""
        ...

    def delete_map(self, map_id: str) -> bool:
        """Unlist a map; its grid stays while unfinished jobs refer to it. False if unknown."""
        ...
