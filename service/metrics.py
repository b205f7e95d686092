"""Prometheus metrics with ``prometheus-client``: one registry per app.

Everything is counted in the API process: workers report what they did (a map cache hit or
miss, a cell's duration) with their task's outcome, so no multiprocess collection is needed,
and it works the same when the workers are on a Dask cluster. Gauges of the queue, the
workers and the stored jobs are read when ``/metrics`` is scraped, through the two small
protocols below (the job manager and the store satisfy them), so this module imports nothing
of the service.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Protocol

from prometheus_client import (
    CollectorRegistry,
    Counter,
    Histogram,
    disable_created_metrics,
    generate_latest,
)
from prometheus_client.core import GaugeMetricFamily, Metric
from prometheus_client.registry import Collector

BUCKETS = (0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 300.0, 900.0, 3600.0)


class QueueState(Protocol):
    """What the job manager tells a scrape: its queue and its workers."""

    @property
    def queue_depth(self) -> int: ...

    @property
    def running_count(self) -> int: ...

    @property
    def running_tasks(self) -> int: ...

    @property
    def capacity(self) -> int: ...


class StoredCounts(Protocol):
    """What the store tells a scrape: jobs by kind and status, and the listed maps."""

    def counts(self) -> dict[tuple[str, str], int]: ...

    def map_count(self) -> int: ...


class ServiceMetrics:
    """The service's counters and histograms, and the collector of its state gauges."""

    def __init__(self) -> None:
        disable_created_metrics()  # type: ignore[no-untyped-call]  # no *_created series
        self.registry = CollectorRegistry()
        registry = self.registry
        self.requests = Counter(
            "pathplan_http_requests",
            "HTTP requests by method, route and status.",
            ["method", "route", "status"],
            registry=registry,
        )
        self.worker_crashes = Counter(
            "pathplan_worker_crashes",
            "Worker processes that died without the service stopping them.",
            registry=registry,
        )
        self.requeued = Counter(
            "pathplan_jobs_requeued",
            "Running jobs put back in the queue at shutdown (they resume at the next start).",
            registry=registry,
        )
        self.plan_durations = Histogram(
            "pathplan_plan_duration_seconds",
            "Wall time of succeeded plan jobs, from their start on a worker.",
            buckets=BUCKETS,
            registry=registry,
        )
        self.benchmark_durations = Histogram(
            "pathplan_benchmark_duration_seconds",
            "Wall time of succeeded benchmark jobs, from their first cell's start.",
            buckets=BUCKETS,
            registry=registry,
        )
        self.cell_durations = Histogram(
            "pathplan_benchmark_cell_duration_seconds",
            "Run time of benchmark cells on their worker.",
            buckets=BUCKETS,
            registry=registry,
        )
        self.map_cache = Counter(
            "pathplan_map_cache_lookups",
            "Stored-map grid lookups by process (api, worker) and result (hit, miss).",
            ["process", "result"],
            registry=registry,
        )

    def job_duration(self, kind: str) -> Histogram:
        return self.plan_durations if kind == "plan" else self.benchmark_durations

    def watch(self, store: StoredCounts, manager: QueueState) -> None:
        """Report the queue, the workers and the stored jobs and maps at every scrape."""
        self.registry.register(_StateCollector(store, manager))

    def render(self) -> bytes:
        return generate_latest(self.registry)


class _StateCollector(Collector):
    def __init__(self, store: StoredCounts, manager: QueueState) -> None:
        self.store, self.manager = store, manager

    def collect(self) -> Iterator[Metric]:
        manager = self.manager
        yield GaugeMetricFamily(
            "pathplan_queue_depth", "Jobs waiting to start.", value=manager.queue_depth
        )
        yield GaugeMetricFamily(
            "pathplan_jobs_running", "Jobs started and not ended.", value=manager.running_count
        )
        yield GaugeMetricFamily(
            "pathplan_tasks_running",
            "Tasks (plans, benchmark cells) on the workers.",
            value=manager.running_tasks,
        )
        yield GaugeMetricFamily(
            "pathplan_workers", "Tasks the workers can run at once.", value=manager.capacity
        )
        jobs = GaugeMetricFamily(
            "pathplan_jobs", "Stored jobs by kind and status.", labels=["kind", "status"]
        )
        for (kind, status), count in sorted(self.store.counts().items()):
            jobs.add_metric([kind, status], count)
        yield jobs
        yield GaugeMetricFamily(
            "pathplan_stored_maps", "Maps stored with POST /v1/maps.", value=self.store.map_count()
        )
