"""The paper's Table II protocol through the endpoint, against ``pathplan bench``, same run.

Starts ``python -m service`` with 2 workers on 127.0.0.1, POSTs ``{"preset": "paper"}`` to
/v1/benchmarks, long-polls it to its end and prints the wall time (POST to result). Then runs
``pathplan bench --preset paper --jobs 2`` with the same seed (or reads the JSON it wrote
before, ``--cli-json``) and checks that every cell's 50 final values are the same, bit for bit.
``--iterations`` scales the protocol down (same shape) for a quick check.
Run: python bench/bench_suite_endpoint.py [--seed 0] [--iterations 20000]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.live import LiveServer


def endpoint_run(seed: int, iterations: int | None) -> tuple[float, dict[str, Any]]:
    """Wall time and result of the paper preset through a fresh 2-worker server."""
    body: dict[str, Any] = {"preset": "paper", "seed": seed}
    if iterations is not None:
        body["iterations"] = iterations
    with tempfile.TemporaryDirectory() as tmp:
        server = LiveServer(Path(tmp) / "jobs.sqlite3", PLANNER_WORKERS="2")
        server.start()
        try:
            with httpx.Client(base_url=server.base_url, timeout=60) as client:
                started = time.perf_counter()
                response = client.post("/v1/benchmarks", json=body)
                response.raise_for_status()
                location = response.headers["location"]
                while True:
                    job = client.get(location, params={"wait": 30}).json()
                    if job["status"] in ("succeeded", "failed", "cancelled"):
                        break
                wall = time.perf_counter() - started
        finally:
            server.stop()
    if job["status"] != "succeeded":
        raise SystemExit(f"the benchmark job {job['status']}: {job['error']}")
    result: dict[str, Any] = job["result"]
    return wall, result


def cli_run(seed: int, iterations: int | None, path: Path) -> float:
    """Wall time of ``pathplan bench --preset paper --jobs 2``, writing its JSON to ``path``."""
    command = [
        str(Path(sys.executable).with_name("pathplan")),  # the console script, wherever it lives
        "bench",
        "--preset",
        "paper",
        "--jobs",
        "2",
        "--seed",
        str(seed),
        "--json",
        str(path),
        "--plot",
        "",
    ]
    if iterations is not None:
        command += ["--iterations", str(iterations)]
    started = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - started


def _same(endpoint: list[float | None], cli: list[float]) -> bool:
    """Equal value for value; the endpoint sends a non-finite value as null."""
    return len(endpoint) == len(cli) and all(
        (a is None and not math.isfinite(b)) or a == b for a, b in zip(endpoint, cli, strict=True)
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--iterations", type=int, help="fewer than the protocol's 20000")
    parser.add_argument("--cli-json", type=Path, help="compare with this `pathplan bench` JSON")
    args = parser.parse_args()
    wall, result = endpoint_run(args.seed, args.iterations)
    print(f"endpoint: {len(result['cells'])} cells in {wall:.1f} s (2 workers, seed {args.seed})")
    if args.cli_json is not None and args.cli_json.exists():
        cli_path = args.cli_json
    else:
        cli_path = args.cli_json or Path(tempfile.mkdtemp()) / "cli.json"
        cli_wall = cli_run(args.seed, args.iterations, cli_path)
        print(f"pathplan bench --jobs 2: {cli_wall:.1f} s; endpoint / CLI = {wall / cli_wall:.2f}")
    cli = {(c["algorithm"], c["function"]): c for c in json.loads(cli_path.read_text())["cells"]}
    ours = {(c["algorithm"], c["function"]): c for c in result["cells"]}
    assert set(ours) == set(cli), "the two runs have different cells"
    differing = [key for key in ours if not _same(ours[key]["finals"], cli[key]["finals"])]
    if differing:
        raise SystemExit(f"cells that differ from pathplan bench: {differing}")
    print(f"all {len(ours)} cells equal pathplan bench's, every final value bit for bit")


if __name__ == "__main__":
    main()
