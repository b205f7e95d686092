"""The job manager: a queue in front of a process pool, persisted in the job store.

* At most ``workers`` jobs are in the pool at once; the rest wait in the manager's queue (and
  in the database, so a restart re-queues them).
* A worker that dies (killed, out of memory) breaks a ``ProcessPoolExecutor`` for every job
  in it. The manager tells the job whose worker died (its exit code is not the SIGTERM the
  pool sends the others while shutting down) from the bystanders: the first is failed with
  the reason, the others are re-queued, and a new pool is built.
* A job over the time limit stops itself at its next iteration; one that does not answer
  within a grace period is killed, and fails with the time limit as its reason.
* With ``PLANNER_DASK_SCHEDULER`` the executor is a Dask cluster's instead. Progress and
  cancellation then travel through the scheduler (:mod:`service.channels`) and the manager
  relays progress into the store; a killed Dask worker makes the scheduler re-run the job on
  another worker (and fail it with ``KilledWorker`` after repeated deaths).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import json
import logging
import multiprocessing
import os
import signal
import time
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

from service.channels import DASK, LOCAL, cancel_name, progress_name
from service.settings import Settings
from service.store import TERMINAL, JobRecord, JobStore
from service.worker import run_job

log = logging.getLogger("service.jobs")

KILL_GRACE_S = 5.0
MAX_RUNS = 3


class QueueFull(Exception):
    """The queue holds ``max_queued`` jobs already."""


class NotAccepting(Exception):
    """The service is shutting down."""


@dataclass
class _Running:
    job_id: str
    future: Future[dict[str, Any]]
    pool: Executor
    started: float
    killed_for_timeout: bool = False


@dataclass
class Metrics:
    """Counters the /metrics endpoint reports."""

    plan_durations: list[float] = field(default_factory=list)
    benchmark_durations: list[float] = field(default_factory=list)
    worker_crashes: int = 0
    requeued: int = 0


def _warm_up() -> int:
    """Imported in each new worker so the first job does not pay for numpy's import."""
    import planner_core.planner  # noqa: F401

    return os.getpid()


