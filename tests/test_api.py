"""The API through the ASGI app (httpx via TestClient): every route, status and error body."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from service.main import ROUTERS, create_app
from service.settings import Settings
from tests.live import CASE_I, assert_matches, finish, long_plan, parse_events

SLOW = long_plan(50_000)


def _settings(tmp: Path, **overrides: object) -> Settings:
    values: dict[str, object] = {"db": str(tmp / "jobs.sqlite3"), "workers": 2, **overrides}
    return Settings(**values)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    app = create_app(_settings(tmp_path_factory.mktemp("api")))
    with TestClient(app) as test_client:
        yield test_client


def _problem(response, status: int) -> dict:  # type: ignore[no-untyped-def]
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith("application/problem+json")
    body = response.json()
    assert body["status"] == status and body["title"] and body["detail"] and body["type"]
    return body


@pytest.mark.parametrize(
    ("start", "goal"), [((5, 5), (155, 155)), ((155, 5), (5, 155))], ids=["case-I", "case-II"]
)
def test_plan_paper_cases(client: TestClient, start: tuple, goal: tuple) -> None:  # type: ignore[type-arg]
    body = {**CASE_I, "start": {"x": start[0], "y": start[1]}, "goal": {"x": goal[0], "y": goal[1]}}
    response = client.post("/v1/plans", json=body)
    assert response.status_code == 202
    location = response.headers["location"]
    assert location == f"/v1/plans/{response.json()['id']}"
    job = finish(client, location)
    assert job["status"] == "succeeded", job
    result = job["result"]
    assert result["feasible"] and result["status"] == "succeeded" and result["seed"] == 1
    assert result["control_points"][0] == list(start) and result["control_points"][-1] == list(goal)
    # auto: the paper's curve (7 control points, degree_step more at each restart), or the
    # composite one where that single curve wiggles
    if result["method"] == "bezier":
        counts = [attempt["control_point_count"] for attempt in result["attempts"]]
        assert counts[0] == 7 and len(result["control_points"]) in counts
        assert result["segments"] is None
    else:
        assert result["method"] == "composite" and len(result["segments"]) >= 1
        assert result["smoothness"]["sign_changes"] <= 2  # as often as its route turns
    path = result["path"]
    assert len(path["t"]) == len(path["x"]) == len(result["curvature"]) == 1001
    assert len(result["curvature_derivative"]) == 1001
    cost = result["cost"]
    for key in ("total", "length", "max_curvature", "max_curvature_derivative", "penalty"):
        assert key in cost
    # the single curve's wider swarm runs 40 % of the iterations (its peaks lowered after it)
    last = 40 if result["attempts"][-1]["method"] == "bezier" else 100
    assert job["progress"]["iteration"] == job["progress"]["iterations"] == last
    assert job["started_at"] <= job["finished_at"]


def test_same_request_same_seed_same_answer(client: TestClient) -> None:
    body = {**CASE_I, "optimizer": {"seed": 7, "iterations": 30}}
    first = finish(client, client.post("/v1/plans", json=body).headers["location"])
    second = finish(client, client.post("/v1/plans", json=body).headers["location"])
    assert first["id"] != second["id"]
    assert first["result"]["control_points"] == second["result"]["control_points"]
    assert first["result"]["cost"] == second["result"]["cost"]


def test_validate_only_queues_nothing(client: TestClient) -> None:
    before = client.get("/v1/plans").json()["total"]
    response = client.post("/v1/plans", params={"validate_only": "true"}, json=CASE_I)
    assert response.status_code == 200
    body = response.json()
    assert body["cells"] == 256 and body["evaluations"] == 50 * 101
    assert body["dimensions"] is None  # auto: the route picks the curve
    assert body["request"]["curve"]["control_points"] == 7
    assert client.get("/v1/plans").json()["total"] == before


@pytest.mark.parametrize(
    ("curve", "start", "dimensions"),
    [
        ({"method": "bezier"}, {}, 10),
        ({"method": "bezier"}, {"heading": 0.5}, 9),
        ({"method": "bezier"}, {"heading": 0.5, "curvature": 0.01}, 8),
        ({"method": "cubic_segments", "waypoints": 4}, {"heading": 0.5}, 7),
        ({"method": "composite"}, {}, None),
    ],
)
def test_validate_only_counts_the_free_parameters(
    client: TestClient, curve: dict[str, Any], start: dict[str, float], dimensions: int | None
) -> None:
    body = {**CASE_I, "curve": curve, "start": {**CASE_I["start"], **start}}
    response = client.post("/v1/plans", params={"validate_only": "true"}, json=body)
    assert response.status_code == 200, response.text
    assert response.json()["dimensions"] == dimensions


@pytest.mark.parametrize(
    ("body", "field", "text"),
    [
        ({**CASE_I, "start": {"x": 75, "y": 5}}, "body.start", "blocked cell 7"),
        ({**CASE_I, "goal": {"x": 155, "y": 170}}, "body.goal", "outside the map"),
        ({**CASE_I, "goal": {"x": 5, "y": 5}}, "body.goal", "same point"),
        ({**CASE_I, "colour": "red"}, "body.colour", "Extra inputs"),
        ({**CASE_I, "optimizer": {"algorithm": "nope"}}, "body.optimizer.algorithm", ""),
        (
            {**CASE_I, "optimizer": {"options": {"inertia": 1}}},
            "body.optimizer.options",
            "unknown option",
        ),
        ({**CASE_I, "curve": {"control_points": 40}}, "body.curve.control_points", "limit"),
        ({"start": {"x": 1, "y": 1}, "goal": {"x": 2, "y": 2}}, "body.map", "Field required"),
        (
            {**CASE_I, "map": {"occupancy": [[0, 1], [0]], "cell_size": 1}},
            "body.map",
            "different lengths",
        ),
        (
            {**CASE_I, "map": {"width": 4, "height": 4, "blocked": [99]}},
            "body.map.blocked",
            "outside",
        ),
        (
            {**CASE_I, "map": {"width": 4, "height": 4, "cell_size": -1}},
            "body.map.cells.cell_size",
            "",
        ),
    ],
)
def test_invalid_plans_name_the_field(
    client: TestClient, body: dict, field: str, text: str
) -> None:  # type: ignore[type-arg]
    problem = _problem(client.post("/v1/plans", json=body), 422)
    names = [p["name"] for p in problem["invalid_params"]]
    assert any(name.startswith(field) for name in names), names
    assert text in json.dumps(problem)


def test_nan_is_rejected(client: TestClient) -> None:
    raw = json.dumps(CASE_I).replace('"x": 5,', '"x": NaN,', 1)
    problem = _problem(
        client.post("/v1/plans", content=raw, headers={"content-type": "application/json"}), 422
    )
    assert any(p["name"].startswith("body.start.x") for p in problem["invalid_params"])


def test_invalid_json_wrong_type_and_size_limits(client: TestClient) -> None:
    _problem(
        client.post(
            "/v1/plans", content=b"{not json", headers={"content-type": "application/json"}
        ),
        400,
    )
    _problem(client.post("/v1/plans", content=b"x=1", headers={"content-type": "text/plain"}), 415)
    huge = {**CASE_I, "map": {"width": 5000, "height": 5000, "cell_size": 1}}
    problem = _problem(client.post("/v1/plans", json=huge), 413)
    assert problem["limit"].startswith("max_cells")
    heavy = {**CASE_I, "optimizer": {"swarm_size": 10000, "iterations": 1000000}}
    assert _problem(client.post("/v1/plans", json=heavy), 413)["limit"].startswith("max_plan_work")
    oversized = b'{"pad": "' + b"x" * (17 * 1024 * 1024) + b'"}'
    _problem(
        client.post("/v1/plans", content=oversized, headers={"content-type": "application/json"}),
        413,
    )


def test_unknown_and_malformed_job_ids(client: TestClient) -> None:
    _problem(client.get("/v1/plans/" + "0" * 32), 404)
    _problem(client.delete("/v1/plans/" + "0" * 32), 404)
    _problem(client.get("/v1/plans/not-an-id"), 422)
    _problem(client.get("/v1/benchmarks/" + "0" * 32), 404)
    _problem(client.get("/v1/nowhere"), 404)


def test_idempotency_key(client: TestClient) -> None:
    body = {**CASE_I, "optimizer": {"seed": 3, "iterations": 10}}
    headers = {"Idempotency-Key": "retry-123"}
    first = client.post("/v1/plans", json=body, headers=headers)
    again = client.post("/v1/plans", json=body, headers=headers)
    assert first.status_code == again.status_code == 202
    assert first.json()["id"] == again.json()["id"]
    other = {**body, "optimizer": {"seed": 4, "iterations": 10}}
    problem = _problem(client.post("/v1/plans", json=other, headers=headers), 422)
    assert "Idempotency-Key" in problem["detail"]


def test_cancel_running_job_then_conflict(client: TestClient) -> None:
    location = client.post("/v1/plans", json=SLOW).headers["location"]
    deadline = time.monotonic() + 30
    while client.get(location).json()["status"] != "running" and time.monotonic() < deadline:
        time.sleep(0.05)
    assert client.delete(location).status_code == 202
    job = finish(client, location)
    assert job["status"] == "cancelled" and job["error"]["reason"] == "cancelled on request"
    _problem(client.delete(location), 409)


def test_list_is_newest_first_and_paginated(client: TestClient) -> None:
    ids = [
        client.post("/v1/plans", json={**CASE_I, "optimizer": {"seed": s, "iterations": 5}}).json()[
            "id"
        ]
        for s in range(3)
    ]
    page = client.get("/v1/plans", params={"limit": 2}).json()
    assert [item["id"] for item in page["items"]] == ids[::-1][:2]
    assert page["next"] is not None and page["total"] >= 3
    following = client.get(page["next"]).json()
    assert following["items"][0]["id"] == ids[0]
    assert all("result" not in item for item in page["items"])
    _problem(client.get("/v1/plans", params={"limit": 0}), 422)


def test_server_sent_events_until_the_end(client: TestClient) -> None:
    location = client.post("/v1/plans", json={**CASE_I, "optimizer": {"seed": 2}}).headers[
        "location"
    ]
    with client.stream("GET", location + "/events") as stream:
        assert stream.headers["content-type"].startswith("text/event-stream")
        text = "".join(stream.iter_text())
    events = parse_events(text)
    assert events[-1]["event"] == "end"
    assert all(e["event"] == "progress" for e in events[:-1])
    final = json.loads(events[-1]["data"])
    assert final["status"] == "succeeded"
    ids = [int(e["id"]) for e in events]
    assert ids == sorted(set(ids))  # every event has its own id, increasing
    # Resuming after the end event: nothing more to send, and the client is told to stop.
    resumed = client.get(location + "/events", headers={"Last-Event-ID": events[-1]["id"]})
    assert resumed.status_code == 204


def test_events_resume_after_last_event_id_and_ping(
    client: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("service.routes.jobs.EVENT_PING_S", 0.3)
    location = client.post("/v1/plans", json=long_plan(20_000)).headers["location"]
    with client.stream("GET", location + "/events") as stream:
        first = parse_events(next(stream.iter_text()))[0]
    assert first["event"] == "progress" and first["id"]
    pinged = False
    with client.stream("GET", location + "/events", headers={"Last-Event-ID": first["id"]}) as s:
        lines = s.iter_lines()
        while not pinged:
            line = next(lines)
            pinged = line.startswith(":")  # sse-starlette's keep-alive comment
            if line.startswith("id:"):
                assert line != f"id: {first['id']}"  # the event the client had is not resent
    assert pinged
    client.delete(location)
    assert finish(client, location)["status"] == "cancelled"


def test_benchmark_job(client: TestClient) -> None:
    body = {
        "algorithms": ["pso_ldiw", "improved_pso"],
        "functions": ["sphere"],
        "iterations": 50,
        "repetitions": 3,
        "dimension": 4,
        "seed": 1,
    }
    response = client.post("/v1/benchmarks", json=body)
    assert response.status_code == 202
    job = finish(client, response.headers["location"])
    assert job["status"] == "succeeded", job
    cells = job["result"]["cells"]
    assert {(c["algorithm"], c["function"]) for c in cells} == {
        ("pso_ldiw", "sphere"),
        ("improved_pso", "sphere"),
    }
    assert all(len(c["finals"]) == 3 and 0 <= c["success_rate"] <= 1 for c in cells)
    check = client.post(
        "/v1/benchmarks", params={"validate_only": "true"}, json={"preset": "paper"}
    )
    assert check.status_code == 200 and check.json()["cells"] == 24
    _problem(client.post("/v1/benchmarks", json={"algorithms": ["nope"]}), 422)
    _problem(client.post("/v1/benchmarks", json={"options": {"fopso": {"bad": 1}}}), 422)
    _problem(client.post("/v1/benchmarks", json={"preset": "paper", "repetitions": 1000}), 413)


def test_catalogue_and_operations(client: TestClient) -> None:
    maps = client.get("/v1/maps").json()
    assert maps[0]["name"] == "paper_fig3" and maps[0]["blocked_cells"] == 64
    assert maps[0]["cases"]["I"] == {"start": {"x": 5, "y": 5}, "goal": {"x": 155, "y": 155}}
    algorithms = {a["name"]: a for a in client.get("/v1/algorithms").json()}
    assert set(algorithms) == {"improved_pso", "fopso", "pso_ldiw", "pso_tvac", "sdpso", "mdpso"}
    assert algorithms["fopso"]["defaults"]["alpha"] == 0.74 and algorithms["sdpso"]["reconstructed"]
    assert client.get("/healthz").json()["status"] == "ok"
    ready = client.get("/readyz")
    assert ready.status_code == 200 and ready.json()["checks"] == {"database": "ok", "pool": "ok"}
    metrics = client.get("/metrics").text
    for name in (
        "pathplan_http_requests_total",
        "pathplan_queue_depth",
        "pathplan_jobs{",
        "pathplan_plan_duration_seconds_bucket",
    ):
        assert name in metrics


def test_api_key(tmp_path: Path) -> None:
    app = create_app(_settings(tmp_path, api_key="s3cret", workers=1))
    with TestClient(app) as client:
        problem = _problem(client.get("/v1/maps"), 401)
        assert "Bearer" in problem["detail"]
        _problem(client.get("/v1/maps", headers={"Authorization": "Bearer wrong"}), 401)
        assert client.get("/v1/maps", headers={"Authorization": "Bearer s3cret"}).status_code == 200
        assert client.get("/healthz").status_code == 200


def test_full_queue_answers_503_with_retry_after(tmp_path: Path) -> None:
    app = create_app(_settings(tmp_path, workers=1, max_queued=1))
    with TestClient(app) as client:
        running = client.post("/v1/plans", json=SLOW).headers["location"]
        deadline = time.monotonic() + 30
        while client.get(running).json()["status"] != "running" and time.monotonic() < deadline:
            time.sleep(0.05)
        assert client.post("/v1/plans", json=SLOW).status_code == 202  # fills the queue
        problem = _problem(client.post("/v1/plans", json=SLOW), 503)
        assert int(client.post("/v1/plans", json=SLOW).headers["retry-after"]) >= 1
        assert "queue" in problem["detail"]
        client.delete(running)


def test_every_route_answers_its_response_model(client: TestClient) -> None:
    """Every route's JSON is exactly its documented model (routes return JSON themselves)."""
    plan = client.post("/v1/plans", json={**CASE_I, "optimizer": {"seed": 5, "iterations": 10}})
    bench_body = {"algorithms": ["fopso"], "functions": ["sphere"], "iterations": 20}
    bench = client.post("/v1/benchmarks", json=bench_body)
    stored = client.post("/v1/maps", json={"width": 4, "height": 4, "blocked": [5]})
    plan_done = finish(client, plan.headers["location"])
    bench_done = finish(client, bench.headers["location"])
    assert plan_done["status"] == bench_done["status"] == "succeeded"
    samples = [
        ("POST", "/v1/plans", plan),
        ("POST", "/v1/plans", client.post("/v1/plans?validate_only=true", json=CASE_I)),
        ("GET", "/v1/plans/{job_id}", client.get(plan.headers["location"])),
        (
            "GET",
            "/v1/plans/{job_id}/nav_msgs_path",
            client.get(plan.headers["location"] + "/nav_msgs_path"),
        ),
        ("GET", "/v1/plans", client.get("/v1/plans")),
        (
            "DELETE",
            "/v1/plans/{job_id}",
            client.delete(client.post("/v1/plans", json=SLOW).headers["location"]),
        ),
        ("POST", "/v1/benchmarks", bench),
        ("POST", "/v1/benchmarks", client.post("/v1/benchmarks?validate_only=true", json={})),
        ("GET", "/v1/benchmarks/{job_id}", client.get(bench.headers["location"])),
        ("GET", "/v1/benchmarks", client.get("/v1/benchmarks")),
        (
            "DELETE",
            "/v1/benchmarks/{job_id}",
            client.delete(
                client.post("/v1/benchmarks", json={"preset": "paper"}).headers["location"]
            ),
        ),
        ("POST", "/v1/maps", stored),
        ("GET", "/v1/maps/{map_id}", client.get(stored.headers["location"])),
        ("GET", "/v1/maps/builtin/{name}", client.get("/v1/maps/builtin/tb3_sandbox")),
        ("GET", "/v1/maps", client.get("/v1/maps")),
        ("GET", "/v1/algorithms", client.get("/v1/algorithms")),
        ("GET", "/healthz", client.get("/healthz")),
        ("GET", "/readyz", client.get("/readyz")),
    ]
    routes = {
        (method, route.path): route
        for router in ROUTERS
        for route in router.routes
        if getattr(route, "response_model", None) is not None
        for method in route.methods  # type: ignore[attr-defined]
    }
    for method, path, response in samples:
        route = routes[(method, path)]
        model = route.responses.get(response.status_code, {}).get("model", route.response_model)
        assert_matches(model, response.json())
    assert {(m, p) for m, p, _ in samples} == set(routes)  # no route left unchecked
    assert plan_done["result"] is not None and bench_done["result"]["cells"]
    assert_matches(routes[("GET", "/v1/plans/{job_id}")].response_model, plan_done)
    assert_matches(routes[("GET", "/v1/benchmarks/{job_id}")].response_model, bench_done)


