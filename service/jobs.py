"""The job manager: a queue of jobs in front of a backend's workers, persisted in the store.

* A job is one task (a plan) or one task per cell (a benchmark). The manager hands tasks to the
  backend while it has room, taking turns between jobs: the next queued job, or the next cell of
  a benchmark that already runs, in round-robin order. A benchmark thus spreads over every
  worker (its longest cells first, as ``pathplan bench`` starts them, so the workers end
  together), and plans queued meanwhile get a worker after at most one cell per benchmark.
* Jobs wait in the database, not here: with a free worker the manager claims the oldest
  queued job from the store (:meth:`JobStore.claim`, which on PostgreSQL several replicas
  share safely), and holds it with a lease it renews every ``lease_renew_s``. A job whose
  lease expired (its replica died) is re-queued by whichever replica reaps it first, at most
  ``max_attempts`` starts, then failed. A replica that cannot renew a job's lease in time
  (lost to another, or the database away too long) stops it without writing anything: a job
  runs on one replica at a time and only its holder writes its result. Cancellation through
  another replica reaches the holder with its next progress write or lease renewal.
* A restart on SQLite re-queues the running jobs; a benchmark's finished cells are kept, so
  after a restart only its unfinished cells run.
* A task whose worker died fails its job with the reason; no other task is touched. A job over
  its time limit stops at its next iteration; a task that does not answer within a grace period
  is abandoned (its local worker killed), and the job fails with the time limit as its reason.
* A benchmark's time limit follows its size (:func:`benchmark_time_limit`).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import logging
import time
from dataclasses import asdict, dataclass, field
from typing import Any

from planner_core.contract import json_safe
from planner_core.optimize.suite import CellResult, CellSpec, SuiteResult, estimated_cost
from service.backend import Backend, Outcome, Task
from service.json_text import JsonText
from service.metrics import ServiceMetrics
from service.settings import Settings
from service.specs import BenchmarkSpec, SpecError
from service.stores.base import TERMINAL, JobRecord, JobStore

log = logging.getLogger("service.jobs")

KILL_GRACE_S = 5.0
FLUSH_EVERY_S = 0.2
CLAIM_POLL_S = 0.5  # how often an idle replica looks for jobs queued through another
WAIT_POLL_S = 0.5  # how often a long-poll re-reads a job another replica runs
LIMIT_MARGIN = 4.0  # the estimate is for an idle machine; ours are shared


class QueueFull(Exception):
    """The queue holds ``max_queued`` jobs already."""


class NotAccepting(Exception):
    """The service is shutting down."""


def benchmark_time_limit(spec: BenchmarkSpec, settings: Settings, workers: int) -> float:
    """Four times the estimated wall time, at least ``job_timeout_s``, at most the limit."""
    estimate = spec.estimated_s(workers, settings.benchmark_rate)
    return min(settings.benchmark_timeout_s, max(settings.job_timeout_s, LIMIT_MARGIN * estimate))


@dataclass
class _Job:
    """A job that has started: its tasks still to hand over, running, and done."""

    id: str
    kind: str
    limit_s: float
    started: float
    deadline: float
    pending: collections.deque[int] = field(default_factory=collections.deque)
    running: dict[int, Task] = field(default_factory=dict)
    cells: list[CellSpec] = field(default_factory=list)
    results: dict[int, dict[str, Any]] = field(default_factory=dict)
    cell_progress: dict[int, dict[str, Any]] = field(default_factory=dict)
    spec: dict[str, Any] = field(default_factory=dict)
    suite: BenchmarkSpec | None = None
    progress: dict[str, Any] = field(default_factory=dict)
    cancelling: bool = False
    ended: bool = False
    abandoned: set[int] = field(default_factory=set)

    def task(self, index: int | None) -> Task:
        spec = self.spec if index is None else asdict(self.cells[index])
        return Task(self.id, index, spec, max(self.deadline - time.monotonic(), 0.0))

    def benchmark_progress(self) -> dict[str, Any]:
        """Cells done, and every running cell with its iteration (oldest first)."""
        assert self.suite is not None
        running = []
        for index in self.running:
            cell, report = self.cells[index], self.cell_progress.get(index, {})
            running.append(
                {
                    "algorithm": cell.algorithm,
                    "function": cell.function,
                    "iteration": report.get("iteration", 0),
                    "iterations": report.get("iterations", cell.iterations),
                    "worker": report.get("worker"),
                }
            )
        first = running[0] if running else None
        return {
            "iteration": first["iteration"] if first else 0,
            "iterations": first["iterations"] if first else self.suite.iterations,
            "cells_done": len(self.results),
            "cells": len(self.cells),
            "running_cells": running,
        }


class JobManager:
    """Owns the backend; the routes call :meth:`submit`, :meth:`cancel` and :meth:`wait`."""

    def __init__(
        self, settings: Settings, store: JobStore, backend: Backend, metrics: ServiceMetrics
    ) -> None:
        self.settings = settings
        self.store = store
        self.backend = backend
        self.metrics = metrics
        self.accepting = False
        self._turns: collections.deque[str] = collections.deque()
        self._jobs: dict[str, _Job] = {}
        self._unwritten: dict[str, tuple[Any, ...]] = {}  # ends the store did not take yet
        self._renewed = 0.0
        self._events: dict[str, asyncio.Event] = {}
        self._dirty: set[str] = set()
        self._wake: asyncio.Event | None = None
        self._tasks: list[asyncio.Task[None]] = []

    # -- lifecycle ------------------------------------------------------------------------

    async def start(self) -> None:
        self._wake = asyncio.Event()
        await self.backend.start(self)
        requeued = self.store.requeue_unfinished()
        if requeued:
            log.info("re-queued %d jobs left running", requeued)
        self._renewed = time.monotonic()
        self.accepting = True
        self._tasks = [
            asyncio.create_task(self._dispatch_forever(), name="dispatcher"),
            asyncio.create_task(self._watchdog_forever(), name="watchdog"),
            asyncio.create_task(self._flush_forever(), name="progress"),
            asyncio.create_task(self._lease_forever(), name="lease"),
            asyncio.create_task(self._janitor_forever(), name="janitor"),
        ]
        self._wake.set()

    async def stop(self) -> None:
        """Stop accepting; let running tasks finish up to the grace period; persist the rest."""
        self.accepting = False
        deadline = time.monotonic() + self.settings.shutdown_grace_s
        while self.running_tasks and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        self._write_unwritten()
        for job in self._jobs.values():
            if not job.ended:
                with contextlib.suppress(Exception):  # else its lease expires: re-queued then
                    self.store.requeue(job.id)
                self.metrics.requeued.inc()
        self._jobs.clear()
        await self.backend.stop()

    # -- the API's calls ------------------------------------------------------------------

    @property
    def queue_depth(self) -> int:
        """Jobs queued through any replica."""
        return self.store.queued_count()

    @property
    def running_count(self) -> int:
        """Jobs that have started and not ended."""
        return sum(not job.ended for job in self._jobs.values())

    @property
    def running_tasks(self) -> int:
        return sum(len(job.running) for job in self._jobs.values())

    @property
    def capacity(self) -> int:
        return self.backend.capacity()

    def submit(
        self,
        kind: str,
        spec: dict[str, Any],
        idempotency: tuple[str, str] | None = None,
        **map_use: Any,
    ) -> tuple[JobRecord, bool]:
        """Store and queue a job (or return the earlier one for a repeated idempotency key).

        ``map_use`` is passed to :meth:`JobStore.create` (the job's map id, an inline map).
        """
        if not self.accepting:
            raise NotAccepting
        if idempotency is not None:
            earlier = self.store.find_idempotent(kind, *idempotency)
            if earlier is not None:
                return earlier, False
        if self.store.queued_count() >= self.settings.max_queued:
            raise QueueFull
        record, created = self.store.create(kind, spec, idempotency, **map_use)
        if created:
            self._notify()
        return record, created

    def cancel(self, job_id: str) -> None:
        """Cancel a queued job now, or ask a running one to stop at its next iteration (on
        another replica: that replica reads the request with its next progress or lease)."""
        self.store.request_cancel(job_id)
        job = self._jobs.get(job_id)
        if job is not None:
            self._cancel_running(job)
            return
        # Queued: cancelled now. Running on another replica: not changed here (not ours).
        ended = job_id not in self._unwritten and self.store.finish(
            job_id, "cancelled", error="cancelled on request"
        )
        if ended:
            self._terminal(job_id)

    def _cancel_running(self, job: _Job) -> None:
        if job.ended or job.cancelling:
            return
        job.cancelling = True
        job.pending.clear()
        with contextlib.suppress(ValueError):
            self._turns.remove(job.id)
        for task in job.running.values():
            self.backend.cancel(task)
        if not job.running:
            self._end(job, "cancelled", error="cancelled on request")

    async def wait(self, job_id: str, timeout: float) -> None:
        """Return when the job is terminal or ``timeout`` seconds have passed (a job held
        here ends with an event; one another replica runs is re-read every WAIT_POLL_S)."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout
        while (left := deadline - loop.time()) > 0:
            event = self._events.setdefault(job_id, asyncio.Event())  # before the check
            record = self.store.get(job_id, with_result=False)
            if record is None or record.status in TERMINAL:
                return
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(event.wait(), min(left, WAIT_POLL_S))

    def healthy(self) -> bool:
        return self.accepting and self.backend.healthy()

    # -- BackendEvents ----------------------------------------------------------------------

    def started(self, task: Task, worker: str, pid: int | None) -> None:
        job = self._jobs.get(task.job_id)
        if job is None:
            return
        # The worker counts the task's time limit from now: so does the watchdog.
        job.deadline = max(job.deadline, time.monotonic() + task.time_limit_s)
        if pid is not None:
            self._quietly(self.store.set_worker, job.id, pid)
        if task.cell is not None:
            job.cell_progress.setdefault(task.cell, {})["worker"] = worker
            self._dirty.add(job.id)

    def progress(self, task: Task, progress: dict[str, Any]) -> None:
        job = self._jobs.get(task.job_id)
        if job is None or job.ended:
            return
        if task.cell is None:
            job.progress = progress
        else:
            job.cell_progress.setdefault(task.cell, {}).update(progress)
        self._dirty.add(job.id)

    def finished(self, task: Task, outcome: Outcome) -> None:
        job = self._jobs.get(task.job_id)
        if job is None or job.running.pop(task.cell if task.cell is not None else 0, None) is None:
            return
        if outcome.map_cache is not None:
            self.metrics.map_cache.labels("worker", outcome.map_cache).inc()
        abandoned = (task.cell or 0) in job.abandoned
        if job.ended:
            self._release(job)
        elif task.cell is None:
            self._plan_finished(job, outcome, abandoned)
        else:
            self._cell_finished(job, task.cell, outcome, abandoned)
        self._notify()

    def worker_died(self, worker: str, reason: str) -> None:
        log.warning("%s", reason)
        self.metrics.worker_crashes.inc()
        self._notify()

    # -- internals --------------------------------------------------------------------------

    @staticmethod
    def _quietly(write: Any, *args: Any) -> Any:
        """A store write that may fail while the database is away (logged, None)."""
        try:
            return write(*args)
        except Exception:
            log.exception("the job store did not answer")
            return None

    def _notify(self) -> None:
        if self._wake is not None:
            self._wake.set()

    def _terminal(self, job_id: str) -> None:
        event = self._events.pop(job_id, None)
        if event is not None:
            event.set()

    async def _dispatch_forever(self) -> None:
        assert self._wake is not None
        while True:
            await self._wake.wait()
            self._wake.clear()
            try:
                self._dispatch()
            except Exception:  # a bug here must not stop every later job from starting
                log.exception("dispatching failed")

    def _dispatch(self) -> None:
        """Hand tasks over while the backend has room, one job's turn at a time; claim the
        next queued job when every job here has started (so queued plans take turns with a
        running benchmark's cells, and a job waits in the store, where any replica takes it,
        not here)."""
        while self.accepting and self.running_tasks < self.backend.capacity():
            if all(j in self._jobs and self._jobs[j].running for j in self._turns):
                claimed = self.store.claim(1, self.settings.lease_s)
                for record in claimed:
                    job = self._activate(record)
                    if job is not None:
                        self._turns.append(job.id)
                if not claimed and not self._turns:
                    return
            if not self._turns:
                continue
            job_id = self._turns.popleft()
            job = self._jobs.get(job_id)
            if job is None or job.ended or not job.pending:
                continue
            index = job.pending.popleft()
            if job.pending:
                self._turns.append(job_id)
            task = job.task(None if job.kind == "plan" else index)
            if task.time_limit_s <= 0:
                self._end(job, "failed", error=self._limit_reason(job))
                continue
            job.running[index] = task
            self.backend.submit(task)

    def _activate(self, record: JobRecord) -> _Job | None:
        """Lay out a claimed job's tasks (None if it cannot run)."""
        job_id = record.id
        now = time.monotonic()
        job = _Job(job_id, record.kind, self.settings.job_timeout_s, now, now, spec=record.spec)
        self._jobs[job_id] = job
        if record.cancel_requested:
            self._end(job, "cancelled", error="cancelled on request")
            return None
        if record.attempts > self.settings.max_attempts:
            reason = f"started {record.attempts - 1} times without finishing"
            self._end(job, "failed", error=reason)
            return None
        if record.kind == "plan":
            job.pending.append(0)
        else:
            try:
                job.suite = BenchmarkSpec.from_json(record.spec)
                job.cells = job.suite.cells()
            except (SpecError, ValueError) as exc:
                self._end(job, "failed", error=f"unreadable job spec: {exc}")
                return None
            job.limit_s = benchmark_time_limit(job.suite, self.settings, self.capacity)
            job.results = self.store.finished_cells(job_id)
            longest = sorted(range(len(job.cells)), key=lambda i: -estimated_cost(job.cells[i]))
            job.pending.extend(i for i in longest if i not in job.results)
            job.progress = job.benchmark_progress()
            if not job.pending:
                self._benchmark_succeeded(job)
                return None
        job.deadline = now + job.limit_s
        self._dirty.add(job_id)
        return job

    def _plan_finished(self, job: _Job, outcome: Outcome, abandoned: bool) -> None:
        if outcome.progress:
            job.progress = outcome.progress
        if outcome.status == "succeeded":
            self.metrics.job_duration("plan").observe(time.monotonic() - job.started)
            self._end(job, "succeeded", result=outcome.result)
        elif outcome.status == "cancelled":
            self._end(job, "cancelled", error="cancelled on request")
        elif outcome.status == "timed_out" or abandoned:
            self._end(job, "failed", error=self._limit_reason(job, outcome))
        else:
            self._end(job, "failed", error=outcome.error)

    def _cell_finished(self, job: _Job, index: int, outcome: Outcome, abandoned: bool) -> None:
        job.cell_progress.pop(index, None)
        cell = job.cells[index]
        succeeded = outcome.status == "succeeded" and outcome.result is not None
        if succeeded:
            assert isinstance(outcome.result, dict)
            job.results[index] = outcome.result
            self.store.save_cell(job.id, index, outcome.result)
            self.metrics.cell_durations.observe(float(outcome.result["elapsed_s"]))
            self._dirty.add(job.id)
        if job.cancelling or outcome.status == "cancelled":
            if not job.running:
                self._end(job, "cancelled", error="cancelled on request")
        elif succeeded:
            if not job.pending and not job.running:
                self._benchmark_succeeded(job)
        elif outcome.status == "timed_out" or abandoned:
            self._end(job, "failed", error=self._limit_reason(job, outcome))
        else:
            reason = f"cell {cell.algorithm}/{cell.function}: {outcome.error}"
            self._end(job, "failed", error=reason)

    def _benchmark_succeeded(self, job: _Job) -> None:
        assert job.suite is not None
        spec = job.suite
        cells = [CellResult(**job.results[i]) for i in range(len(job.cells))]
        elapsed = time.monotonic() - job.started
        suite = SuiteResult(
            cells,
            spec.swarm_size,
            spec.dimension,
            spec.iterations,
            spec.repetitions,
            spec.seed,
            elapsed,
        )
        job.progress = {**job.benchmark_progress(), "iteration": spec.iterations}
        self.metrics.job_duration("benchmark").observe(elapsed)
        self._end(job, "succeeded", result=json_safe(asdict(suite)))

    def _limit_reason(self, job: _Job, outcome: Outcome | None = None) -> str:
        reason = f"job time limit of {job.limit_s:g} s exceeded"
        return reason + (f" ({outcome.error})" if outcome is not None and outcome.error else "")

    def _end(
        self,
        job: _Job,
        status: str,
        result: dict[str, Any] | JsonText | None = None,
        error: str | None = None,
    ) -> None:
        """Finish the job in the store now; its tasks still running are told to stop."""
        job.ended = True
        job.pending.clear()
        if job.kind == "benchmark" and job.suite is not None and status != "succeeded":
            job.progress = {**job.benchmark_progress(), "running_cells": []}
        progress = json_safe(job.progress) if job.progress else None
        self._write_end(job.id, status, result, error, progress)
        for task in job.running.values():
            self.backend.cancel(task)
        self._release(job)

    def _write_end(self, job_id: str, *end: Any) -> None:
        """Write a job's end, or keep it to write again once the store answers."""
        try:
            written = self.store.finish(job_id, *end)
        except Exception:
            log.exception("the end of job %s is kept until the job store answers", job_id)
            self._unwritten[job_id] = end
            return
        self._unwritten.pop(job_id, None)
        if written:
            self._terminal(job_id)

    def _write_unwritten(self) -> None:
        for job_id, end in list(self._unwritten.items()):
            self._write_end(job_id, *end)

    def _drop(self, job: _Job, why: str) -> None:
        """Stop a job this replica no longer holds, writing nothing (its holder does)."""
        log.warning("job %s stopped here: %s", job.id, why)
        job.ended = True
        job.pending.clear()
        for task in job.running.values():
            self.backend.cancel(task)
        self._release(job)

    def _release(self, job: _Job) -> None:
        if not job.running:
            self._jobs.pop(job.id, None)
            self._dirty.discard(job.id)

    async def _watchdog_forever(self) -> None:
        while True:
            await asyncio.sleep(0.5)
            now = time.monotonic()
            for job in list(self._jobs.values()):
                if job.ended or now < job.deadline:
                    continue
                if not job.running:
                    self._end(job, "failed", error=self._limit_reason(job))
                    continue
                if now < job.deadline + KILL_GRACE_S:
                    continue
                for index, task in list(job.running.items()):
                    if index not in job.abandoned:
                        job.abandoned.add(index)
                        self.backend.abandon(task)

    async def _flush_forever(self) -> None:
        """Write the progress of jobs that moved, a few times a second."""
        while True:
            await asyncio.sleep(FLUSH_EVERY_S)
            for job_id in list(self._dirty):
                self._dirty.discard(job_id)
                job = self._jobs.get(job_id)
                if job is None or job.ended:
                    continue
                if job.kind == "benchmark":
                    job.progress = job.benchmark_progress()
                if self._quietly(self.store.set_progress, job_id, json_safe(job.progress)):
                    self._cancel_running(job)

    async def _lease_forever(self) -> None:
        """Renew the leases of the jobs held here, read their cancel requests, reap the jobs
        of replicas that died, and look for jobs queued through other replicas."""
        next_renewal = 0.0
        while True:
            await asyncio.sleep(CLAIM_POLL_S)
            self._notify()  # the dispatcher claims when it has room
            if time.monotonic() >= next_renewal:
                next_renewal = time.monotonic() + self.settings.lease_renew_s
                try:
                    self._renew()
                except Exception:
                    log.exception("renewing the leases failed")
                    self._drop_unrenewed()

    def _renew(self) -> None:
        self._write_unwritten()
        held = [job.id for job in self._jobs.values() if not job.ended]
        held += list(self._unwritten)
        renewed = self.store.renew(held, self.settings.lease_s) if held else {}
        self._renewed = time.monotonic()
        for job in list(self._jobs.values()):
            if job.ended:
                continue
            if job.id not in renewed:
                self._drop(job, "its lease was lost")
            elif renewed[job.id]:
                self._cancel_running(job)
        requeued, failed = self.store.reap_expired(self.settings.max_attempts)
        for job_id in failed:
            log.warning("job %s failed: its lease expired too often", job_id)
        if requeued:
            log.warning("re-queued %d jobs whose lease expired", len(requeued))
            self.metrics.requeued.inc(len(requeued))

    def _drop_unrenewed(self) -> None:
        """With the store away for almost a lease, stop the jobs held here before another
        replica may take them over."""
        margin = self.settings.lease_s - 2 * self.settings.lease_renew_s
        if time.monotonic() - self._renewed < margin:
            return
        for job in list(self._jobs.values()):
            if not job.ended:
                self._drop(job, "its lease could not be renewed")

    async def _janitor_forever(self) -> None:
        while True:
            removed = self.store.purge(time.time() - self.settings.retention_s)
            if removed:
                log.info("removed %d finished jobs past retention", removed)
            await asyncio.sleep(60.0)
