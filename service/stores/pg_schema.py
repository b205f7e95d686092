"""The PostgreSQL store's schema, versioned: migration ``n`` takes the database from version
``n - 1`` to ``n``, and :func:`migrate` applies what is missing at start-up.

Several replicas may start at once: the migration runs in one transaction holding a
transaction-level advisory lock, so one replica migrates and the others wait for it, then find
the schema current. ``schema_version`` holds one row per applied migration.

The ``jobs`` table carries what claiming jobs across replicas needs: ``owner`` (the replica
running the job), ``lease_expires_at`` (server time, ``timestamptz``: replicas' clocks are not
compared) and ``attempts`` (how many times the job was started: the bound on re-queueing).
"""

from __future__ import annotations

from psycopg import Connection
from psycopg.rows import DictRow

# The advisory lock key of the migration (any bigint the service alone uses).
MIGRATION_LOCK = 0x70617468706C616E  # "pathplan"

MIGRATIONS: tuple[tuple[str, ...], ...] = (
    (
        """
        CREATE TABLE jobs (
            seq bigint GENERATED ALWAYS AS IDENTITY UNIQUE,
            id text PRIMARY KEY,
            kind text NOT NULL,
            status text NOT NULL
                CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
            request jsonb NOT NULL,
            result jsonb,
            error text,
            progress jsonb NOT NULL DEFAULT '{}',
            created_at double precision NOT NULL,
            started_at double precision,
            finished_at double precision,
            cancel_requested boolean NOT NULL DEFAULT false,
            attempts integer NOT NULL DEFAULT 0,
            worker_pid integer,
            map_id text,
            version bigint NOT NULL DEFAULT 0,
            owner text,
            lease_expires_at timestamptz
        )
        """,
        "CREATE INDEX jobs_kind_seq ON jobs (kind, seq DESC)",
        "CREATE INDEX jobs_queued ON jobs (seq) WHERE status = 'queued'",
        "CREATE INDEX jobs_lease ON jobs (lease_expires_at) WHERE status = 'running'",
        "CREATE INDEX jobs_unfinished_map ON jobs (map_id) "
        "WHERE map_id IS NOT NULL AND status IN ('queued', 'running')",
        """
        CREATE TABLE idempotency (
            key text NOT NULL,
            kind text NOT NULL,
            body_hash text NOT NULL,
            job_id text NOT NULL,
            created_at double precision NOT NULL,
            PRIMARY KEY (key, kind)
        )
        """,
        "CREATE INDEX idempotency_job ON idempotency (job_id)",
        """
        CREATE TABLE cell_results (
            job_id text NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
            cell integer NOT NULL,
            result jsonb NOT NULL,
            PRIMARY KEY (job_id, cell)
        )
        """,
        """
        CREATE TABLE maps (
            id text PRIMARY KEY,
            name text,
            source text NOT NULL,
            width integer NOT NULL,
            height integer NOT NULL,
            cell_size double precision NOT NULL,
            origin_x double precision NOT NULL,
            origin_y double precision NOT NULL,
            blocked_cells integer NOT NULL,
            bits bytea NOT NULL,
            created_at double precision NOT NULL,
            listed boolean NOT NULL DEFAULT false
        )
        """,
        "CREATE INDEX maps_listed ON maps (created_at DESC) WHERE listed",
    ),
)
LATEST = len(MIGRATIONS)


class SchemaTooNew(Exception):
    """The database was migrated by a newer release of the service than this one."""


def migrate(connection: Connection[DictRow]) -> int:
    """Bring the schema to :data:`LATEST` (in one transaction); the version found before."""
    with connection.transaction():
        connection.execute("SELECT pg_advisory_xact_lock(%s)", (MIGRATION_LOCK,))
        connection.execute(
            "CREATE TABLE IF NOT EXISTS schema_version ("
            "version integer PRIMARY KEY, applied_at timestamptz NOT NULL DEFAULT now())"
        )
        row = connection.execute(
            "SELECT coalesce(max(version), 0) AS version FROM schema_version"
        ).fetchone()
        found = 0 if row is None else int(row["version"])
        if found > LATEST:
            raise SchemaTooNew(f"schema version {found}, this service knows {LATEST}")
        for version in range(found + 1, LATEST + 1):
            for statement in MIGRATIONS[version - 1]:
                connection.execute(statement)
            connection.execute("INSERT INTO schema_version (version) VALUES (%s)", (version,))
    return found
