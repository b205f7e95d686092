"""Stored maps through the API: every upload form, ids by content, plans by id, deletion."""

from __future__ import annotations

import io
import json
import sqlite3
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image

from planner_core.maps import BUILTIN_MAPS, map_server_occupancy
from service.main import create_app
from service.models import MapInfo
from service.settings import Settings
from tests.live import assert_matches, finish, long_plan

# A 12 x 8 map of 0.5-unit cells: a wall with a gap. Row 0 is the bottom row.
ROWS = [[0] * 12 for _ in range(8)]
for _row in range(0, 6):
    ROWS[_row][5] = 1
BLOCKED = [r * 12 + c for r in range(8) for c in range(12) if ROWS[r][c]]
FORMS = {
    "cells": {"width": 12, "height": 8, "cell_size": 0.5, "blocked": BLOCKED},
    "occupancy": {"occupancy": ROWS, "cell_size": 0.5},
    "ros": {
        "info": {"resolution": 0.5, "width": 12, "height": 8, "origin": {"x": 0, "y": 0}},
        "data": [100 * v for row in ROWS for v in row],
    },
    "costmap": {
        "metadata": {"resolution": 0.5, "size_x": 12, "size_y": 8},
        "data": [254 * v for row in ROWS for v in row],
    },
}
YAML = (
    "image: map.pgm\nresolution: 0.5\norigin: [1.0, 2.0, 0.0]\nnegate: 0\n"
    "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
)
PLAN = {"start": {"x": 0.75, "y": 0.75}, "goal": {"x": 5.25, "y": 0.75}, "optimizer": {"seed": 3}}


def _image(fmt: str) -> bytes:
    """The map as map_server draws it: black blocked, white free, the top row first."""
    pixels = np.where(np.array(ROWS[::-1]) == 1, 0, 254).astype(np.uint8)
    if fmt == "pgm":
        return b"P5\n12 8\n255\n" + pixels.tobytes()
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format="PNG")
    return buffer.getvalue()


def _settings(tmp: Path, **overrides: object) -> Settings:
    values: dict[str, object] = {"db": str(tmp / "jobs.sqlite3"), "workers": 1, **overrides}
    return Settings(**values)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    with TestClient(create_app(_settings(tmp_path_factory.mktemp("maps")))) as test_client:
        yield test_client


def _problem(response: Any, status: int, field: str | None = None) -> dict[str, Any]:
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith("application/problem+json")
    body: dict[str, Any] = response.json()
    if field is not None:
        names = [p["name"] for p in body["invalid_params"]]
        assert any(name.startswith(field) for name in names), names
    return body


def _store(client: TestClient, form: str = "occupancy", **params: str) -> dict[str, Any]:
    response = client.post("/v1/maps", json=FORMS[form], params=params)
    assert response.status_code in (200, 201), response.text
    body: dict[str, Any] = response.json()
    return body


def _spec_and_maps(client: TestClient, job_id: str) -> tuple[str, int]:
    db = client.app.state.settings.db  # type: ignore[attr-defined]
    with sqlite3.connect(db) as connection:
        spec = connection.execute("SELECT request FROM jobs WHERE id = ?", (job_id,)).fetchone()
        rows = connection.execute("SELECT COUNT(*) FROM maps").fetchone()[0]
    return str(spec[0]), int(rows)


def test_every_json_form_of_one_map_is_one_map(client: TestClient) -> None:
    first = client.post("/v1/maps", json=FORMS["cells"], params={"name": "wall"})
    assert first.status_code == 201, first.text
    body = first.json()
    assert first.headers["location"] == f"/v1/maps/{body['id']}"
    assert body["map"] == {"id": body["id"]} and body["kind"] == "stored"
    assert (body["width"], body["height"], body["cell_size"]) == (12, 8, 0.5)
    assert body["blocked_cells"] == len(BLOCKED) and body["name"] == "wall"
    assert_matches(MapInfo, body)
    for form in ("occupancy", "ros", "costmap", "cells"):
        again = client.post("/v1/maps", json=FORMS[form])
        assert again.status_code == 200 and again.json()["id"] == body["id"], form
    assert_matches(MapInfo, client.get(f"/v1/maps/{body['id']}").json())
    listing = client.get("/v1/maps").json()
    assert listing[0]["kind"] == "builtin" and listing[0]["map"] == {"builtin": "paper_fig3"}
    assert [m["id"] for m in listing if m["kind"] == "stored"].count(body["id"]) == 1


def test_map_server_yaml_with_pgm_or_png(client: TestClient) -> None:
    expected = map_server_occupancy(YAML, _image("pgm")).grid()
    ids = set()
    for fmt in ("pgm", "png"):
        files = {"yaml": ("map.yaml", YAML.encode()), "image": (f"map.{fmt}", _image(fmt))}
        response = client.post("/v1/maps", files=files)
        assert response.status_code in (200, 201), response.text
        body = response.json()
        assert body["source"] == "map_server" and body["origin"] == {"x": 1.0, "y": 2.0}
        assert body["blocked_cells"] == int(expected.blocked.sum()) == len(BLOCKED)
        ids.add(body["id"])
    assert len(ids) == 1  # the same grid from either image format


