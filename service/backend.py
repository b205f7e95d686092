"""What the job manager asks of an executor backend, and the tasks it hands over.

A job is one task (a plan) or many (a benchmark's cells). The manager decides which task runs
next and when a job ends; a backend only runs tasks and reports back, through
:class:`BackendEvents`, on the event loop's thread. Two backends implement it:
:class:`service.process_pool.ProcessBackend` (worker processes of this machine) and
:class:`service.dask_pool.DaskBackend` (a Dask cluster).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, Protocol

from service.json_text import JsonText

Status = Literal["succeeded", "failed", "cancelled", "timed_out"]


@dataclass(frozen=True)
class Task:
    """One unit of work: a plan (``cell`` None, ``spec`` a plan spec) or a benchmark cell.

    ``time_limit_s`` is what is left of the job's time limit when the task is handed over; the
    worker stops itself when it has run that long.
    """

    job_id: str
    cell: int | None
    spec: dict[str, Any]
    time_limit_s: float

    @property
    def key(self) -> str:
        return self.job_id if self.cell is None else f"{self.job_id}-{self.cell}"


@dataclass(frozen=True)
class Outcome:
    """How a task ended; ``progress`` is its last progress, ``map_cache`` hit or miss.
    A plan's ``result`` is its JSON text (written in the worker), a cell's a dict."""

    status: Status
    result: dict[str, Any] | JsonText | None = None
    error: str | None = None
    progress: dict[str, Any] | None = None
    map_cache: Literal["hit", "miss"] | None = None


class BackendEvents(Protocol):
    """The manager's side: called on the event loop's thread."""

    def started(self, task: Task, worker: str, pid: int | None) -> None:
        """``task`` runs on ``worker`` from now (a name for humans; ``pid`` when local): the
        worker counts the task's time limit from when it started it."""

    def progress(self, task: Task, progress: dict[str, Any]) -> None: ...

    def finished(self, task: Task, outcome: Outcome) -> None:
        """Called once per task handed over, unless the backend was stopped first."""

    def worker_died(self, worker: str, reason: str) -> None:
        """A worker process ended that the service did not stop (it has been replaced)."""


class Backend(Protocol):
    """Runs tasks; the manager keeps at most :meth:`capacity` of them handed over at once."""

    async def start(self, events: BackendEvents) -> None: ...

    def capacity(self) -> int:
        """How many tasks can run at once now."""
        ...

    def submit(self, task: Task) -> None: ...

    def cancel(self, task: Task) -> None:
        """Ask a running task to stop at its next iteration (it finishes ``cancelled``)."""

    def abandon(self, task: Task) -> None:
        """A task past its time limit that did not stop: stop waiting for it, by force where
        the backend can (kill its worker); it then finishes ``failed`` or ``timed_out``."""

    def healthy(self) -> bool: ...

    async def stop(self) -> None:
        """Stop the workers; tasks still running are dropped without ``finished``."""
