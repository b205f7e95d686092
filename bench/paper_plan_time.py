"""The default paper-map plan's time, as ``pathplan plan --case I --seed 1`` reports it, for
this checkout and for other checkouts of the repository in the same run.

Each run is a fresh process: the CLI's first (cold) plan, whose time the CLI prints (it
includes building the map's fields and finding the BLAS thread pools), and then, in another
fresh process, the same plan repeated (warm: wall and CPU time). Runs alternate between the
checkouts so that a busy machine slows them alike; the table gives medians and minima over
the runs and the ratio of medians to the first checkout named (the baseline).

Run: python bench/paper_plan_time.py [--runs 15] [--warm 10] [CHECKOUT ...]
(a checkout is a directory holding ``planner_core``, e.g. ``git worktree add --detach
/tmp/old <commit>``; default: this one)
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
WARM = """
import json, os, sys, time
if os.path.isdir("planner_core/planning"):  # the layout of the checkout, not of another one
    from planner_core.planning import PlanSettings, plan
else:
    from planner_core.planner import PlanSettings, plan
if os.path.exists("planner_core/maps/builtin.py"):
    from planner_core.maps import BUILTIN_MAPS
elif os.path.exists("planner_core/maps/grid.py"):
    from planner_core.maps.grid import BUILTIN_MAPS
else:
    from planner_core.grid_map import BUILTIN_MAPS
here = os.path.abspath("planner_core")
loaded = [m.__file__ for n, m in sys.modules.items() if n.startswith("planner_core")]
assert all(f.startswith(here) for f in loaded if f), "planner_core loaded from elsewhere"
case = BUILTIN_MAPS["paper_fig3"]
start, goal = case.cases["I"]
plan(case.grid, start, goal, PlanSettings(seed=1))
wall, cpu = [], []
for _ in range(int(sys.argv[1])):
    began, used = time.perf_counter(), time.process_time()
    plan(case.grid, start, goal, PlanSettings(seed=1))
    wall.append(time.perf_counter() - began)
    cpu.append(time.process_time() - used)
print(json.dumps({"wall": wall, "cpu": cpu}))
"""


def cold(checkout: Path) -> float:
    """The plan time the CLI prints for its one plan (seconds)."""
    run = subprocess.run(
        [sys.executable, "-m", "planner_core.cli", "plan", "--case", "I", "--seed", "1"],
        cwd=checkout,
        env={"PYTHONPATH": str(checkout), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        check=False,
    )
    match = re.search(r"seed 1, (\d+) ms", run.stdout)
    if match is None:
        raise RuntimeError(f"{checkout}: no plan time in {run.stdout!r} {run.stderr[-500:]!r}")
    return int(match.group(1)) / 1e3


def warm(checkout: Path, repeats: int) -> tuple[float, float]:
    """Median wall and CPU time of the plan repeated in one process (seconds)."""
    run = subprocess.run(
        [sys.executable, "-c", WARM, str(repeats)],
        cwd=checkout,
        env={"PYTHONPATH": str(checkout), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        check=True,
    )
    times = json.loads(run.stdout.strip().splitlines()[-1])
    return statistics.median(times["wall"]), statistics.median(times["cpu"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkouts", nargs="*", type=Path, default=[HERE])
    parser.add_argument("--runs", type=int, default=15)
    parser.add_argument("--warm", type=int, default=10, help="plans per warm process")
    args = parser.parse_args()
    rows: dict[Path, dict[str, list[float]]] = {
        c: {"cold": [], "warm": [], "warm_cpu": []} for c in args.checkouts
    }
    for _ in range(args.runs):
        for checkout in args.checkouts:
            rows[checkout]["cold"].append(cold(checkout))
            wall, cpu = warm(checkout, args.warm)
            rows[checkout]["warm"].append(wall)
            rows[checkout]["warm_cpu"].append(cpu)
    base = rows[args.checkouts[0]]
    print(f"{args.runs} runs each, alternating; median (min) and ratio of medians to the first")
    print("| checkout | CLI's plan (cold) | warm plan | warm plan CPU |")
    print("|---|---|---|---|")
    for checkout, times in rows.items():
        cells = []
        for key in ("cold", "warm", "warm_cpu"):
            median = statistics.median(times[key])
            ratio = median / statistics.median(base[key])
            cells.append(f"{median * 1e3:.1f} ms ({min(times[key]) * 1e3:.1f}) {ratio:.2f}x")
        print(f"| {checkout} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
