"""The smoothness refinement alone, timed on the long routes of the 2000 x 2000 Nav2 maps, for
this checkout and for other checkouts of the repository in the same run.

Each checkout gets one worker process (one BLAS thread, as a planning worker has). It plans
``--pairs`` Nav2-style pairs (as ``real_maps.py`` draws them) on each of the built-in maps
100by100_10 and 100by100_15 with the default settings (robot radius 0.22 m, seed 1), the
checkouts taking turns plan by plan, and keeps the inputs of every refinement those plans
run (``planner_core.planning.refine``) and its time inside the plan (cold: its set-up, with
the caches as the swarm left them). Then each refinement is timed ``--runs`` times again,
alone, the checkouts taking turns call by call (the order alternating), so a busy machine
slows them alike. Prints, per refinement, the curve's length, its control points, and each
checkout's steps and median time alone; then per checkout the median over all refinements
and over the curves of 55-65 m (the issue's "60 m path"), the median per-refinement ratio to
the first checkout (the baseline), and the same medians of the times inside the plans.
Refinements are paired by their place in the run: the checkouts' swarms are the same, so
their inputs are too, to rounding.

Run: python bench/refine_time.py [--pairs 8] [--runs 5] [CHECKOUT ...]
(a checkout is a directory holding ``planner_core``, e.g. ``git worktree add --detach
/tmp/old <commit>``; default: this one)
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parents[1]
WORKER = """
import json, random, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
from threadpoolctl import threadpool_limits
from planner_core.planning import PlanSettings, plan
from planner_core.planning import search as planner_search
from planner_core.planning.refine import refine
from real_maps import nav2_pairs, shipped

pairs = []
for name in ("100by100_10", "100by100_15"):
    grid, _ = shipped(name)
    pairs += [(grid, *pair) for pair in nav2_pairs(grid, int(sys.argv[2]), 0.22, random.Random(33))]
print(len(pairs), flush=True)
calls, inside = [], []

def keep(*args, **kwargs):
    calls.append((args, kwargs))
    started = time.perf_counter()
    result = refine(*args, **kwargs)
    inside.append(time.perf_counter() - started)
    return result

planner_search.refine = keep
with threadpool_limits(1):
    for line in sys.stdin:  # the pairs' plans, one a line, until a blank one
        if not line.strip():
            break
        grid, start, goal = pairs[int(line)]
        before = len(inside)
        plan(grid, start, goal, PlanSettings(seed=1, inflation_radius=0.22))
        print(json.dumps(inside[before:]), flush=True)
    planner_search.refine = refine
    t = np.linspace(0.0, 1.0, 4001)
    shapes = []
    for args, _ in calls:
        xy = args[0].basis(t, 0) @ args[0].control_points(args[1])
        shapes.append([float(np.hypot(*np.diff(xy, axis=0).T).sum()), args[0].count])
    print(json.dumps(shapes), flush=True)
    for line in sys.stdin:
        args, kwargs = calls[int(line)]
        started = time.perf_counter()
        result = refine(*args, **kwargs)
        print(json.dumps([time.perf_counter() - started, result.iterations]), flush=True)
"""


def _ask(worker: subprocess.Popen[str], line: str) -> Any:
    """Send ``line`` to ``worker``; its answer, a line of JSON."""
    assert worker.stdin and worker.stdout
    worker.stdin.write(line + "\n")
    worker.stdin.flush()
    return json.loads(worker.stdout.readline())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkouts", nargs="*", type=Path, default=[HERE])
    parser.add_argument("--pairs", type=int, default=8, help="pairs per map")
    parser.add_argument("--runs", type=int, default=5, help="timed runs of each refinement")
    args = parser.parse_args()
    workers: list[subprocess.Popen[str]] = []
    for checkout in args.checkouts:
        worker = subprocess.Popen(
            [sys.executable, "-c", WORKER, str(HERE / "bench"), str(args.pairs)],
            cwd=checkout,
            env={"PYTHONPATH": str(checkout.resolve()), "PATH": "/usr/bin:/bin"},
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        assert worker.stdout
        pairs = int(worker.stdout.readline())
        workers.append(worker)
    # the plans first, in turns: each refinement's time inside its plan (cold: its buckets,
    # the map's fields in the caches as the swarm left them)
    inside: list[list[float]] = [[] for _ in workers]
    for index in range(pairs):
        order = list(range(len(workers)))
        for k in order if index % 2 == 0 else order[::-1]:
            inside[k] += _ask(workers[k], str(index))
    shapes = [_ask(worker, "") for worker in workers]
    count = min(len(s) for s in shapes)
    times: list[list[list[float]]] = [[[] for _ in range(count)] for _ in workers]
    steps: list[list[int]] = [[0] * count for _ in workers]
    for run in range(args.runs):
        for index in range(count):
            order = list(range(len(workers)))
            for k in order if (run + index) % 2 == 0 else order[::-1]:
                seconds, steps[k][index] = _ask(workers[k], str(index))
                times[k][index].append(seconds)
    for worker in workers:
        assert worker.stdin
        worker.stdin.close()
        worker.wait()
    medians = [[1e3 * statistics.median(t) for t in per] for per in times]
    heads = " | ".join(f"{checkout}: steps, ms" for checkout in args.checkouts)
    print(f"| length (m) | control points | {heads} |")
    print("|---|---|" + "---|" * len(workers))
    for index in sorted(range(count), key=lambda i: shapes[0][i][0]):
        length, points = shapes[0][index]
        cells = [f"{steps[k][index]}, {medians[k][index]:.1f}" for k in range(len(workers))]
        print(f"| {length:.1f} | {points} | " + " | ".join(cells) + " |")
    sixty = [i for i in range(count) if 55.0 <= shapes[0][i][0] <= 65.0]
    print(f"\n{count} refinements, {len(sixty)} of 55-65 m; medians of {args.runs} runs")
    for k, checkout in enumerate(args.checkouts[1:], start=1):
        apart = sum(abs(shapes[k][i][0] / shapes[0][i][0] - 1.0) > 0.01 for i in range(count))
        if apart or len(shapes[k]) != len(shapes[0]):
            print(
                f"{checkout}: {len(shapes[k])} refinements, {apart} of the first {count} "
                "start from a curve more than 1 % longer or shorter: not the same inputs"
            )
    for k, checkout in enumerate(args.checkouts):
        cells = [f"median {statistics.median(medians[k]):.1f} ms"]
        if sixty:
            cells.append(f"55-65 m {statistics.median(medians[k][i] for i in sixty):.1f} ms")
        ratio = statistics.median(medians[k][i] / medians[0][i] for i in range(count))
        cells.append(f"per-refinement ratio to the first {ratio:.3f}")
        cold = [1e3 * t for t in inside[k][:count]]
        cells.append(f"inside the plans median {statistics.median(cold):.1f} ms")
        if sixty:
            cells.append(f"55-65 m {statistics.median(cold[i] for i in sixty):.1f} ms")
        print(f"{checkout}: " + ", ".join(cells))


if __name__ == "__main__":
    main()