class JobManager:
    """Owns the worker pool; the routes call :meth:`submit`, :meth:`cancel` and :meth:`wait`."""

    def __init__(
        self, settings: Settings, store: JobStore, executor: Executor | None = None
    ) -> None:
        self.settings = settings
        self.store = store
        self.metrics = Metrics()
        self.accepting = False
        self._external_executor = executor
        self._pool: Executor | None = None
        self._queue: collections.deque[str] = collections.deque()
        self._running: dict[str, _Running] = {}
        self._events: dict[str, asyncio.Event] = {}
        self._wake: asyncio.Event | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self._loop: asyncio.AbstractEventLoop | None = None
        self._recovering = False
        self._dask: Any = None

    @property
    def channel(self) -> str:
        """How workers report: through the job store, or through the Dask scheduler."""
        return DASK if self.settings.dask_scheduler else LOCAL

    # -- lifecycle ------------------------------------------------------------------------

    def _new_pool(self) -> Executor:
        if self._external_executor is not None:
            return self._external_executor
        if self.settings.dask_scheduler:
            from distributed import Client

            if self._dask is None:
                self._dask = Client(self.settings.dask_scheduler, set_as_default=False, timeout=30)
            executor: Executor = self._dask.get_executor(pure=False)
            return executor
        pool = ProcessPoolExecutor(
            max_workers=self.settings.workers, mp_context=multiprocessing.get_context("spawn")
        )
        for _ in range(self.settings.workers):
            pool.submit(_warm_up)
        return pool

    async def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._wake = asyncio.Event()
        self._pool = self._new_pool()
        self._queue.extend(self.store.requeue_unfinished())
        self.accepting = True
        self._tasks = [
            asyncio.create_task(self._dispatch_forever(), name="dispatcher"),
            asyncio.create_task(self._watchdog_forever(), name="watchdog"),
            asyncio.create_task(self._janitor_forever(), name="janitor"),
        ]
        if self._dask is not None:
            self._tasks.append(asyncio.create_task(self._relay_forever(), name="relay"))
        self._wake.set()

    async def stop(self) -> None:
        """Stop accepting; let running jobs finish up to the grace period; persist the rest."""
        self.accepting = False
        deadline = time.monotonic() + self.settings.shutdown_grace_s
        while self._running and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        for job_id in list(self._running):
            self.store.requeue(job_id)
        self._running.clear()
        if self._dask is not None:
            self._dask.close()
            self._dask = None
        elif self._pool is not None and self._external_executor is None:
            _shutdown_pool(self._pool)
        self._pool = None

    # -- the API's calls ------------------------------------------------------------------

    @property
    def queue_depth(self) -> int:
        return len(self._queue)

    @property
    def running_count(self) -> int:
        return len(self._running)

    def submit(
        self, kind: str, payload: dict[str, Any], idempotency: tuple[str, str] | None = None
    ) -> tuple[JobRecord, bool]:
        """Store and queue a job (or return the earlier one for a repeated idempotency key)."""
        if not self.accepting:
            raise NotAccepting
        if idempotency is not None:
            earlier = self.store.find_idempotent(kind, *idempotency)
            if earlier is not None:
                return earlier, False
        if len(self._queue) >= self.settings.max_queued:
            raise QueueFull
        record, created = self.store.create(kind, payload, idempotency)
        if created:
            self._queue.append(record.id)
            self._notify()
        return record, created

    def cancel(self, job_id: str) -> None:
        """Cancel a queued job now, or ask a running one to stop at its next iteration."""
        self.store.request_cancel(job_id)
        if self._dask is not None and job_id in self._running:
            from distributed import Event

            Event(cancel_name(job_id), client=self._dask).set()
        if job_id in self._queue:
            self._queue.remove(job_id)
            if self.store.finish(job_id, "cancelled", error="cancelled on request"):
                self._terminal(job_id)

    async def wait(self, job_id: str, timeout: float) -> None:
        """Return when the job is terminal or ``timeout`` seconds have passed."""
        if timeout <= 0:
            return
        event = self._events.setdefault(job_id, asyncio.Event())  # before the check: no race
        record = self.store.get(job_id, with_result=False)
        if record is None or record.status in TERMINAL:
            return
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(event.wait(), timeout)

    def healthy(self) -> bool:
        if self._dask is not None:
            return self.accepting and self._dask.status == "running"
        pool = self._pool
        broken = bool(getattr(pool, "_broken", False))
        return self.accepting and pool is not None and not broken

    # -- internals --------------------------------------------------------------------------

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
            self._dispatch()

    def _dispatch(self) -> None:
        while (
            self._queue
            and len(self._running) < self.settings.workers
            and self._pool is not None
            and not self._recovering
        ):
            job_id = self._queue.popleft()
            record = self.store.get(job_id, with_result=False)
            if record is None or not self.store.mark_running(job_id):
                continue
            if record.attempts + 1 > MAX_RUNS:
                self.store.finish(job_id, "failed", error=f"worker crashed {MAX_RUNS} times")
                self._terminal(job_id)
                continue
            if self._dask is not None:
                self._publish_empty_progress(job_id)
            try:
                future = self._pool.submit(
                    run_job,
                    job_id,
                    record.kind,
                    record.request,
                    self.store.path,
                    self.settings.job_timeout_s,
                    self.channel,
                )
            except (BrokenProcessPool, RuntimeError):
                self.store.requeue(job_id)
                self._queue.appendleft(job_id)
                self._schedule_recovery(self._pool)
                return
            running = _Running(job_id, future, self._pool, time.monotonic())
            self._running[job_id] = running
            future.add_done_callback(
                lambda f, job_id=job_id: self._loop.call_soon_threadsafe(self._completed, job_id, f)  # type: ignore[union-attr]
            )

    def _completed(self, job_id: str, future: Future[dict[str, Any]]) -> None:
        running = self._running.get(job_id)
        if running is None or running.future is not future:
            return
        try:
            outcome = future.result()
        except BrokenProcessPool:
            self._schedule_recovery(running.pool)
            return
        except Exception as exc:  # an error inside the job itself
            log.exception("job %s raised", job_id)
            outcome = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
        del self._running[job_id]
        if self._dask is not None:
            last = self._read_progress(job_id)
            if last and "pid" not in last:
                self.store.set_progress(job_id, last)
            self._forget(job_id)
        duration = time.monotonic() - running.started
        status = outcome["status"]
        self.store.finish(job_id, status, outcome.get("result"), outcome.get("error"))
        if status == "succeeded":
            record = self.store.get(job_id, with_result=False)
            durations = (
                self.metrics.plan_durations
                if record is not None and record.kind == "plan"
                else self.metrics.benchmark_durations
            )
            durations.append(duration)
        self._terminal(job_id)
        self._notify()

    def _schedule_recovery(self, pool: Executor) -> None:
        if self._recovering or pool is not self._pool:
            return
        self._recovering = True
        assert self._loop is not None
        self._loop.create_task(self._recover(pool))

    async def _recover(self, broken: Executor) -> None:
        """After a worker died: fail its job, re-queue the bystanders, build a new pool."""
        await asyncio.sleep(0.3)  # let the pool's own shutdown reap the other workers
        processes = dict(getattr(broken, "_processes", None) or {})
        exit_codes = {pid: p.exitcode for pid, p in processes.items()}
        victims = [r for r in self._running.values() if r.pool is broken]
        self.metrics.worker_crashes += 1
        for running in victims:
            pid = self.store.worker_pid(running.job_id)
            code = exit_codes.get(pid) if pid is not None else None
            if running.killed_for_timeout:
                reason = (
                    f"job time limit of {self.settings.job_timeout_s:g} s exceeded (worker killed)"
                )
            elif pid is not None and code is not None and code != -signal.SIGTERM:
                reason = f"worker process {pid} died ({_describe_exit(code)})"
            else:
                reason = None
            del self._running[running.job_id]
            if reason is not None:
                self.store.finish(running.job_id, "failed", error=reason)
                self._terminal(running.job_id)
            else:
                self.store.requeue(running.job_id)
                self._queue.appendleft(running.job_id)
                self.metrics.requeued += 1
        if self._external_executor is None:
            _shutdown_pool(broken)
            self._pool = self._new_pool()
        self._recovering = False
        self._notify()

    async def _watchdog_forever(self) -> None:
        while True:
            await asyncio.sleep(0.5)
            limit = self.settings.job_timeout_s + KILL_GRACE_S
            now = time.monotonic()
            for running in list(self._running.values()):
                if running.killed_for_timeout or now - running.started <= limit:
                    continue
                if self._dask is not None:
                    self._abandon(running)
                    continue
                pid = self.store.worker_pid(running.job_id)
                running.killed_for_timeout = True
                if pid is not None:
                    log.warning("killing worker %s of overdue job %s", pid, running.job_id)
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(pid, signal.SIGKILL)

    def _abandon(self, running: _Running) -> None:
        """Dask: a task past the limit cannot be killed from here; fail the job and move on."""
        from distributed import Event

        Event(cancel_name(running.job_id), client=self._dask).set()
        del self._running[running.job_id]
        reason = f"job time limit of {self.settings.job_timeout_s:g} s exceeded"
        if self.store.finish(running.job_id, "failed", error=reason):
            self._terminal(running.job_id)
        self._notify()

    async def _relay_forever(self) -> None:
        """Dask: copy each running job's progress from the scheduler into the store."""
        while True:
            await asyncio.sleep(0.2)
            for job_id in list(self._running):
                progress = await asyncio.to_thread(self._read_progress, job_id)
                if progress and "pid" not in progress:
                    self.store.set_progress(job_id, progress)

    def _publish_empty_progress(self, job_id: str) -> None:
        """Dask: create the job's progress variable, so reading it never waits."""
        from distributed import Variable

        Variable(progress_name(job_id), client=self._dask).set("{}")

    def _forget(self, job_id: str) -> None:
        """Dask: drop a finished job's progress variable from the scheduler."""
        from distributed import Variable

        with contextlib.suppress(Exception):
            Variable(progress_name(job_id), client=self._dask).delete()

    def _read_progress(self, job_id: str) -> dict[str, Any] | None:
        from distributed import Variable

        try:
            raw = Variable(progress_name(job_id), client=self._dask).get(timeout=0)
        except Exception:  # not set yet, or the scheduler is briefly unreachable
            return None
        value: dict[str, Any] = json.loads(raw)
        return value

    async def _janitor_forever(self) -> None:
        while True:
            removed = self.store.purge(time.time() - self.settings.retention_s)
            if removed:
                log.info("removed %d finished jobs past retention", removed)
            await asyncio.sleep(60.0)


def _describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def _shutdown_pool(pool: Executor) -> None:
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(Exception):
            process.kill()