def test_builtin_maps_listed_and_their_images(client: TestClient) -> None:
    listing = {m["name"]: m for m in client.get("/v1/maps").json() if m["kind"] == "builtin"}
    assert list(listing)[:2] == ["paper_fig3", "tb3_sandbox"]
    tb3 = listing["tb3_sandbox"]
    assert (tb3["width"], tb3["height"], tb3["cell_size"]) == (384, 384, 0.05)
    assert tb3["origin"] == {"x": -10.0, "y": -10.0} and tb3["robot_radius"] == 0.22
    assert "Apache-2.0" in tb3["credit"] and set(tb3["cases"]) == {"nav2"}
    assert client.get("/v1/maps/builtin/tb3_sandbox").json() == tb3
    response = client.get(tb3["image"])
    assert response.status_code == 200 and response.headers["content-type"] == "image/png"
    grey = np.asarray(Image.open(io.BytesIO(response.content)))
    values = BUILTIN_MAPS["tb3_sandbox"].occupancy.values[::-1]  # north up
    expected = np.where(values == 100, 0, np.where(values == 0, 254, 205))
    assert np.array_equal(grey, expected)
    _problem(client.get("/v1/maps/builtin/mars"), 422)


def test_png_preview_shows_the_grid(client: TestClient) -> None:
    map_id = _store(client)["id"]
    response = client.get(f"/v1/maps/{map_id}", params={"format": "png"})
    assert response.status_code == 200 and response.headers["content-type"] == "image/png"
    image = np.asarray(Image.open(io.BytesIO(response.content)).convert("L"))
    assert image.shape == (8, 12)
    assert np.array_equal(image[::-1] == 0, np.array(ROWS) == 1)  # black = blocked, north up


def test_plan_by_id_equals_the_inline_plan_and_specs_refer_to_maps(client: TestClient) -> None:
    map_id = _store(client)["id"]
    by_id = client.post("/v1/plans", json={**PLAN, "map": {"id": map_id}})
    inline = client.post("/v1/plans", json={**PLAN, "map": FORMS["ros"]})
    first, second = (
        finish(client, by_id.headers["location"]),
        finish(client, inline.headers["location"]),
    )
    assert first["status"] == second["status"] == "succeeded", (first, second)
    assert first["result"]["control_points"] == second["result"]["control_points"]
    assert first["result"]["cost"] == second["result"]["cost"]
    for job in (first, second):
        spec, _ = _spec_and_maps(client, job["id"])
        assert json.loads(spec)["map"] == {"id": map_id}  # the inline map is stored, not copied
        assert len(spec) < 4000


def test_inline_maps_are_stored_once_and_purged_after(client: TestClient) -> None:
    grid = {"width": 30, "height": 30, "cell_size": 1.0, "blocked": [465, 466, 495, 496]}
    body = {**PLAN, "map": grid, "goal": {"x": 28.5, "y": 28.5}}
    blocker = client.post("/v1/plans", json=long_plan(20_000)).headers["location"]
    jobs = [client.post("/v1/plans", json=body).headers["location"] for _ in range(2)]
    _, rows_while_queued = _spec_and_maps(client, jobs[0].rsplit("/", 1)[1])
    client.delete(blocker)
    assert all(finish(client, job)["status"] == "succeeded" for job in jobs)
    _, rows_after = _spec_and_maps(client, jobs[0].rsplit("/", 1)[1])
    assert rows_while_queued == rows_after + 1  # one row for both jobs, gone once they ended
    assert all(m["kind"] == "builtin" or m["width"] != 30 for m in client.get("/v1/maps").json())


def test_repeated_plans_on_a_map_use_the_worker_cache(client: TestClient) -> None:
    map_id = _store(client)["id"]
    for seed in (11, 12):
        body = {**PLAN, "map": {"id": map_id}, "optimizer": {"seed": seed, "iterations": 10}}
        job = finish(client, client.post("/v1/plans", json=body).headers["location"])
        assert job["status"] == "succeeded"
    metrics = client.get("/metrics").text
    hits = [
        line
        for line in metrics.splitlines()
        if line.startswith('pathplan_map_cache_lookups_total{process="worker",result="hit"}')
    ]
    assert hits and float(hits[0].split()[-1]) >= 1  # one worker: the second plan hit its cache


