"""Grid routes alone: how long, how clear, how fast, against the shortest taut route.

For every start/goal pair (drawn as Nav2's planner benchmark draws them, as in
``real_maps.py``) on Nav2's maps (the built-in ones) and on the maps of ``synthetic_maps.py``,
with the robot radius 0.22 m: the route the planner seeds its curves with (:func:`route` on
the map inflated by the radius, with the planner's default margin) against the shortest taut
route (exact A* with every free cell costing the same, pulled taut on the same grid). Per map
set: the median and largest ratio of the taut polyline's length to the shortest's; the
clearance of the polyline beyond the robot radius (its 10th percentile and its minimum over
samples every quarter cell, medians over the pairs); and the route's median CPU time (the
first route on a map builds its fields and is left out; it is printed apart).

The script uses only the planner's public route functions, so the same file measures another
version of the code: ``PYTHONPATH=<a worktree of main> python bench/routes.py``.

Run: python bench/routes.py [--pairs 10] [--synthetic 2] [--json rows.json]
"""

from __future__ import annotations

import argparse
import itertools
import json
import random
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from real_maps import REAL_MAPS, nav2_pairs, shipped
from synthetic_maps import make_maps

from planner_core.maps.clearance import point_clearances
from planner_core.maps.grid import GridMap
from planner_core.maps.route import grid_path, route, shortcut_polyline
from planner_core.planning import PlanSettings


def shortest_taut(grid: GridMap, start: np.ndarray, goal: np.ndarray) -> float:
    """Length of the shortest 8-connected cell path, pulled taut (map units)."""
    cells = grid_path(grid, int(grid.cell_of(*start)), int(grid.cell_of(*goal)))
    rows, cols = np.divmod(np.asarray(cells), grid.width)
    x0, y0 = grid.origin
    centres = np.stack([x0 + (cols + 0.5) * grid.cell_size, y0 + (rows + 0.5) * grid.cell_size], -1)
    centres[0], centres[-1] = start, goal
    return float(np.linalg.norm(np.diff(shortcut_polyline(grid, centres), axis=0), axis=1).sum())


def measure(grid: GridMap, pairs: list[tuple], radius: float) -> list[dict]:
    planning = grid.inflate(radius)
    margin = PlanSettings(inflation_radius=radius).route_margin_for(planning)
    rows = []
    for index, (a, b) in enumerate(pairs):
        start, goal = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        cpu = time.process_time()
        found = route(planning, start, goal, margin)
        cpu = time.process_time() - cpu
        polyline = found.polyline
        length = float(np.linalg.norm(np.diff(polyline, axis=0), axis=1).sum())
        step = 0.25 * grid.cell_size
        samples = np.concatenate(
            [
                np.linspace(p, q, max(2, int(np.linalg.norm(q - p) / step)))
                for p, q in itertools.pairwise(polyline)
            ]
        )
        clearance = point_clearances(planning, samples)
        rows.append(
            {
                "first": index == 0,
                "ratio": length / shortest_taut(planning, start, goal),
                "length": length,
                "clearance_p10": float(np.quantile(clearance, 0.1)),
                "clearance_min": float(clearance.min()),
                "vertices": len(polyline),
                "cpu": cpu,
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pairs", type=int, default=10, help="pairs per Nav2 map")
    parser.add_argument("--synthetic", type=int, default=2, help="maps per synthetic family")
    parser.add_argument("--synthetic-pairs", type=int, default=10)
    parser.add_argument("--radius", type=float, default=0.22)
    parser.add_argument("--json", default="", help="write every row here")
    args = parser.parse_args()
    rng = random.Random(33)
    sets: dict[str, list[dict]] = {}
    readme = ((-1.6, -0.55), (1.6, 0.55))  # the README's tb3_sandbox example
    for name in REAL_MAPS:
        grid, _ = shipped(name)
        pairs = nav2_pairs(grid, args.pairs, args.radius, rng)
        if name == "tb3_sandbox":
            pairs = [readme, *pairs]
        sets[name] = measure(grid, pairs, args.radius)
    folder = Path(tempfile.mkdtemp(prefix="routes-"))
    for name, (_, grid) in make_maps(folder, args.synthetic).items():
        pairs = nav2_pairs(grid, args.synthetic_pairs, args.radius, rng, buffer=10)
        family = f"synthetic {name.rsplit('_', 1)[0]}"
        sets.setdefault(family, []).extend(measure(grid, pairs, args.radius))
    print(f"robot radius {args.radius} m; clearance beyond the radius, m")
    print(
        "| map set | pairs | length / shortest taut: median, max | clearance p10 | "
        "clearance min | vertices | median CPU | first route |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name, rows in sets.items():
        warm = [r for r in rows if not r["first"]]
        first = [r["cpu"] for r in rows if r["first"]]

        def median(key: str, rows: list[dict] = rows) -> float:
            return statistics.median(r[key] for r in rows)

        print(
            f"| {name} | {len(rows)} | {median('ratio'):.3f}, "
            f"{max(r['ratio'] for r in rows):.3f} | {median('clearance_p10'):.3f} "
            f"| {median('clearance_min'):.3f} | {median('vertices'):.0f} "
            f"| {statistics.median(r['cpu'] for r in warm) * 1e3:.1f} ms "
            f"| {statistics.median(first) * 1e3:.0f} ms |"
        )
    readme_row = sets["tb3_sandbox"][0]
    print(
        f"README example (tb3_sandbox, -1.6,-0.55 -> 1.6,0.55): route {readme_row['length']:.2f} m"
        f", {readme_row['ratio']:.3f} x the shortest taut route"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(sets, indent=1))


if __name__ == "__main__":
    main()
