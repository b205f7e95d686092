"""Poses, the ROS path and warm starts through the API (the ASGI app, as tests/test_api.py)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from planner_core.geometry.poses import quaternion_yaw, yaw_quaternion
from service.main import create_app
from service.settings import Settings
from tests.live import CASE_I, finish, long_plan

QUICK = {"seed": 1, "iterations": 40, "swarm_size": 30}


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    folder: Path = tmp_path_factory.mktemp("poses-api")
    app = create_app(Settings(db=str(folder / "jobs.sqlite3"), workers=2))  # type: ignore[call-arg]
    with TestClient(app) as test_client:
        yield test_client


def _ros_pose(x: float, y: float, yaw: float) -> dict[str, Any]:
    qx, qy, qz, qw = yaw_quaternion(yaw).tolist()
    return {
        "position": {"x": x, "y": y, "z": 0.0},
        "orientation": {"x": qx, "y": qy, "z": qz, "w": qw},
    }


def _plan(client: TestClient, body: dict[str, Any]) -> dict[str, Any]:
    response = client.post("/v1/plans", json=body)
    assert response.status_code == 202, response.text
    job = finish(client, response.headers["location"])
    assert job["status"] == "succeeded", job
    return job


def _invalid(client: TestClient, body: dict[str, Any]) -> list[str]:
    response = client.post("/v1/plans", json=body)
    assert response.status_code == 422, response.text
    assert response.headers["content-type"].startswith("application/problem+json")
    return [p["name"] for p in response.json()["invalid_params"]]


def test_a_ros_pose_in_and_a_nav_msgs_path_out(client: TestClient) -> None:
    body = {
        **CASE_I,
        "start": _ros_pose(5, 5, 0.6),
        "goal": {"x": 155, "y": 155, "heading": 1.2},
        "optimizer": QUICK,
        "ros": {"frame_id": "map", "path_resolution": 5.0},
    }
    job = _plan(client, body)
    result = job["result"]
    assert abs(math.remainder(result["path"]["heading"][0] - 0.6, math.tau)) < 1e-9
    assert abs(math.remainder(result["path"]["heading"][-1] - 1.2, math.tau)) < 1e-9
    response = client.get(f"/v1/plans/{job['id']}/nav_msgs_path")
    assert response.status_code == 200
    path = response.json()
    assert path == result["nav_msgs_path"] and path["header"]["frame_id"] == "map"
    first, last = path["poses"][0]["pose"], path["poses"][-1]["pose"]
    assert quaternion_yaw(**first["orientation"]) == pytest.approx(0.6, abs=1e-9)
    assert quaternion_yaw(**last["orientation"]) == pytest.approx(1.2, abs=1e-9)
    assert first["position"] == {"x": 5.0, "y": 5.0, "z": 0.0}
    length = result["path"]["s"][-1]
    assert len(path["poses"]) == math.ceil(length / 5.0) + 1


def test_nav_msgs_path_of_an_unknown_or_unfinished_plan(client: TestClient) -> None:
    missing = client.get(f"/v1/plans/{'0' * 32}/nav_msgs_path")
    assert missing.status_code == 404
    queued = client.post("/v1/plans", json=long_plan(50_000))
    job_id = queued.json()["id"]
    early = client.get(f"/v1/plans/{job_id}/nav_msgs_path")
    assert early.status_code == 409 and "has no path" in early.json()["detail"]
    client.delete(f"/v1/plans/{job_id}")


def test_a_warm_start_by_plan_id_continues_that_plan(client: TestClient) -> None:
    first = _plan(client, {**CASE_I, "curve": {"method": "composite"}, "optimizer": QUICK})
    path = first["result"]["path"]
    index = next(i for i, s in enumerate(path["s"]) if s >= 40.0)
    start = {"x": path["x"][index], "y": path["y"][index], "heading": path["heading"][index]}
    body = {**CASE_I, "start": start, "optimizer": QUICK, "warm_start": {"plan_id": first["id"]}}
    second = _plan(client, body)["result"]
    assert second["continued"] and second["method"] == "composite" and second["grid_path"] == []
    assert (
        second["attempts"][0]["continued"] and "continues the previous curve" in second["message"]
    )
    explicit = {
        **body,
        "warm_start": {
            "method": first["result"]["method"],
            "control_points": first["result"]["control_points"],
            "knots": first["result"]["knots"],
        },
    }
    again = _plan(client, explicit)["result"]
    assert again["control_points"] == second["control_points"]  # the same curve, the same seed


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"warm_start": {"plan_id": "f" * 32}}, "body.warm_start.plan_id"),
        (
            {"warm_start": {"method": "composite", "control_points": [[5, 5], [155, 155]]}},
            "body.warm_start",
        ),
        (
            {
                "start": {
                    "position": {"x": 5, "y": 5},
                    "orientation": {"x": 0, "y": 0, "z": 0, "w": 0},
                }
            },
            "body.start.orientation",
        ),
        (
            {
                "start": {"x": 5, "y": 5, "heading": 0.5, "curvature": 0.1},
                "curve": {"method": "cubic_segments"},
            },
            "body.start.curvature",
        ),
        ({"goal": {"x": 155, "y": 155, "curvature": 0.1}}, "body.goal.curvature"),
        ({"ros": {"frame_id": "a map"}}, "body.ros.frame_id"),
        ({"ros": {"path_resolution": 0}}, "body.ros.path_resolution"),
    ],
)
def test_bad_poses_and_warm_starts_name_the_field(
    client: TestClient, change: dict[str, Any], field: str
) -> None:
    names = _invalid(client, {**CASE_I, **change})
    assert any(name.startswith(field) for name in names), names