def test_deleted_map_is_gone_but_queued_jobs_on_it_still_run(client: TestClient) -> None:
    map_id = client.post("/v1/maps", json={**FORMS["cells"], "cell_size": 0.25}).json()["id"]
    quarter = {**PLAN, "goal": {"x": 2.6, "y": 0.3}, "start": {"x": 0.3, "y": 0.3}}
    blocker = client.post("/v1/plans", json=long_plan(20_000)).headers["location"]
    queued = client.post("/v1/plans", json={**quarter, "map": {"id": map_id}})
    assert queued.status_code == 202, queued.text
    assert client.delete(f"/v1/maps/{map_id}").status_code == 204
    _problem(client.get(f"/v1/maps/{map_id}"), 404)
    _problem(client.delete(f"/v1/maps/{map_id}"), 404)
    refused = _problem(
        client.post("/v1/plans", json={**quarter, "map": {"id": map_id}}), 422, "body.map.id"
    )
    assert "no stored map" in refused["detail"]
    client.delete(blocker)
    job = finish(client, queued.headers["location"])
    assert job["status"] == "succeeded", job  # queued before the delete: it still runs
    assert map_id not in {m.get("id") for m in client.get("/v1/maps").json()}


def test_bad_uploads_are_named_problems(client: TestClient) -> None:
    post = client.post
    _problem(post("/v1/maps", content=b"width=3", headers={"content-type": "text/plain"}), 415)
    _problem(post("/v1/maps", content=b"{oops", headers={"content-type": "application/json"}), 400)
    _problem(post("/v1/maps", json={**FORMS["cells"], "colour": 1}), 422, "body.cells.colour")
    _problem(post("/v1/maps", json={**FORMS["cells"], "blocked": [96]}), 422, "body.blocked")
    short = {**FORMS["ros"], "data": [0, 0]}
    _problem(post("/v1/maps", json=short), 422, "body.data")
    huge = _problem(post("/v1/maps", json={"width": 5000, "height": 5000}), 413)
    assert huge["limit"] == "max_cells=4000000"
    yaml = ("map.yaml", YAML.encode())
    _problem(post("/v1/maps", files={"yaml": yaml}), 422, "body.image")
    bad_pgm = {"yaml": yaml, "image": ("map.pgm", b"P5\nwide tall\n255\n")}
    _problem(post("/v1/maps", files=bad_pgm), 422, "body.image")
    no_resolution = {"yaml": ("map.yaml", b"negate: 0\n"), "image": ("m.pgm", _image("pgm"))}
    _problem(post("/v1/maps", files=no_resolution), 422, "body.yaml")
    bomb = bytearray(_image("png"))
    bomb[16:24] = (100_000).to_bytes(4, "big") + (100_000).to_bytes(4, "big")  # IHDR size
    bombed = _problem(post("/v1/maps", files={"yaml": yaml, "image": ("m.png", bytes(bomb))}), 413)
    assert bombed["limit"] == "max_cells=4000000"
    flag = {"yaml": yaml, "image": ("m.pgm", _image("pgm"))}
    _problem(
        post("/v1/maps", files=flag, data={"unknown_is_blocked": "maybe"}),
        422,
        "body.unknown_is_blocked",
    )
    _problem(client.get("/v1/maps/not-a-map-id"), 422)
    _problem(client.get("/v1/maps/" + "a" * 32), 404)


def test_stored_map_limit(tmp_path: Path) -> None:
    with TestClient(create_app(_settings(tmp_path, max_stored_maps=1))) as limited:
        assert limited.post("/v1/maps", json=FORMS["cells"]).status_code == 201
        assert limited.post("/v1/maps", json=FORMS["occupancy"]).status_code == 200  # same map
        other = {**FORMS["cells"], "blocked": [0]}
        problem = _problem(limited.post("/v1/maps", json=other), 422)
        assert problem["limit"] == "max_stored_maps=1"


@pytest.mark.slow
def test_a_2000_by_2000_occupancy_grid_stored_and_inline(client: TestClient) -> None:
    size = 2000
    cells = np.zeros((size, size), dtype=np.int64)
    cells[900:1100, 900:1100] = 100  # a block in the middle
    cells[:, 1500] = -1  # an unknown column (blocked), away from the route below
    grid = {
        "info": {"resolution": 0.05, "width": size, "height": size},
        "data": cells.reshape(-1).tolist(),
    }
    stored = client.post("/v1/maps", json=grid)
    assert stored.status_code in (200, 201), stored.text
    assert stored.json()["blocked_cells"] == 200 * 200 + size
    body = {
        "start": {"x": 40.0, "y": 40.0},
        "goal": {"x": 60.0, "y": 60.0},
        "optimizer": {"seed": 1, "iterations": 20, "swarm_size": 20},
    }
    by_id = client.post("/v1/plans", json={**body, "map": {"id": stored.json()["id"]}})
    inline = client.post("/v1/plans", json={**body, "map": grid})
    assert by_id.status_code == inline.status_code == 202, inline.text
    first = finish(client, by_id.headers["location"], timeout=600)
    second = finish(client, inline.headers["location"], timeout=600)
    assert first["status"] == second["status"] == "succeeded", (first["error"], second["error"])
    assert first["result"]["feasible"]
    assert first["result"]["control_points"] == second["result"]["control_points"]
    spec, _ = _spec_and_maps(client, inline.json()["id"])
    assert json.loads(spec)["map"] == {"id": stored.json()["id"]} and len(spec) < 4000
