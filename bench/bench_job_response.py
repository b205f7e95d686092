"""What returning the response model costs a job GET, against a hand-built JSONResponse.

A succeeded plan job's body is its stored result (JSON already, written by the worker from the
core's PlanResult JSON). Three ways for a route to send it, each in a FastAPI app of its own
and read through the TestClient (its overhead is the same for all three):

* ``json``: ``JSONResponse(view)``, the view sent as it is (``response_model`` documents only);
* ``dict``: the view dict returned, FastAPI validates it as ``PlanJob`` and serialises it;
* ``model``: ``PlanJob.model_validate(view)`` returned (FastAPI then only serialises it).

Both model routes set ``response_model_exclude_unset`` so that the body is the view's fields,
no more (without it every job's progress would gain the benchmark fields as nulls).

Run: ``python bench/bench_job_response.py [--repeats 15]``; prints the median CPU time per GET
(the app runs in this process) and its ratio to ``json``, for the default 1001 samples and the
limit of 100 001.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from _timing import median_seconds
from fastapi import FastAPI
from fastapi.responses import JSONResponse
from fastapi.testclient import TestClient

from planner_core.contract import NavMsgsPath, PlanRequest, plan_result_json, prepare_plan
from planner_core.planning import plan
from service.models import PlanJob


def plan_view(samples: int) -> dict[str, Any]:
    """A succeeded plan job's API view whose path has ``samples`` samples."""
    request = PlanRequest.model_validate(
        {
            "map": {"builtin": "paper_fig3"},
            "start": {"x": 5, "y": 5},
            "goal": {"x": 155, "y": 155},
            "optimizer": {"seed": 1, "iterations": 100, "swarm_size": 10},
            "curve": {"samples": samples},
            "search": {"max_attempts": 1},
            "kinematics": {"speed": 0.5, "wheel_base": 0.3},
        }
    )
    prepared = prepare_plan(request)
    result = plan(prepared.grid, prepared.start, prepared.goal, prepared.settings)
    return {
        "id": "0" * 32,
        "kind": "plan",
        "status": "succeeded",
        "progress": {"iteration": 100, "iterations": 100},
        "created_at": 1.0,
        "started_at": 2.0,
        "finished_at": 3.0,
        "attempts": 1,
        "error": None,
        "result": plan_result_json(result, request.kinematics),
    }


def app(view: dict[str, Any]) -> FastAPI:
    api = FastAPI()

    @api.get("/json", response_model=PlanJob)
    def as_json() -> JSONResponse:
        return JSONResponse(view)

    @api.get("/dict", response_model=PlanJob, response_model_exclude_unset=True)
    def as_dict() -> dict[str, Any]:
        return view

    @api.get("/model", response_model=PlanJob, response_model_exclude_unset=True)
    def as_model() -> PlanJob:
        return PlanJob.model_validate(view)

    @api.get("/nav/json", response_model=NavMsgsPath)
    def nav_json() -> JSONResponse:
        return JSONResponse(view["result"]["nav_msgs_path"])

    @api.get("/nav/model", response_model=NavMsgsPath, response_model_exclude_unset=True)
    def nav_model() -> NavMsgsPath:
        return NavMsgsPath.model_validate(view["result"]["nav_msgs_path"])

    return api


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    for samples in (1001, 100_001):
        view = plan_view(samples)
        poses = len(view["result"]["nav_msgs_path"]["poses"])
        with TestClient(app(view)) as client:
            bodies = {p: client.get(p).json() for p in ("/json", "/dict", "/model")}
            assert bodies["/json"] == bodies["/dict"] == bodies["/model"]
            assert client.get("/nav/json").json() == client.get("/nav/model").json()
            times = {
                path: median_seconds(
                    lambda p=path: client.get(p), args.repeats, clock=time.process_time
                )
                for path in ("/json", "/dict", "/model", "/nav/json", "/nav/model")
            }
        print(f"{samples} samples, {poses} poses:")
        for path, seconds in times.items():
            base = times["/nav/json" if path.startswith("/nav") else "/json"]
            print(f"  {path:10s} {seconds * 1e3:8.1f} ms  x{seconds / base:.2f}")


if __name__ == "__main__":
    main()
