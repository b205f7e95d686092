"""The local backend: worker processes of this machine, each owned by the service.

Each worker is a spawned process with a pipe to the service: tasks go down it one at a time,
progress and the outcome come back, and a cancellation is a message the worker reads at its
next progress report. Because the service owns every process, it knows which task a dead
worker held and its exit code (``process.exitcode``): that task fails with the reason, no other
task is touched, and a new worker takes the dead one's place. A task past its time limit is
stopped by killing its worker.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import multiprocessing
import os
import signal
import threading
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from typing import Any

from service.backend import BackendEvents, Outcome, Task
from service.catalogue import GridCache
from service.grid_codec import GridSource
from service.worker import WorkerGrids, run_task

log = logging.getLogger("service.process_pool")

STOP_WAIT_S = 5.0


class PipeChannel:
    """A task's progress up the pipe; cancellation read from it at each report."""

    def __init__(self, connection: Connection) -> None:
        self.connection = connection
        self.cancelled = False

    def progress(self, progress: dict[str, Any]) -> bool:
        try:
            self.connection.send(("progress", progress))
        except OSError:  # the service is gone (killed): nobody wants the result
            raise SystemExit(0) from None
        while self.connection.poll():
            if self.connection.recv()[0] == "cancel":
                self.cancelled = True
        return self.cancelled


def serve(connection: Connection, load: GridSource, cache_bytes: int) -> None:
    """A worker process's loop: run each task sent, until told to stop or the pipe closes.

    ``load`` is the store's grid reader (:meth:`JobStore.grid_reader`): it opens the worker's
    own connection to the store at its first cache miss."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is for the server, which stops us
    import planner_core.planning.planner  # noqa: F401  (the first task should not pay for the import)

    grids = WorkerGrids(GridCache(cache_bytes))
    connection.send(("ready",))
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError):
            return
        if message[0] == "stop":
            return
        if message[0] == "run":
            connection.send(("started",))  # the task's time limit counts from here
            outcome = run_task(message[1], PipeChannel(connection), grids, load)
            try:
                connection.send(("done", outcome))
            except (BrokenPipeError, OSError):
                return


def describe_exit(code: int | None) -> str:
    if code is None:
        return "exit status unknown"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


@dataclass(eq=False)
class _Worker:
    process: BaseProcess
    connection: Connection
    task: Task | None = None
    killed_for_timeout: bool = False
    ready: bool = False

    @property
    def pid(self) -> int:
        assert self.process.pid is not None
        return self.process.pid


class ProcessBackend:
    """``workers`` spawned worker processes, one task each at a time."""

    def __init__(self, workers: int, load_grid: GridSource, cache_bytes: int) -> None:
        self.workers = workers
        self.load_grid = load_grid
        self.cache_bytes = cache_bytes
        self._context = multiprocessing.get_context("spawn")
        self._pool: list[_Worker] = []
        self._events: BackendEvents | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stopping = False
        self._warm = False

    async def start(self, events: BackendEvents) -> None:
        self._events = events
        self._loop = asyncio.get_running_loop()
        self._pool = [self._spawn() for _ in range(self.workers)]

    def capacity(self) -> int:
        return self.workers

    def submit(self, task: Task) -> None:
        worker = next(w for w in self._pool if w.task is None)
        worker.task = task
        with contextlib.suppress(OSError):  # it just died: its exit fails the task
            worker.connection.send(("run", task))

    def cancel(self, task: Task) -> None:
        worker = self._holding(task)
        if worker is not None:
            with contextlib.suppress(OSError):
                worker.connection.send(("cancel", task.key))

    def abandon(self, task: Task) -> None:
        worker = self._holding(task)
        if worker is not None and not worker.killed_for_timeout:
            log.warning("killing worker %s of overdue task %s", worker.pid, task.key)
            worker.killed_for_timeout = True
            with contextlib.suppress(ProcessLookupError):
                os.kill(worker.pid, signal.SIGKILL)

    def healthy(self) -> bool:
        """Every worker alive, and the first ones warm (numpy and planner_core imported)."""
        return self._warm and not self._stopping and all(w.process.is_alive() for w in self._pool)

    async def stop(self) -> None:
        self._stopping = True
        for worker in self._pool:
            with contextlib.suppress(OSError):
                if worker.task is None:
                    worker.connection.send(("stop",))
                else:
                    worker.process.kill()
        for worker in self._pool:
            await asyncio.to_thread(worker.process.join, STOP_WAIT_S)
            if worker.process.is_alive():
                worker.process.kill()
                await asyncio.to_thread(worker.process.join, STOP_WAIT_S)
            worker.connection.close()
        self._pool = []

    # -- internals ------------------------------------------------------------------------

    def _holding(self, task: Task) -> _Worker | None:
        return next((w for w in self._pool if w.task is not None and w.task.key == task.key), None)

    def _spawn(self) -> _Worker:
        ours, theirs = self._context.Pipe(duplex=True)
        process = self._context.Process(
            target=serve,
            args=(theirs, self.load_grid, self.cache_bytes),
            name="pathplan-worker",
            daemon=True,
        )
        process.start()
        theirs.close()
        worker = _Worker(process, ours)
        reader = threading.Thread(
            target=self._read, args=(worker,), name=f"worker-{worker.pid}", daemon=True
        )
        reader.start()
        return worker

    def _read(self, worker: _Worker) -> None:
        """Reader thread: relay the worker's messages, then its exit, to the event loop."""
        assert self._loop is not None
        with contextlib.suppress(RuntimeError):  # the loop closed: the service has stopped
            while True:
                try:
                    message = worker.connection.recv()
                except (EOFError, OSError):
                    break
                self._loop.call_soon_threadsafe(self._message, worker, message)
            worker.process.join()
            self._loop.call_soon_threadsafe(self._exited, worker)

    def _message(self, worker: _Worker, message: tuple[Any, ...]) -> None:
        if message[0] == "ready":
            worker.ready = True
            self._warm = self._warm or all(w.ready for w in self._pool)
            return
        task, events = worker.task, self._events
        if task is None or events is None or self._stopping:
            return
        if message[0] == "started":
            events.started(task, f"pid {worker.pid}", worker.pid)
        elif message[0] == "progress":
            events.progress(task, message[1])
        elif message[0] == "done":
            worker.task = None
            worker.killed_for_timeout = False
            events.finished(task, message[1])

    def _exited(self, worker: _Worker) -> None:
        if self._stopping or worker not in self._pool:
            return
        task, events = worker.task, self._events
        reason = f"worker process {worker.pid} died ({describe_exit(worker.process.exitcode)})"
        self._pool[self._pool.index(worker)] = self._spawn()
        worker.connection.close()
        if events is None:
            return
        if not worker.killed_for_timeout:
            events.worker_died(f"pid {worker.pid}", reason)
        if task is not None:
            if worker.killed_for_timeout:
                events.finished(task, Outcome("timed_out", error="worker killed"))
            else:
                events.finished(task, Outcome("failed", error=reason))
