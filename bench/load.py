"""Load a local server with N concurrent httpx clients for a bounded time.

Starts ``python -m service`` on 127.0.0.1 (or uses --base-url), then each client loops:
POST a plan, long-poll it to its end, repeat; 503 answers are counted and honoured
(Retry-After). Prints throughput, p50/p95 latency from submit to result, the per-job
overhead (submit to the answer holding the result, minus the plan's own ``elapsed_s``: queue,
store, pipe, encoding, long-poll) and every status code seen.
Run: python bench/load.py --clients 16 --seconds 60; one client: --clients 1 --seconds 20
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.live import LiveServer


def cpu_seconds(pid: int | None) -> float | None:
    """CPU time (user + system) a local process has used so far, from /proc (Linux)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            fields = stat.read().rpartition(")")[2].split()
    except (OSError, TypeError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--clients", type=int, default=16)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--iterations", type=int, default=100, help="plan iterations (paper: 100)")
    parser.add_argument("--max-queued", default="64")
    parser.add_argument("--base-url")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        server = LiveServer(
            Path(tmp) / "jobs.sqlite3", args.base_url, PLANNER_MAX_QUEUED=args.max_queued
        )
        server.start()
        codes: Counter[int] = Counter()
        latencies: list[float] = []
        overheads: list[float] = []
        elapsed: list[float] = []
        outcomes: Counter[str] = Counter()
        lock = threading.Lock()
        stop_at = time.monotonic() + args.seconds

        def loop(index: int) -> None:
            with httpx.Client(base_url=server.base_url, timeout=120) as client:
                n = 0
                while time.monotonic() < stop_at:
                    n += 1
                    body = {
                        "map": {"builtin": "paper_fig3"},
                        "start": {"x": 5, "y": 5},
                        "goal": {"x": 155, "y": 155},
                        "optimizer": {"seed": index * 100000 + n, "iterations": args.iterations},
                    }
                    started = time.monotonic()
                    response = client.post("/v1/plans", json=body)
                    with lock:
                        codes[response.status_code] += 1
                    if response.status_code == 503:
                        time.sleep(float(response.headers.get("retry-after", "1")))
                        continue
                    location = response.headers["location"]
                    while True:
                        job = client.get(location, params={"wait": 30})
                        answered = time.monotonic()
                        with lock:
                            codes[job.status_code] += 1
                        view = job.json()
                        status = view["status"]
                        if status in ("succeeded", "failed", "cancelled"):
                            break
                    latency = answered - started
                    with lock:
                        latencies.append(latency)
                        outcomes[status] += 1
                        if status == "succeeded":
                            elapsed.append(view["result"]["elapsed_s"])
                            overheads.append(latency - elapsed[-1])

        threads = [threading.Thread(target=loop, args=(i,)) for i in range(args.clients)]
        api_pid = None if server.process is None else server.process.pid
        api_cpu = cpu_seconds(api_pid)
        began = time.monotonic()
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        wall = time.monotonic() - began
        api_cpu_end = cpu_seconds(api_pid)
        with httpx.Client(base_url=server.base_url) as client:
            total = client.get("/v1/plans", params={"limit": 1}).json()["total"]
        server.stop()
    latencies.sort()
    p95 = latencies[max(0, int(0.95 * len(latencies)) - 1)]
    print(f"{args.clients} clients for {wall:.1f} s, plans of {args.iterations} iterations")
    print(
        f"completed plans: {len(latencies)} ({len(latencies) / wall:.1f} per second); "
        f"outcomes {dict(outcomes)}"
    )
    print(f"submit-to-result latency: p50 {statistics.median(latencies):.3f} s, p95 {p95:.3f} s")
    if overheads:
        overheads.sort()
        q95 = overheads[max(0, int(0.95 * len(overheads)) - 1)]
        print(
            f"per-job overhead (latency minus the plan's elapsed_s): "
            f"p50 {1000 * statistics.median(overheads):.1f} ms, p95 {1000 * q95:.1f} ms; "
            f"the plans' own elapsed_s: p50 {1000 * statistics.median(elapsed):.1f} ms"
        )
    if api_cpu is not None and api_cpu_end is not None and latencies:
        per_job = 1000 * (api_cpu_end - api_cpu) / len(latencies)
        print(f"API process CPU: {per_job:.1f} ms per completed plan (workers not counted)")
    print(f"status codes: {dict(sorted(codes.items()))}")
    print(f"jobs stored: {total}; accepted POSTs: {codes[202]}; lost: {codes[202] - total}")


if __name__ == "__main__":
    main()
