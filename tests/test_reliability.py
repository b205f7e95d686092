"""Reliability on 127.0.0.1: load, faults and bad input, each bounded in time.

Figures from longer runs of the same scenarios are in RELIABILITY.md (bench/load.py).
"""

from __future__ import annotations

import json
import signal
import time
from collections import Counter
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest

from tests.live import LiveServer

pytestmark = [pytest.mark.integration, pytest.mark.slow]

SMALL = {
    "map": {"builtin": "paper_fig3"},
    "start": {"x": 5, "y": 5},
    "goal": {"x": 155, "y": 155},
    "optimizer": {"swarm_size": 20, "iterations": 20},
    "search": {"max_attempts": 1},
}
TERMINAL = {"succeeded", "failed", "cancelled"}


@pytest.fixture()
def server(tmp_path) -> Iterator[LiveServer]:  # type: ignore[no-untyped-def]
    live = LiveServer(tmp_path / "jobs.sqlite3", PLANNER_MAX_QUEUED="24")
    live.start()
    yield live
    live.stop()


def _drain(client: httpx.Client, ids: list[str], timeout: float = 300) -> dict[str, str]:
    """Final status of every job (raises if one does not end in time)."""
    final: dict[str, str] = {}
    deadline = time.monotonic() + timeout
    for job_id in ids:
        while True:
            status = client.get(f"/v1/plans/{job_id}", params={"wait": 10}).json()["status"]
            if status in TERMINAL:
                final[job_id] = status
                break
            assert time.monotonic() < deadline, f"job {job_id} still {status}"
    return final


def test_load_200_requests_16_clients(server: LiveServer) -> None:
    codes: Counter[int] = Counter()
    accepted: list[str] = []
    retry_after: list[str] = []

    def client_loop(index: int) -> None:
        with server.client() as client:
            for n in range(13):
                body = {**SMALL, "optimizer": {**SMALL["optimizer"], "seed": index * 100 + n}}
                response = client.post("/v1/plans", json=body)
                codes[response.status_code] += 1
                if response.status_code == 202:
                    accepted.append(response.json()["id"])
                elif response.status_code == 503:
                    retry_after.append(response.headers["retry-after"])
                    time.sleep(min(float(response.headers["retry-after"]), 1.0))

    with ThreadPoolExecutor(16) as pool:
        list(pool.map(client_loop, range(16)))
    assert sum(codes.values()) == 16 * 13 >= 200
    assert set(codes) <= {202, 503}, codes  # never a 5xx other than the documented 503
    assert all(int(value) >= 1 for value in retry_after)
    assert len(accepted) == len(set(accepted)) == codes[202]  # no job duplicated
    with server.client() as client:
        final = _drain(client, accepted)
        assert Counter(final.values()) == Counter({"succeeded": len(accepted)})  # none lost
        assert client.get("/v1/plans", params={"limit": 1}).json()["total"] == len(accepted)
        assert client.get("/readyz").status_code == 200


def test_server_killed_mid_run_loses_no_job(server: LiveServer) -> None:
    with server.client() as client:
        bodies = [
            {**SMALL, "optimizer": {"swarm_size": 20, "iterations": 400, "seed": s}}
            for s in range(20)
        ]
        ids = [client.post("/v1/plans", json=b).json()["id"] for b in bodies]
        deadline = time.monotonic() + 60
        while client.get(f"/v1/plans/{ids[0]}").json()["status"] == "queued":
            assert time.monotonic() < deadline
            time.sleep(0.05)
    server.stop(signal.SIGKILL)  # the server and its pool, mid-run
    server.start()
    with server.client() as client:
        final = _drain(client, ids)
        assert set(final) == set(ids) and set(final.values()) == {"succeeded"}
        results = [client.get(f"/v1/plans/{i}").json()["result"] for i in ids]
        assert all(r["seed"] == s for s, r in enumerate(results))