def test_benchmark_too_long_for_its_time_limit_is_refused_up_front(tmp_path: Path) -> None:
    app = create_app(_settings(tmp_path, benchmark_timeout_s=60, benchmark_rate=1e7))
    with TestClient(app) as limited:
        problem = _problem(limited.post("/v1/benchmarks", json={"preset": "paper"}), 413)
        assert problem["limit"] == "benchmark_timeout_s=60"
        assert (
            "estimated at 480 s" in problem["detail"] and "12 cells per worker" in problem["detail"]
        )
        assert limited.get("/v1/benchmarks").json()["total"] == 0  # nothing was queued
        small = limited.post(
            "/v1/benchmarks", params={"validate_only": "true"}, json={"preset": "quick"}
        )
        assert small.status_code == 200 and small.json()["time_limit_s"] == 60  # capped


def test_paper_preset_fits_a_default_service(client: TestClient) -> None:
    check = client.post(
        "/v1/benchmarks", params={"validate_only": "true"}, json={"preset": "paper"}
    )
    assert check.status_code == 200, check.text
    sizes = check.json()
    assert sizes["cells"] == 24 and sizes["work"] == 20 * 20 * 20000 * 50 * 24
    assert sizes["estimated_s"] == 12 * 20 * 20 * 20000 * 50 / 1e7  # 12 cells per worker
    assert sizes["time_limit_s"] == 4 * sizes["estimated_s"] <= Settings().benchmark_timeout_s


