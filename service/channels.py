"""How a running job reports progress and learns of cancellation.

On the local process pool a worker writes to the SQLite job store directly. A Dask worker may
run on another machine without that file, so there it goes through the scheduler instead: a
``distributed.Variable`` carries the latest progress and a ``distributed.Event`` the
cancellation; the job manager relays the progress into the store.
"""

from __future__ import annotations

import json
from typing import Any, Protocol

from service.store import WorkerStore

LOCAL = "sqlite"
DASK = "dask"


def progress_name(job_id: str) -> str:
    return f"pathplan-progress-{job_id}"


def cancel_name(job_id: str) -> str:
    return f"pathplan-cancel-{job_id}"


class Channel(Protocol):
    def started(self, pid: int) -> None: ...

    def progress(self, progress: dict[str, Any]) -> bool:
        """Publish progress; True when the job was asked to stop."""
        ...

    def close(self) -> None: ...


class DaskChannel:
    """Progress and cancellation through the Dask scheduler (inside a Dask task)."""

    def __init__(self, job_id: str) -> None:
        from distributed import Event, Variable, get_client

        client = get_client()
        self._progress = Variable(progress_name(job_id), client=client)
        self._cancel = Event(cancel_name(job_id), client=client)

    def started(self, pid: int) -> None:
        self._progress.set(json.dumps({"pid": pid}))

    def progress(self, progress: dict[str, Any]) -> bool:
        self._progress.set(json.dumps(progress))
        return bool(self._cancel.is_set())

    def close(self) -> None:
        return None


def open_channel(kind: str, db_path: str, job_id: str) -> Channel:
    """The channel of a job running in this process."""
    if kind == DASK:
        return DaskChannel(job_id)
    return WorkerStore(db_path, job_id)