_BAD = [
    ("wrong type for x", {**SMALL, "start": {"x": "five", "y": 5}}, 422, "body.start.x"),
    ("bool as number", {**SMALL, "start": {"x": True, "y": 5}}, 422, "body.start.x"),
    ("missing y", {**SMALL, "start": {"x": 5}}, 422, "body.start.y"),
    ("missing map", {k: v for k, v in SMALL.items() if k != "map"}, 422, "body.map"),
    ("unknown top-level field", {**SMALL, "speed": 3}, 422, "body.speed"),
    ("unknown nested field", {**SMALL, "curve": {"degree": 6}}, 422, "body.curve.degree"),
    ("unknown builtin map", {**SMALL, "map": {"builtin": "mars"}}, 422, "body.map"),
    (
        "negative cell size",
        {**SMALL, "map": {"width": 4, "height": 4, "cell_size": -1}},
        422,
        "body.map",
    ),
    ("zero width", {**SMALL, "map": {"width": 0, "height": 4}}, 422, "body.map"),
    ("huge map", {**SMALL, "map": {"width": 100000, "height": 100000}}, 413, None),
    (
        "ragged occupancy",
        {**SMALL, "map": {"occupancy": [[0, 0], [0]], "cell_size": 1}},
        422,
        "body.map",
    ),
    (
        "occupancy value 2",
        {**SMALL, "map": {"occupancy": [[0, 2]], "cell_size": 1}},
        422,
        "body.map",
    ),
    ("empty occupancy", {**SMALL, "map": {"occupancy": [], "cell_size": 1}}, 422, "body.map"),
    (
        "blocked cell out of range",
        {**SMALL, "map": {"width": 2, "height": 2, "blocked": [4]}},
        422,
        "body.map.blocked",
    ),
    (
        "ros data length",
        {**SMALL, "map": {"info": {"resolution": 1, "width": 2, "height": 2}, "data": [0]}},
        422,
        "body.map",
    ),
    (
        "ros data value",
        {**SMALL, "map": {"info": {"resolution": 1, "width": 1, "height": 1}, "data": [200]}},
        422,
        "body.map",
    ),
    ("start in obstacle", {**SMALL, "start": {"x": 75, "y": 5}}, 422, "body.start"),
    ("goal in obstacle", {**SMALL, "goal": {"x": 45, "y": 25}}, 422, "body.goal"),
    ("start outside", {**SMALL, "start": {"x": -5, "y": 5}}, 422, "body.start"),
    ("goal outside", {**SMALL, "goal": {"x": 5, "y": 1e9}}, 422, "body.goal"),
    ("start equals goal", {**SMALL, "goal": {"x": 5, "y": 5}}, 422, "body.goal"),
    (
        "too many control points",
        {**SMALL, "curve": {"control_points": 100}},
        422,
        "body.curve.control_points",
    ),
    (
        "two control points",
        {**SMALL, "curve": {"control_points": 2}},
        422,
        "body.curve.control_points",
    ),
    (
        "negative iterations",
        {**SMALL, "optimizer": {"iterations": -1}},
        422,
        "body.optimizer.iterations",
    ),
    ("swarm of one", {**SMALL, "optimizer": {"swarm_size": 1}}, 422, "body.optimizer.swarm_size"),
    (
        "too much work",
        {**SMALL, "optimizer": {"swarm_size": 10000, "iterations": 100000}},
        413,
        None,
    ),
    (
        "unknown algorithm",
        {**SMALL, "optimizer": {"algorithm": "gradient"}},
        422,
        "body.optimizer.algorithm",
    ),
    (
        "unknown algorithm option",
        {**SMALL, "optimizer": {"options": {"warp": 9}}},
        422,
        "body.optimizer.options",
    ),
    ("negative weight", {**SMALL, "weights": {"length": -1}}, 422, "body.weights.length"),
    (
        "clearance of a whole cell",
        {**SMALL, "search": {"clearance": 10}},
        422,
        "body.search.clearance",
    ),
    ("negative seed", {**SMALL, "optimizer": {"seed": -3}}, 422, "body.optimizer.seed"),
    ("benchmark unknown function", "benchmarks", 422, "body.functions"),
]


@pytest.mark.parametrize(("name", "body", "status", "field"), _BAD, ids=[b[0] for b in _BAD])
def test_bad_input_is_a_named_4xx(
    live_server: LiveServer, name: str, body, status: int, field: str | None
) -> None:  # type: ignore[no-untyped-def]
    with live_server.client() as client:
        if body == "benchmarks":
            response = client.post("/v1/benchmarks", json={"functions": ["ackley"]})
        else:
            response = client.post("/v1/plans", json=body)
        assert response.status_code == status, (name, response.text)
        assert response.headers["content-type"].startswith("application/problem+json")
        problem = response.json()
        assert problem["status"] == status and problem["detail"]
        if field is not None:
            names = [p["name"] for p in problem["invalid_params"]]
            assert any(n.startswith(field) for n in names), (name, names)


@pytest.mark.parametrize(
    ("name", "send", "status"),
    [
        (
            "invalid JSON",
            lambda c: c.post(
                "/v1/plans", content=b'{"map": ', headers={"content-type": "application/json"}
            ),
            400,
        ),
        (
            "NaN literal",
            lambda c: c.post(
                "/v1/plans",
                content=json.dumps(SMALL).replace("5,", "NaN,", 1),
                headers={"content-type": "application/json"},
            ),
            422,
        ),
        (
            "Infinity literal",
            lambda c: c.post(
                "/v1/plans",
                content=json.dumps(SMALL).replace("155,", "Infinity,", 1),
                headers={"content-type": "application/json"},
            ),
            422,
        ),
        (
            "wrong content type",
            lambda c: c.post(
                "/v1/plans", content=json.dumps(SMALL), headers={"content-type": "text/csv"}
            ),
            415,
        ),
        (
            "no content type",
            lambda c: c.post(
                "/v1/plans", content=json.dumps(SMALL).encode(), headers={"content-type": ""}
            ),
            415,
        ),
        (
            "oversized body",
            lambda c: c.post(
                "/v1/plans",
                content=b"[" + b"0," * 9_000_000 + b"0]",
                headers={"content-type": "application/json"},
            ),
            413,
        ),
        ("body is a list", lambda c: c.post("/v1/plans", json=[SMALL]), 422),
        ("bad job id", lambda c: c.get("/v1/plans/../../etc/passwd"), 404),
        ("malformed job id", lambda c: c.get("/v1/plans/XYZ"), 422),
        ("unknown job id", lambda c: c.get("/v1/plans/" + "a" * 32), 404),
        ("cancel unknown job", lambda c: c.delete("/v1/plans/" + "b" * 32), 404),
        ("wait too long", lambda c: c.get("/v1/plans/" + "a" * 32, params={"wait": 3600}), 422),
        ("bad list limit", lambda c: c.get("/v1/plans", params={"limit": "many"}), 422),
        ("wrong method", lambda c: c.put("/v1/plans"), 405),
    ],
    ids=lambda v: v if isinstance(v, str) else "",
)
def test_malformed_http_is_a_4xx(live_server: LiveServer, name: str, send, status: int) -> None:  # type: ignore[no-untyped-def]
    with live_server.client() as client:
        response = send(client)
        assert response.status_code == status, (name, response.text[:300])
        assert response.headers["content-type"].startswith("application/problem+json")
        assert client.get("/readyz").status_code == 200  # healthy after each
