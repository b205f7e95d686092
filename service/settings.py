"""Service configuration: environment variables with the ``PLANNER_`` prefix (settings.md)."""

from __future__ import annotations

import os

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Every setting of the service, each an environment variable ``PLANNER_<NAME>``."""

    model_config = SettingsConfigDict(env_prefix="PLANNER_", extra="ignore")

    host: str = Field("127.0.0.1", description="address uvicorn listens on")
    port: int = Field(8000, description="port uvicorn listens on")
    workers: int = Field(
        default_factory=lambda: os.cpu_count() or 1, ge=1, description="worker processes"
    )
    max_queued: int = Field(256, ge=1, description="queued jobs before POST answers 503")
    job_timeout_s: float = Field(300.0, gt=0, description="wall-clock limit of one job")
    db: str = Field("./pathplan-jobs.sqlite3", description="path of the SQLite job store")
    database_url: str | None = Field(
        None,
        description="a postgresql:// URL: keep jobs and maps in PostgreSQL (over PLANNER_DB)",
    )
    retention_s: float = Field(7 * 86400.0, gt=0, description="how long finished jobs are kept")
    api_key: str | None = Field(None, description="when set, /v1 requires this bearer token")
    dask_scheduler: str | None = Field(None, description="run jobs on this Dask scheduler")
    log_level: str = Field("info", description="log level")
    max_cells: int = Field(4_000_000, ge=1, description="largest map, in cells")
    max_control_points: int = Field(25, ge=3, description="most control points of a curve")
    max_plan_work: int = Field(
        200_000_000, ge=1, description="limit on swarm_size x iterations x search_samples"
    )
    max_benchmark_work: int = Field(
        20 * 20 * 20000 * 50 * 24, ge=1, description="limit on S x D x iterations x reps x cells"
    )
    benchmark_timeout_s: float = Field(
        3600.0,
        gt=0,
        description="longest a benchmark job may run; one estimated to need more is refused",
    )
    benchmark_rate: float = Field(
        1.0e7,
        gt=0,
        description="the estimate's speed: S x D x iterations x repetitions per worker-second",
    )
    max_stored_maps: int = Field(1000, ge=1, description="most maps POST /v1/maps may store")
    map_cache_bytes: int = Field(
        256 * 1024 * 1024,
        ge=0,
        description="per process: grids and their derived fields kept in memory, by map id",
    )
    max_body_bytes: int = Field(16 * 1024 * 1024, ge=1024, description="largest request body")
    lease_s: float = Field(
        20.0,
        gt=0,
        description="a running job's lease: another replica re-queues it once this long unrenewed",
    )
    lease_renew_s: float = Field(
        3.0, gt=0, description="how often a replica renews its jobs' leases and reaps expired ones"
    )
    max_attempts: int = Field(
        3, ge=1, description="times a job is started (its replica died) before it is failed"
    )
    shutdown_grace_s: float = Field(10.0, ge=0, description="wait for running jobs at shutdown")
