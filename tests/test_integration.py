"""Integration tests against a real uvicorn process (or PLANNER_BASE_URL, e.g. a container)."""

from __future__ import annotations

import signal
import sqlite3
import time

import httpx
import pytest

from planner_core.optimize.suite import run_cell, suite_cells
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
        until_running(client, bystander)  # both workers busy: only the killed one's job fails
        os.kill(_worker_pid(live_server, job["id"]), signal.SIGKILL)
        failed = finish(client, location)
        assert failed["status"] == "failed"
        assert "died" in failed["error"]["reason"] and "SIGKILL" in failed["error"]["reason"]
        survivor = finish(client, bystander)
        assert survivor["status"] == "succeeded" and survivor["attempts"] == 1  # untouched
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


def test_paper_preset_cells_run_on_both_workers_at_once(live_server: LiveServer) -> None:
    """The paper's suite shape (24 cells, S = D = 20, 50 repetitions), fewer iterations."""
    body = {"preset": "paper", "iterations": 300, "seed": 4}
    together: list[list[dict[str, object]]] = []
    with live_server.client() as client:
        response = client.post("/v1/benchmarks", json=body)
        assert response.status_code == 202, response.text
        location = response.headers["location"]
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline:
            job = client.get(location).json()
            running = job["progress"].get("running_cells") or []
            if len({cell["worker"] for cell in running}) == 2:
                together.append(running)
            if job["status"] in ("succeeded", "failed", "cancelled"):
                break
            time.sleep(0.05)
    assert job["status"] == "succeeded", job
    assert together, "never saw two cells running on two workers at once"
    progress = job["progress"]
    assert progress["cells_done"] == progress["cells"] == 24 and progress["running_cells"] == []
    result = job["result"]
    assert (result["swarm_size"], result["dimension"], result["repetitions"]) == (20, 20, 50)
    assert [(c["function"], c["algorithm"]) for c in result["cells"]] == [
        (s.function, s.algorithm) for s in suite_cells(iterations=300, seed=4)
    ]
    by_cell = {(c["algorithm"], c["function"]): c for c in result["cells"]}
    for spec in suite_cells(["pso_ldiw", "mdpso"], ["sphere"], iterations=300, seed=4):
        local = run_cell(spec)  # the same cell in this process: the same numbers, bit for bit
        assert by_cell[(spec.algorithm, spec.function)]["finals"] == local.finals


def test_stored_map_survives_a_restart(live_server: LiveServer) -> None:
    _local(live_server)
    grid = {"width": 20, "height": 20, "cell_size": 1.0, "blocked": [210, 211, 230, 231]}
    body = {"start": {"x": 0.5, "y": 0.5}, "goal": {"x": 19.5, "y": 19.5}, "optimizer": {"seed": 8}}
    with live_server.client() as client:
        stored = client.post("/v1/maps", json=grid)
        assert stored.status_code in (200, 201), stored.text
        map_ref = stored.json()["map"]
        before = finish(
            client, client.post("/v1/plans", json={**body, "map": map_ref}).headers["location"]
        )
    live_server.stop(signal.SIGTERM)
    live_server.start()
    with live_server.client() as client:
        assert client.get(stored.headers["location"]).json() == stored.json()
        after = finish(
            client, client.post("/v1/plans", json={**body, "map": map_ref}).headers["location"]
        )
        assert before["status"] == after["status"] == "succeeded"
        assert after["result"]["control_points"] == before["result"]["control_points"]
        assert client.delete(stored.headers["location"]).status_code == 204
