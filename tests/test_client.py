"""A client generated from openapi/openapi.json plans a path against a live server."""

from __future__ import annotations

import importlib
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.live import LiveServer

OPENAPI = Path(__file__).resolve().parents[1] / "openapi" / "openapi.json"

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def generated_client(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    pytest.importorskip("openapi_python_client")
    root = tmp_path_factory.mktemp("client")
    command = [
        sys.executable,
        "-m",
        "openapi_python_client",
        "generate",
        "--path",
        str(OPENAPI),
        "--meta",
        "none",
        "--output-path",
        str(root / "pathplan_client"),
    ]
    subprocess.run(command, check=True, capture_output=True, timeout=300)
    sys.path.insert(0, str(root))
    try:
        yield importlib.import_module("pathplan_client")
    finally:
        sys.path.remove(str(root))


def test_generated_client_plans_a_path(generated_client, live_server: LiveServer) -> None:  # type: ignore[no-untyped-def]
    from pathplan_client.api.plans import create_plan, get_plan
    from pathplan_client.models import PlanJob, PlanRequest

    client = generated_client.Client(base_url=live_server.base_url, timeout=60.0)
    body = PlanRequest.from_dict(
        {
            "map": {"builtin": "paper_fig3"},
            "start": {"x": 5, "y": 5},
            "goal": {"x": 155, "y": 155},
            "optimizer": {"seed": 4},
        }
    )
    queued = create_plan.sync(client=client, body=body)
    assert isinstance(queued, PlanJob) and queued.status.value == "queued"
    deadline = time.monotonic() + 120
    job = queued
    while job.status.value not in ("succeeded", "failed") and time.monotonic() < deadline:
        job = get_plan.sync(job_id=queued.id, client=client, wait=10.0)
        assert isinstance(job, PlanJob)
    assert job.status.value == "succeeded"
    result = job.result
    control_points = result.control_points
    assert len(control_points) == 7 and control_points[0] == [5.0, 5.0]
    assert isinstance(result.cost.total, float) and result.cost.total > result.cost.length > 0
    assert result.feasible is True and result.seed == 4


def test_generated_client_sends_a_ros_pose_and_reads_a_nav_msgs_path(
    generated_client, live_server: LiveServer
) -> None:  # type: ignore[no-untyped-def]
    from pathplan_client.api.plans import create_plan, get_plan, get_plan_nav_path
    from pathplan_client.models import (
        NavMsgsPath,
        PlanarPose,
        PlanJob,
        PlanRequest,
        RosPoint,
        RosPose,
        RosQuaternion,
    )

    client = generated_client.Client(base_url=live_server.base_url, timeout=60.0)
    body = PlanRequest.from_dict(
        {
            "map": {"builtin": "paper_fig3"},
            "start": {"x": 0, "y": 0},
            "goal": {"x": 155, "y": 155},
            "optimizer": {"seed": 4, "iterations": 40, "swarm_size": 30},
            "ros": {"frame_id": "map"},
        }
    )
    yaw = 0.5
    body.start = RosPose(
        position=RosPoint(x=5.0, y=5.0, z=0.0),
        orientation=RosQuaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
    )
    body.goal = PlanarPose(x=155.0, y=155.0, heading=1.0)
    queued = create_plan.sync(client=client, body=body)
    assert isinstance(queued, PlanJob)
    deadline = time.monotonic() + 120
    job = queued
    while job.status.value not in ("succeeded", "failed") and time.monotonic() < deadline:
        job = get_plan.sync(job_id=queued.id, client=client, wait=10.0)
        assert isinstance(job, PlanJob)
    assert job.status.value == "succeeded"
    path = get_plan_nav_path.sync(job_id=queued.id, client=client)
    assert isinstance(path, NavMsgsPath) and path.header.frame_id == "map"
    first, last = path.poses[0].pose, path.poses[-1].pose
    assert (first.position.x, first.position.y) == (5.0, 5.0)
    assert first.orientation.z == pytest.approx(math.sin(yaw / 2), abs=1e-9)
    assert 2 * math.atan2(last.orientation.z, last.orientation.w) == pytest.approx(1.0, abs=1e-9)
