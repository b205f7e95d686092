"""A real uvicorn server for the integration tests, or an existing one via PLANNER_BASE_URL."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Protocol

import httpx
from pydantic import TypeAdapter


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


class LiveServer:
    """``python -m service`` on 127.0.0.1 and a random free port, restartable on its database."""

    def __init__(self, db: Path | None, base_url: str | None = None, **env: str) -> None:
        self.db = db
        self.external = base_url is not None
        self.port = free_port()
        self.base_url = base_url or f"http://127.0.0.1:{self.port}"
        self.env = {**os.environ, "PLANNER_WORKERS": "2", "PLANNER_LOG_LEVEL": "warning", **env}
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        if self.external:
            self.wait_healthy()
            return
        command = [sys.executable, "-m", "service", "--port", str(self.port), "--db", str(self.db)]
        self.process = subprocess.Popen(command, env=self.env, start_new_session=True)
        self.wait_healthy()

    def wait_healthy(self, timeout: float = 60.0) -> float:
        """Seconds until /readyz answered 200."""
        started = time.monotonic()
        while time.monotonic() - started < timeout:
            if self.process is not None and self.process.poll() is not None:
                raise RuntimeError(f"server exited with {self.process.returncode}")
            try:
                if httpx.get(self.base_url + "/readyz", timeout=2).status_code == 200:
                    return time.monotonic() - started
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        raise TimeoutError(f"{self.base_url} not ready after {timeout} s")

    def stop(self, sig: int = signal.SIGTERM) -> None:
        if self.process is None:
            return
        if sig == signal.SIGKILL:
            os.killpg(self.process.pid, signal.SIGKILL)  # the server and its pool
        else:
            self.process.send_signal(sig)
        try:
            self.process.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()
        self.process = None

    def client(self, **kwargs: object) -> httpx.Client:
        return httpx.Client(base_url=self.base_url, timeout=60, **kwargs)  # type: ignore[arg-type]


# Request bodies and job helpers shared by the API, integration, Dask and reliability tests.

CASE_I: dict[str, Any] = {
    "map": {"builtin": "paper_fig3"},
    "start": {"x": 5, "y": 5},
    "goal": {"x": 155, "y": 155},
    "optimizer": {"seed": 1},
}
LONG: dict[str, Any] = {
    **CASE_I,
    "optimizer": {"seed": 1, "iterations": 50_000, "swarm_size": 10},
    "curve": {"search_samples": 64},
    "search": {"max_attempts": 1},
}
TERMINAL = ("succeeded", "failed", "cancelled")


def long_plan(iterations: int) -> dict[str, Any]:
    """A plan of about ``iterations * 0.15`` ms, for tests that need a job to stay running."""
    return {**LONG, "optimizer": {**LONG["optimizer"], "iterations": iterations}}


class _JobClient(Protocol):
    def get(self, url: str, **kwargs: Any) -> Any: ...


def finish(client: _JobClient, location: str, timeout: float = 180) -> dict[str, Any]:
    """Long-poll a job until it ends; the final job body."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job: dict[str, Any] = client.get(location, params={"wait": 10}).json()
        if job["status"] in TERMINAL:
            return job
    raise TimeoutError(location)


def until_running(client: _JobClient, location: str, timeout: float = 60) -> dict[str, Any]:
    """Poll a job until it runs and has reported an iteration."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job: dict[str, Any] = client.get(location).json()
        if job["status"] == "running" and job["progress"]["iteration"] > 0:
            return job
        time.sleep(0.05)
    raise TimeoutError(location)


def parse_events(text: str) -> list[dict[str, str]]:
    """Server-sent events (``event``, ``id``, ``data``; comments as ``comment``) of a stream."""
    events = []
    for block in text.replace("\r\n", "\n").split("\n\n"):
        fields: dict[str, str] = {}
        for line in block.split("\n"):
            if line.startswith(":"):
                fields["comment"] = line[1:].strip()
            elif line:
                name, _, value = line.partition(":")
                fields[name] = value.removeprefix(" ")
        if fields:
            events.append(fields)
    return events


def assert_matches(model: Any, body: Any) -> None:
    """``body`` is exactly what ``model`` (a response_model) describes: no field unknown to
    it, none of another type, nothing it would change."""
    adapter = TypeAdapter(model)
    assert adapter.dump_python(adapter.validate_python(body), mode="json", exclude_unset=True) == (
        body
    ), f"the JSON does not match {model}"
