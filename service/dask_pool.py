"""The Dask backend: tasks on a Dask cluster (``PLANNER_DASK_SCHEDULER``).

Dask workers may run on other machines without the job store, so everything goes through the
scheduler: a task's progress in a ``distributed.Variable`` (relayed to the manager by polling),
its job's cancellation in a ``distributed.Event``, and a stored map's grid scattered once and
passed with every task on that map (each worker keeps its grids cached by id, as local workers
do). A killed Dask worker makes the scheduler re-run its task elsewhere (``KilledWorker`` after
repeated deaths); a task past its time limit cannot be killed from here, so it is told to stop
and no longer waited for.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

from service.backend import BackendEvents, Outcome, Task
from service.catalogue import GridCache
from service.grid_codec import EncodedGrid
from service.worker import WorkerGrids, run_task

RELAY_EVERY_S = 0.2
CAPACITY_EVERY_S = 2.0
SCATTERED_GRIDS = 8

_grids: WorkerGrids | None = None  # in a Dask worker process: its grids by map id


def progress_name(task: Task) -> str:
    return f"pathplan-progress-{task.key}"


def cancel_name(job_id: str) -> str:
    return f"pathplan-cancel-{job_id}"


class DaskChannel:
    """Progress and cancellation through the Dask scheduler (inside a Dask task)."""

    def __init__(self, task: Task) -> None:
        from distributed import Event, Variable, get_client, get_worker

        client = get_client()
        self._progress = Variable(progress_name(task), client=client)
        self._cancel = Event(cancel_name(task.job_id), client=client)
        self._worker = {"worker": get_worker().address, "pid": os.getpid()}
        self._progress.set(json.dumps({**self._worker, "progress": None}))

    def progress(self, progress: dict[str, Any]) -> bool:
        self._progress.set(json.dumps({**self._worker, "progress": progress}))
        return bool(self._cancel.is_set())


def run_on_dask(task: Task, grid: EncodedGrid | None, cache_bytes: int) -> Outcome:
    """The Dask task: run ``task`` with the grid it was given (if its map is not cached)."""
    global _grids
    if _grids is None:
        _grids = WorkerGrids(GridCache(cache_bytes))
    return run_task(task, DaskChannel(task), _grids, lambda map_id: grid)


class DaskBackend:
    """Tasks as Dask futures on the cluster at ``address``."""

    def __init__(
        self, address: str, cache_bytes: int, load_grid: Callable[[str], EncodedGrid | None]
    ) -> None:
        self.address = address
        self.cache_bytes = cache_bytes
        self.load_grid = load_grid
        self._client: Any = None
        self._events: BackendEvents | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._running: dict[str, tuple[Task, Any]] = {}
        self._started: set[str] = set()
        self._seen: dict[str, str] = {}
        self._scattered: OrderedDict[str, Any] = OrderedDict()
        self._capacity = 0
        self._relay: asyncio.Task[None] | None = None

    async def start(self, events: BackendEvents) -> None:
        from distributed import Client

        self._events = events
        self._loop = asyncio.get_running_loop()
        self._client = await asyncio.to_thread(
            Client, self.address, set_as_default=False, timeout=30
        )
        self._capacity = await asyncio.to_thread(self._count_threads)
        self._relay = asyncio.create_task(self._relay_forever(), name="dask-relay")

    def capacity(self) -> int:
        return self._capacity

    def submit(self, task: Task) -> None:
        from distributed import Variable

        Variable(progress_name(task), client=self._client).set("{}")
        future = self._client.submit(
            run_on_dask, task, self._grid_for(task), self.cache_bytes, pure=False
        )
        self._running[task.key] = (task, future)
        assert self._loop is not None
        loop = self._loop
        future.add_done_callback(lambda f: loop.call_soon_threadsafe(self._done, task, f))

    def cancel(self, task: Task) -> None:
        from distributed import Event

        Event(cancel_name(task.job_id), client=self._client).set()

    def abandon(self, task: Task) -> None:
        entry = self._running.pop(task.key, None)
        if entry is None:
            return
        self.cancel(task)
        self._forget(task)
        assert self._loop is not None and self._events is not None
        self._loop.call_soon(self._events.finished, task, Outcome("timed_out"))

    def healthy(self) -> bool:
        return self._client is not None and self._client.status == "running"

    async def stop(self) -> None:
        if self._relay is not None:
            self._relay.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._relay
        self._running.clear()
        if self._client is not None:
            await asyncio.to_thread(self._client.close)
            self._client = None

    # -- internals ------------------------------------------------------------------------

    def _grid_for(self, task: Task) -> Any:
        """The scattered grid of a plan on a stored map (None otherwise, or if it is gone)."""
        map_id = task.spec.get("map", {}).get("id") if task.cell is None else None
        if map_id is None:
            return None
        if map_id not in self._scattered:
            grid = self.load_grid(map_id)
            if grid is None:
                return None
            self._scattered[map_id] = self._client.scatter(grid, hash=False)
            while len(self._scattered) > SCATTERED_GRIDS:
                self._scattered.popitem(last=False)
        self._scattered.move_to_end(map_id)
        return self._scattered[map_id]

    def _done(self, task: Task, future: Any) -> None:
        if self._running.pop(task.key, None) is None or self._events is None:
            return
        try:
            outcome: Outcome = future.result()
        except Exception as exc:  # KilledWorker, a lost scheduler, an error in the task
            outcome = Outcome("failed", error=f"{type(exc).__name__}: {exc}")
        self._forget(task)
        self._events.finished(task, outcome)

    def _forget(self, task: Task) -> None:
        from distributed import Variable

        self._started.discard(task.key)
        self._seen.pop(task.key, None)
        with contextlib.suppress(Exception):
            Variable(progress_name(task), client=self._client).delete()

    def _count_threads(self) -> int:
        return int(sum(self._client.nthreads().values()))

    def _read_progress(self, tasks: list[Task]) -> list[tuple[Task, str]]:
        from distributed import Variable

        found = []
        for task in tasks:
            with contextlib.suppress(Exception):  # not set yet, or the scheduler is away
                found.append((task, Variable(progress_name(task), client=self._client).get(0)))
        return found

    async def _relay_forever(self) -> None:
        """Relay progress (and each task's worker, once) to the manager; track capacity."""
        since_count = 0.0
        while True:
            await asyncio.sleep(RELAY_EVERY_S)
            since_count += RELAY_EVERY_S
            if since_count >= CAPACITY_EVERY_S:
                since_count = 0.0
                with contextlib.suppress(Exception):
                    self._capacity = await asyncio.to_thread(self._count_threads)
            tasks = [task for task, _ in self._running.values()]
            for task, raw in await asyncio.to_thread(self._read_progress, tasks):
                if task.key not in self._running or self._seen.get(task.key) == raw:
                    continue
                self._seen[task.key] = raw
                report = json.loads(raw)
                assert self._events is not None
                if "worker" in report and task.key not in self._started:
                    self._started.add(task.key)
                    self._events.started(task, report["worker"], None)
                if report.get("progress"):
                    self._events.progress(task, report["progress"])
