"""The swarm's search time and the plan's, pair by pair, for several checkouts in one run.

The start/goal pairs of ``real_maps.py`` (Nav2's benchmark draw, robot radius 0.22 m) on the
given maps are planned with ``auto`` by one worker process per checkout, each holding its
maps and fields warm; the pairs go to the workers in turn (the order alternating from pair
to pair), so a busy machine slows every checkout alike. Each plan's CPU time is taken with
the search's (``run_swarm``, the swarm loop with its cost evaluations) apart. The table gives
medians and sums, and for each checkout against the first (the baseline) the median of the
per-pair ratios of CPU time, and of J, length and max |kappa| over the pairs both plan
feasibly: plans of the composite curve change at rounding level between checkouts, so their
quality is compared as a distribution.

Run: python bench/search_time.py [--maps 100by100_10,100by100_15] [--pairs 20]
[--seeds 1,2] CHECKOUT [CHECKOUT ...] (a checkout is a directory holding ``planner_core``;
default: this one)
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
WORKER = """
import json, random, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
import planner_core.optimize as optimize
from planner_core.planning import PlanSettings, plan
from real_maps import nav2_pairs, shipped

searching = [0.0]
run_swarm = optimize.run_swarm

def timed(*args, **kwargs):
    used = time.thread_time()
    try:
        return run_swarm(*args, **kwargs)
    finally:
        searching[0] += time.thread_time() - used

optimize.run_swarm = timed
rng = random.Random(33)
pairs = []
for name in sys.argv[2].split(","):
    grid, _ = shipped(name)
    pairs += [(grid, a, b) for a, b in nav2_pairs(grid, int(sys.argv[3]), 0.22, rng)]
for grid in {id(g): g for g, _, _ in pairs}.values():  # build the maps' fields
    first = next(p for p in pairs if p[0] is grid)
    plan(grid, first[1], first[2], PlanSettings(seed=1, inflation_radius=0.22))
print("ready", flush=True)
for line in sys.stdin:
    index, seed = map(int, line.split())
    grid, start, goal = pairs[index]
    searching[0] = 0.0
    used = time.thread_time()
    result = plan(grid, start, goal, PlanSettings(seed=seed, inflation_radius=0.22))
    row = [time.thread_time() - used, searching[0], bool(result.feasible)]
    row += [result.cost["total"], result.cost["length"], float(result.max_curvature)]
    print(json.dumps(row), flush=True)
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkouts", nargs="*", type=Path, default=[HERE])
    parser.add_argument("--maps", default="100by100_10,100by100_15")
    parser.add_argument("--pairs", type=int, default=20, help="pairs per map")
    parser.add_argument("--seeds", default="1,2")
    args = parser.parse_args()
    bench = str(HERE / "bench")
    workers = []
    for checkout in args.checkouts:
        worker = subprocess.Popen(
            [sys.executable, "-c", WORKER, bench, args.maps, str(args.pairs)],
            cwd=checkout,
            env={"PYTHONPATH": str(checkout.resolve()), "PATH": "/usr/bin:/bin"},
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        assert worker.stdin and worker.stdout and worker.stdout.readline().strip() == "ready"
        workers.append(worker)
    count = args.pairs * len(args.maps.split(","))
    rows: list[list[list]] = [[] for _ in workers]
    for turn, (seed, index) in enumerate(
        (int(s), i) for s in args.seeds.split(",") for i in range(count)
    ):
        order = list(range(len(workers)))
        for k in order if turn % 2 == 0 else order[::-1]:
            stdin, stdout = workers[k].stdin, workers[k].stdout
            assert stdin and stdout
            stdin.write(f"{index} {seed}\n")
            stdin.flush()
            rows[k].append(json.loads(stdout.readline()))
    for worker in workers:
        assert worker.stdin
        worker.stdin.close()
        worker.wait()
    print(f"{len(rows[0])} plans per checkout (maps {args.maps}, seeds {args.seeds}), CPU time")
    print("| checkout | plan median | search median | plan sum | search sum | feasible |")
    print("|---|---|---|---|---|---|")
    for checkout, plans in zip(args.checkouts, rows, strict=True):
        plan_cpu, search_cpu = [p[0] for p in plans], [p[1] for p in plans]
        print(
            f"| {checkout} | {statistics.median(plan_cpu) * 1e3:.1f} ms "
            f"| {statistics.median(search_cpu) * 1e3:.1f} ms | {sum(plan_cpu):.2f} s "
            f"| {sum(search_cpu):.2f} s | {sum(p[2] for p in plans)}/{len(plans)} |"
        )
    print("\nper-pair ratios to the first checkout (median; J, length, max |kappa|: quartiles)")
    for checkout, plans in zip(args.checkouts[1:], rows[1:], strict=True):
        paired = list(zip(rows[0], plans, strict=True))
        both = [(a, b) for a, b in paired if a[2] and b[2]]
        cells = [
            f"plan {statistics.median(b[0] / a[0] for a, b in paired):.3f}",
            f"search {statistics.median(b[1] / a[1] for a, b in paired):.3f}",
        ]
        for column, name in ((3, "J"), (4, "length"), (5, "max |kappa|")):
            logs = sorted(math.log(b[column] / a[column]) for a, b in both)
            quartiles = (math.exp(logs[len(logs) // 4]), math.exp(logs[3 * len(logs) // 4]))
            cells.append(
                f"{name} {math.exp(statistics.median(logs)):.4f} "
                f"({quartiles[0]:.3f}-{quartiles[1]:.3f})"
            )
        print(f"{checkout}: " + ", ".join(cells))


if __name__ == "__main__":
    main()
