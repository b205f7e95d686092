"""The same plan and benchmark flows on a real Dask LocalCluster (2 worker processes)."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

distributed = pytest.importorskip("distributed")

from service.main import create_app  # noqa: E402
from service.settings import Settings  # noqa: E402
from tests.live import CASE_I, LONG, finish, long_plan, until_running  # noqa: E402

pytestmark = [pytest.mark.integration, pytest.mark.slow]


@pytest.fixture(scope="module")
def cluster() -> Iterator[object]:
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as local:
        yield local


@pytest.fixture(scope="module")
def client(cluster, tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:  # type: ignore[no-untyped-def]
    settings = Settings(
        db=str(tmp_path_factory.mktemp("dask") / "jobs.sqlite3"),
        dask_scheduler=cluster.scheduler_address,
        workers=2,
    )
    with TestClient(create_app(settings)) as test_client:
        yield test_client


def test_plan_on_the_cluster_matches_the_local_result(client: TestClient) -> None:
    job = finish(client, client.post("/v1/plans", json=CASE_I).headers["location"])
    assert job["status"] == "succeeded" and job["result"]["feasible"]
    from planner_core.maps import BUILTIN_MAPS
    from planner_core.planning import PlanSettings, plan

    local = plan(BUILTIN_MAPS["paper_fig3"].grid, (5, 5), (155, 155), PlanSettings(seed=1))
    assert job["result"]["control_points"] == local.control_points.tolist()
    assert client.get("/readyz").json()["checks"]["pool"] == "ok"


def test_benchmark_cells_run_as_separate_tasks(client: TestClient) -> None:
    body = {
        "algorithms": ["pso_ldiw", "fopso"],
        "functions": ["sphere", "rosenbrock"],
        "iterations": 100,
        "repetitions": 3,
        "dimension": 5,
        "seed": 2,
    }
    job = finish(client, client.post("/v1/benchmarks", json=body).headers["location"])
    assert job["status"] == "succeeded", job
    assert job["progress"]["cells_done"] == job["progress"]["cells"] == 4
    cells = {(c["algorithm"], c["function"]): c for c in job["result"]["cells"]}
    from planner_core.optimize.suite import run_suite

    local = run_suite(
        ["pso_ldiw", "fopso"],
        ["sphere", "rosenbrock"],
        iterations=100,
        repetitions=3,
        dimension=5,
        seed=2,
    )
    for cell in local.cells:
        assert cells[(cell.algorithm, cell.function)]["finals"] == cell.finals


def test_progress_and_cancel_travel_through_the_scheduler(client: TestClient) -> None:
    location = client.post("/v1/plans", json=LONG).headers["location"]
    job = until_running(client, location)
    assert job["progress"]["iterations"] == 20_000  # auto's single curve: 40 % of 50 000
    assert client.delete(location).status_code == 202
    assert finish(client, location)["status"] == "cancelled"


def test_killed_dask_worker_job_is_rerun(client: TestClient, cluster) -> None:  # type: ignore[no-untyped-def]
    location = client.post("/v1/plans", json=long_plan(4000)).headers["location"]
    until_running(client, location)
    with distributed.Client(cluster.scheduler_address) as dask:
        busy = [address for address, tasks in dask.processing().items() if tasks]
        assert busy, "no worker is running the job"
        pids = dask.run(os.getpid, workers=busy)
        os.kill(pids[busy[0]], signal.SIGKILL)
    job = finish(client, location)
    assert job["status"] == "succeeded", job  # the scheduler re-ran it on a live worker
    after = finish(
        client,
        client.post("/v1/plans", json={**CASE_I, "optimizer": {"seed": 9}}).headers["location"],
    )
    assert after["status"] == "succeeded"


def test_time_limit_on_the_cluster(cluster, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    settings = Settings(
        db=str(tmp_path / "jobs.sqlite3"),
        dask_scheduler=cluster.scheduler_address,
        workers=2,
        job_timeout_s=1.0,
    )
    with TestClient(create_app(settings)) as client:
        job = finish(client, client.post("/v1/plans", json=LONG).headers["location"])
    assert job["status"] == "failed" and "time limit of 1 s" in job["error"]["reason"]


def test_plan_on_a_stored_map_gets_its_grid_through_the_scheduler(client: TestClient) -> None:
    blocked = [210, 211, 230, 231]
    grid = {"width": 20, "height": 20, "cell_size": 1.0, "blocked": blocked}
    stored = client.post("/v1/maps", json=grid)
    assert stored.status_code in (200, 201), stored.text
    body = {
        "map": stored.json()["map"],
        "start": {"x": 0.5, "y": 0.5},
        "goal": {"x": 19.5, "y": 19.5},
        "optimizer": {"seed": 8},
    }
    jobs = [finish(client, client.post("/v1/plans", json=body).headers["location"]) for _ in "ab"]
    assert [job["status"] for job in jobs] == ["succeeded", "succeeded"], jobs
    from planner_core.maps.grid import GridMap
    from planner_core.planning import PlanSettings, plan

    local = plan(
        GridMap.from_blocked_cells(20, 20, 1.0, blocked),
        (0.5, 0.5),
        (19.5, 19.5),
        PlanSettings(seed=8),
    )
    assert jobs[0]["result"]["control_points"] == local.control_points.tolist()
    assert jobs[1]["result"]["control_points"] == local.control_points.tolist()
