"""The smoothness refinement alone, timed on the long routes of the 2000 x 2000 Nav2 maps, for
this checkout and for other checkouts of the repository in the same run.

Each checkout gets one worker process (one BLAS thread, as a planning worker has). It plans
``--pairs`` Nav2-style pairs (as ``real_maps.py`` draws them) on each of the built-in maps
100by100_10 and 100by100_15 with the default settings (robot radius 0.22 m, seed 1) and keeps
the inputs of every refinement those plans run (``planner_core.planning.refine``). Then each
refinement is timed ``--runs`` times, the checkouts taking turns call by call (the order
alternating), so a busy machine slows them alike. Prints, per refinement, the curve's length,
its control points, and each checkout's steps and median time; then per checkout the median
over all refinements and over the curves of 55-65 m (the issue's "60 m path"), and the median
per-refinement ratio to the first checkout (the baseline). Refinements are paired by their
place in the run: the checkouts' swarms are the same, so their inputs are too, to rounding.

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

calls = []

def keep(*args, **kwargs):
    calls.append((args, kwargs))
    return refine(*args, **kwargs)

planner_search.refine = keep
for name in ("100by100_10", "100by100_15"):
    grid, _ = shipped(name)
    for start, goal in nav2_pairs(grid, int(sys.argv[2]), 0.22, random.Random(33)):
        plan(grid, start, goal, PlanSettings(seed=1, inflation_radius=0.22))
planner_search.refine = refine
t = np.linspace(0.0, 1.0, 4001)
shapes = []
for args, _ in calls:
    xy = args[0].basis(t, 0) @ args[0].control_points(args[1])
    shapes.append([float(np.hypot(*np.diff(xy, axis=0).T).sum()), args[0].count])
print(json.dumps(shapes), flush=True)
with threadpool_limits(1):
    for line in sys.stdin:
        args, kwargs = calls[int(line)]
        started = time.perf_counter()
        result = refine(*args, **kwargs)
        print(json.dumps([time.perf_counter() - started, result.iterations]), flush=True)
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkouts", nargs="*", type=Path, default=[HERE])
    parser.add_argument("--pairs", type=int, default=8, help="pairs per map")
    parser.add_argument("--runs", type=int, default=5, help="timed runs of each refinement")
    args = parser.parse_args()
    workers, shapes = [], []
    for checkout in args.checkouts:
        worker = subprocess.Popen(
            [sys.executable, "-c", WORKER, str(HERE / "bench"), str(args.pairs)],
            cwd=checkout,
            env={"PYTHONPATH": str(checkout.resolve()), "PATH": "/usr/bin:/bin"},
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        assert worker.stdin and worker.stdout
        shapes.append(json.loads(worker.stdout.readline()))
        workers.append(worker)
    count = min(len(s) for s in shapes)
    times: list[list[list[float]]] = [[[] for _ in range(count)] for _ in workers]
    steps: list[list[int]] = [[0] * count for _ in workers]
    for run in range(args.runs):
        for index in range(count):
            order = list(range(len(workers)))
            for k in order if (run + index) % 2 == 0 else order[::-1]:
                stdin, stdout = workers[k].stdin, workers[k].stdout
                assert stdin and stdout
                stdin.write(f"{index}\n")
                stdin.flush()
                seconds, steps[k][index] = json.loads(stdout.readline())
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
        print(f"{checkout}: " + ", ".join(cells))


if __name__ == "__main__":
    main()
