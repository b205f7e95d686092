"""Time to accept a plan on a 2000 x 2000 ROS OccupancyGrid sent inline, and the alternatives.

Starts ``python -m service`` on 127.0.0.1 and times, as a client sees them (median of
``--repeats`` POSTs each, in one run): a plan on the built-in map (the baseline), the same plan
with the 2000 x 2000 grid inline (about 8 MB of JSON; 202 once validated and queued), with
``validate_only`` (which echoes the request), storing the grid with POST /v1/maps, and the plan
by the stored map's id. Every queued job is cancelled at once and waited for before the next
POST, so no worker competes with the server for the cores while a POST is timed.
Run: python bench/bench_inline_map.py [--size 2000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.live import LiveServer

PLAN = {
    "start": {"x": 1.0, "y": 1.0},
    "goal": {"x": 10.0, "y": 8.0},
    "optimizer": {"seed": 1, "iterations": 20, "swarm_size": 20},
}


def occupancy_grid(size: int) -> dict[str, Any]:
    """A ROS OccupancyGrid: a block in the middle, an unknown column, 5 cm cells."""
    cells = np.zeros((size, size), dtype=np.int64)
    cells[size * 9 // 20 : size * 11 // 20, size * 9 // 20 : size * 11 // 20] = 100
    cells[:, size * 3 // 4] = -1
    info = {"resolution": 0.05, "width": size, "height": size}
    return {"info": info, "data": cells.reshape(-1).tolist()}


def median_post(
    client: httpx.Client, send: Callable[[], httpx.Response], repeats: int
) -> tuple[float, int]:
    """Median seconds of ``send()`` and its status; queued jobs are cancelled and waited for."""
    times, status = [], 0
    for _ in range(repeats):
        started = time.perf_counter()
        response = send()
        times.append(time.perf_counter() - started)
        status = response.status_code
        if status == 202:
            location = response.headers["location"]
            client.delete(location)
            while client.get(location, params={"wait": 10}).json()["status"] == "running":
                pass
    return statistics.median(times), status


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--size", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    grid = occupancy_grid(args.size)
    inline = json.dumps({**PLAN, "map": grid}).encode()  # encoded once: the client's work
    alone = json.dumps(grid).encode()  # is not what is timed
    headers = {"content-type": "application/json"}
    with tempfile.TemporaryDirectory() as tmp:
        server = LiveServer(Path(tmp) / "jobs.sqlite3")
        server.start()
        try:
            with httpx.Client(base_url=server.base_url, timeout=120) as client:
                stored = client.post("/v1/maps", content=alone, headers=headers).json()
                by_id = {**PLAN, "map": stored["map"]}
                builtin = {
                    "map": {"builtin": "paper_fig3"},
                    "start": {"x": 5, "y": 5},
                    "goal": {"x": 155, "y": 155},
                }
                cases = {
                    "plan on the built-in map (baseline)": lambda: client.post(
                        "/v1/plans", json=builtin
                    ),
                    f"plan, {args.size}x{args.size} grid inline": lambda: client.post(
                        "/v1/plans", content=inline, headers=headers
                    ),
                    f"validate_only, {args.size}x{args.size} inline": lambda: client.post(
                        "/v1/plans?validate_only=true", content=inline, headers=headers
                    ),
                    f"POST /v1/maps, {args.size}x{args.size}": lambda: client.post(
                        "/v1/maps", content=alone, headers=headers
                    ),
                    "plan by the stored map's id": lambda: client.post("/v1/plans", json=by_id),
                }
                print(f"inline body: {len(inline) / 1e6:.1f} MB; median of {args.repeats} each")
                baseline = None
                for name, send in cases.items():
                    seconds, status = median_post(client, send, args.repeats)
                    baseline = baseline or seconds
                    print(
                        f"{name:40} {status}  {seconds * 1e3:8.1f} ms"
                        f"  ({seconds / baseline:6.1f}x baseline)"
                    )
        finally:
            server.stop()


if __name__ == "__main__":
    main()
