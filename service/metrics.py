"""Prometheus text exposition, written by hand (no client library needed for this much)."""

from __future__ import annotations

from collections import Counter
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from service.jobs import JobManager
    from service.store import JobStore

BUCKETS = (0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 300.0)

requests: Counter[tuple[str, str, int]] = Counter()


def record_request(method: str, route: str, status: int) -> None:
    requests[(method, route, status)] += 1


def _histogram(name: str, help_text: str, values: list[float]) -> list[str]:
    lines = [f"# HELP {name} {help_text}", f"# TYPE {name} histogram"]
    for bound in BUCKETS:
        lines.append(f'{name}_bucket{{le="{bound}"}} {sum(v <= bound for v in values)}')
    lines.append(f'{name}_bucket{{le="+Inf"}} {len(values)}')
    lines.append(f"{name}_sum {sum(values):.6f}")
    lines.append(f"{name}_count {len(values)}")
    return lines


def render(store: JobStore, manager: JobManager) -> str:
    lines = [
        "# HELP pathplan_http_requests_total HTTP requests by method, route and status.",
        "# TYPE pathplan_http_requests_total counter",
    ]
    for (method, route, status), count in sorted(requests.items()):
        labels = f'method="{method}",route="{route}",status="{status}"'
        lines.append(f"pathplan_http_requests_total{{{labels}}} {count}")
    lines += [
        "# HELP pathplan_queue_depth Jobs waiting for a worker.",
        "# TYPE pathplan_queue_depth gauge",
        f"pathplan_queue_depth {manager.queue_depth}",
        "# HELP pathplan_jobs_running Jobs in the worker pool.",
        "# TYPE pathplan_jobs_running gauge",
        f"pathplan_jobs_running {manager.running_count}",
        "# HELP pathplan_jobs Stored jobs by kind and status.",
        "# TYPE pathplan_jobs gauge",
    ]
    for (kind, status), count in sorted(store.counts().items()):
        lines.append(f'pathplan_jobs{{kind="{kind}",status="{status}"}} {count}')
    lines += [
        "# HELP pathplan_worker_crashes_total Worker processes that died under a job.",
        "# TYPE pathplan_worker_crashes_total counter",
        f"pathplan_worker_crashes_total {manager.metrics.worker_crashes}",
        "# HELP pathplan_jobs_requeued_total Jobs re-queued after another job's worker died.",
        "# TYPE pathplan_jobs_requeued_total counter",
        f"pathplan_jobs_requeued_total {manager.metrics.requeued}",
    ]
    lines += _histogram(
        "pathplan_plan_duration_seconds",
        "Wall time of succeeded plan jobs in the pool.",
        manager.metrics.plan_durations,
    )
    lines += _histogram(
        "pathplan_benchmark_duration_seconds",
        "Wall time of succeeded benchmark jobs in the pool.",
        manager.metrics.benchmark_durations,
    )
    return "\n".join(lines) + "\n"
