"""Jobs the database already holds: rows written before the layered redesign (job spec
version 1) are read and run as a fresh request is, and a job is sent as it is stored (the
response model adds no field)."""

from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path

from fastapi.testclient import TestClient

from service.main import create_app
from service.routes.jobs import job_json
from service.settings import Settings
from service.stores.sqlite import SqliteStore
from tests.live import CASE_I, finish

PLAN = {**CASE_I, "optimizer": {"seed": 1, "iterations": 5, "swarm_size": 10}}
PLAN["search"] = {"max_attempts": 1}
BENCHMARK = {
    "algorithms": ["improved_pso"],
    "functions": ["sphere"],
    "swarm_size": 5,
    "dimension": 2,
    "iterations": 20,
    "repetitions": 2,
    "seed": 3,
}
# The job specs of PLAN and BENCHMARK exactly as the store held them (jobs.request) before the
# layered redesign renamed settings fields (spec version 1).
PLAN_SPEC = (
    '{"version": 1, "kind": "plan", "map": {"builtin": "paper_fig3"}, "start": [5.0, 5.0], '
    '"goal": [155.0, 155.0], "settings": {"method": "auto", "control_points": 7, '
    '"waypoints": 5, "max_pieces": 64, "swarm_size": 10, "iterations": 5, "algorithm": null, '
    '"algorithm_options": {}, "weights": {"length": 1.0, "curvature": 10000.0, '
    '"curvature_derivative": 1000.0, "penalty_ratio": 30.0, "length_scale": null}, '
    '"samples": null, "search_samples": null, "search_precision": "single", '
    '"clearance": null, "curvature_derivative": "dt", "bounds_margin": null, '
    '"route_margin": null, "initialization": "grid_path", "grid_fraction": 0.5, '
    '"grid_noise": 0.5, "max_attempts": 1, "degree_step": 2, "penalty_growth": 3.0, '
    '"max_control_points": 25, "initial_control_points": null, "max_curvature": null, '
    '"inflation_radius": 0.0, "time_budget_s": null, "seed": 1, "tolerance": 1e-06, '
    '"start_heading": null, "start_curvature": null, "goal_heading": null, '
    '"goal_curvature": null, "warm_start": null, "replan_iterations": 20, '
    '"path_resolution": null, "frame_id": "map"}, "kinematics": null}'
)
BENCHMARK_SPEC = (
    '{"version": 1, "kind": "benchmark", "algorithms": ["improved_pso"], "functions": '
    '["sphere"], "swarm_size": 5, "dimension": 2, "iterations": 20, "repetitions": 2, '
    '"seed": 3, "options": {}}'
)
PLAN_ID, BENCHMARK_ID, OLD_ID = "a" * 32, "b" * 32, "c" * 32
# A result in a shape the PlanResult model does not read, as results stored before a field was
# renamed are (AttemptReport.control_points, now control_point_count): sent as stored.
OLD_RESULT = {"status": "succeeded", "control_points": [[5.0, 5.0], [155.0, 155.0]]}


def _insert(db: Path, job_id: str, kind: str, spec: str, **columns: object) -> None:
    values = {"id": job_id, "kind": kind, "status": "queued", "request": spec}
    values |= {"created_at": time.time(), **columns}
    with sqlite3.connect(db) as connection:
        connection.execute(
            f"INSERT INTO jobs ({', '.join(values)}) VALUES ({', '.join('?' * len(values))})",
            list(values.values()),
        )


def test_stored_jobs_run_as_fresh_requests_and_are_sent_as_stored(tmp_path: Path) -> None:
    db = tmp_path / "jobs.sqlite3"
    SqliteStore(str(db)).close()  # today's schema
    _insert(db, PLAN_ID, "plan", PLAN_SPEC)
    _insert(db, BENCHMARK_ID, "benchmark", BENCHMARK_SPEC)
    _insert(db, OLD_ID, "plan", PLAN_SPEC, status="succeeded", result=json.dumps(OLD_RESULT))
    app = create_app(Settings(db=str(db), workers=2))
    with TestClient(app) as client:
        stored_plan = finish(client, f"/v1/plans/{PLAN_ID}")
        stored_bench = finish(client, f"/v1/benchmarks/{BENCHMARK_ID}")
        fresh_plan = finish(client, client.post("/v1/plans", json=PLAN).headers["location"])
        fresh_bench = finish(
            client, client.post("/v1/benchmarks", json=BENCHMARK).headers["location"]
        )
        old = client.get(f"/v1/plans/{OLD_ID}")
        store = app.state.store
        views = [job_json(store.get(job["id"])) for job in (stored_plan, fresh_bench)]
    assert stored_plan["status"] == fresh_plan["status"] == "succeeded"
    for key in ("control_points", "cost", "history", "path"):
        assert stored_plan["result"][key] == fresh_plan["result"][key], key
    assert stored_bench["status"] == fresh_bench["status"] == "succeeded"
    cells = [stored_bench["result"]["cells"], fresh_bench["result"]["cells"]]
    for stored_cell, fresh_cell in zip(*cells, strict=True):
        assert stored_cell["finals"] == fresh_cell["finals"]
    assert [stored_plan, fresh_bench] == json.loads(json.dumps(views))
    assert "cells_done" not in stored_plan["progress"]  # no benchmark field in a plan's progress
    assert old.status_code == 200 and old.json()["result"] == OLD_RESULT
