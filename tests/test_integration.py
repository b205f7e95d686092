"""Integration tests against a real uvicorn process (or PLANNER_BASE_URL, e.g. a container)."""

from __future__ import annotations

import signal
import sqlite3
import time

import httpx
import pytest

from tests.live import LONG, LiveServer, finish, long_plan, until_running

pytestmark = pytest.mark.integration

CASES = {
    "I": ({"x": 5, "y": 5}, {"x": 155, "y": 155}),
    "II": ({"x": 155, "y": 5}, {"x": 5, "y": 155}),
}


def _plan(client: httpx.Client, case: str, seed: int = 1) -> str:
    start, goal = CASES[case]
    body = {
        "map": {"builtin": "paper_fig3"},
        "start": start,
        "goal": goal,
        "optimizer": {"seed": seed},
    }
    response = client.post("/v1/plans", json=body)
    assert response.status_code == 202, response.text
    return str(response.headers["location"])


@pytest.mark.parametrize("case", ["I", "II"])
def test_plans_both_paper_cases(live_server: LiveServer, case: str) -> None:
    with live_server.client() as client:
        job = finish(client, _plan(client, case))
    assert job["status"] == "succeeded"
    result = job["result"]
    assert result["feasible"] and result["seed"] == 1
    assert result["control_points"][0] == [CASES[case][0]["x"], CASES[case][0]["y"]]
    assert len(result["path"]["t"]) == len(result["curvature"])


def test_cancel_a_running_plan(live_server: LiveServer) -> None:
    with live_server.client() as client:
        location = client.post("/v1/plans", json=LONG).headers["location"]
        until_running(client, location)
        assert client.delete(location).status_code == 202
        job = finish(client, location)
    assert job["status"] == "cancelled"


def test_operations_endpoints(live_server: LiveServer) -> None:
    with live_server.client() as client:
        assert client.get("/healthz").json() == {"status": "ok", "checks": {}}
        assert client.get("/readyz").status_code == 200
        assert "pathplan_queue_depth" in client.get("/metrics").text
        problem = client.get("/v1/plans/" + "f" * 32)
        assert problem.status_code == 404
        assert problem.headers["content-type"].startswith("application/problem+json")


def _local(live_server: LiveServer) -> None:
    if live_server.external:
        pytest.skip("needs a server this test started (PLANNER_BASE_URL is set)")


def _worker_pid(live_server: LiveServer, job_id: str) -> int:
    with sqlite3.connect(str(live_server.db)) as db:
        row = db.execute("SELECT worker_pid FROM jobs WHERE id = ?", (job_id,)).fetchone()
    assert row is not None and row[0], "the running job has no worker pid"
    return int(row[0])


def test_killed_worker_fails_its_job_only(live_server: LiveServer) -> None:
    _local(live_server)
    import os

    with live_server.client() as client:
        location = client.post("/v1/plans", json=LONG).headers["location"]
        job = until_running(client, location)
        bystander = client.post("/v1/plans", json=long_plan(2000)).headers["location"]
        until_running(client, bystander)  # both workers busy: the pool break hits both jobs
        os.kill(_worker_pid(live_server, job["id"]), signal.SIGKILL)
        failed = finish(client, location)
        assert failed["status"] == "failed"
        assert "died" in failed["error"]["reason"] and "SIGKILL" in failed["error"]["reason"]
        survivor = finish(client, bystander)
        assert survivor["status"] == "succeeded" and survivor["attempts"] == 2  # re-queued
        after = finish(client, _plan(client, "I", seed=5))
        assert after["status"] == "succeeded"
        assert client.get("/readyz").status_code == 200


def test_results_survive_a_restart_and_interrupted_jobs_rerun(live_server: LiveServer) -> None:
    _local(live_server)
    with live_server.client() as client:
        done = finish(client, _plan(client, "II", seed=3))
        interrupted = client.post("/v1/plans", json=long_plan(3000)).headers["location"]
        until_running(client, interrupted)
    live_server.stop(signal.SIGKILL)
    live_server.start()
    with live_server.client() as client:
        again = client.get(done["id"].join(["/v1/plans/", ""])).json()
        assert again["status"] == "succeeded" and again["result"] == done["result"]
        rerun = finish(client, interrupted)
        assert rerun["status"] == "succeeded" and rerun["attempts"] >= 2


def test_graceful_shutdown_persists_the_running_job(tmp_path, live_server: LiveServer) -> None:  # type: ignore[no-untyped-def]
    _local(live_server)
    server = LiveServer(tmp_path / "jobs.sqlite3", PLANNER_SHUTDOWN_GRACE_S="1")
    server.start()
    try:
        with server.client() as client:
            location = client.post("/v1/plans", json=long_plan(30_000)).headers["location"]
            until_running(client, location)
        started = time.monotonic()
        server.stop(signal.SIGTERM)
        assert time.monotonic() - started < 30  # the grace period bounds the wait
        with sqlite3.connect(str(server.db)) as db:
            status = db.execute(
                "SELECT status FROM jobs WHERE id = ?", (location.rsplit("/", 1)[1],)
            ).fetchone()[0]
        assert status == "queued"  # persisted for the next start
        server.start()
        with server.client() as client:
            job = finish(client, location)
        assert job["status"] == "succeeded" and job["attempts"] == 2
    finally:
        server.stop()