def test_time_limits_on_the_local_pool(tmp_path: Path) -> None:
    app = create_app(_settings(tmp_path, job_timeout_s=1, benchmark_timeout_s=2))
    with TestClient(app) as limited:
        job = finish(limited, limited.post("/v1/plans", json=SLOW).headers["location"])
        assert job["status"] == "failed"
        assert job["error"]["reason"] == "job time limit of 1 s exceeded"
        body = {
            "algorithms": ["pso_ldiw", "fopso", "pso_tvac"],
            "functions": ["sphere"],
            "iterations": 200_000,
            "repetitions": 1,
            "dimension": 2,
        }
        check = limited.post("/v1/benchmarks", params={"validate_only": "true"}, json=body)
        assert check.json()["time_limit_s"] == 2  # estimated 1.6 s, the limit caps 4 x that
        bench = finish(limited, limited.post("/v1/benchmarks", json=body).headers["location"])
        assert bench["status"] == "failed", bench
        assert bench["error"]["reason"] == "job time limit of 2 s exceeded"
        assert bench["progress"]["cells_done"] < 3 and bench["progress"]["running_cells"] == []
        quick = {**CASE_I, "optimizer": {"seed": 1, "iterations": 5}}
        after = finish(limited, limited.post("/v1/plans", json=quick).headers["location"])
        assert after["status"] == "succeeded"  # the workers were freed
