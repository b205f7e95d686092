"""The smoothness refinement alone, timed on the long routes of the 2000 x 2000 Nav2 maps.

Plans ``--pairs`` Nav2-style pairs (as ``real_maps.py`` draws them) on each of the built-in
maps 100by100_10 and 100by100_15 with the default settings (robot radius 0.22 m, seed 1),
keeps the inputs of every refinement those plans run (``planner_core.planning.refine``), then
times :func:`~planner_core.planning.refine.refine` on each of them ``--runs`` times, one BLAS
thread as in a planning worker. Prints, per refinement, the curve's length, its control
points, the steps taken and the median time, then the median over all and over the curves
of 55-65 m (the issue's "60 m path").

Run: python bench/refine_time.py [--pairs 8] [--runs 5]
"""

from __future__ import annotations

import argparse
import random
import statistics
import time
from typing import Any

import numpy as np
from real_maps import nav2_pairs, shipped
from threadpoolctl import threadpool_limits

from planner_core.planning import PlanSettings, plan
from planner_core.planning import search as planner_search
from planner_core.planning.refine import refine

RADIUS = 0.22


def captured(pairs_per_map: int) -> list[tuple[tuple[Any, ...], dict[str, Any]]]:
    """The arguments of every refinement the plans run."""
    calls: list[tuple[tuple[Any, ...], dict[str, Any]]] = []

    def keep(*args: Any, **kwargs: Any) -> Any:
        calls.append((args, kwargs))
        return refine(*args, **kwargs)

    planner_search.refine = keep  # type: ignore[assignment]
    try:
        for name in ("100by100_10", "100by100_15"):
            grid, _ = shipped(name)
            settings = PlanSettings(seed=1, inflation_radius=RADIUS)
            for start, goal in nav2_pairs(grid, pairs_per_map, RADIUS, random.Random(33)):
                plan(grid, start, goal, settings)
    finally:
        planner_search.refine = refine
    return calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pairs", type=int, default=8, help="pairs per map")
    parser.add_argument("--runs", type=int, default=5, help="timed runs of each refinement")
    args = parser.parse_args()
    calls = captured(args.pairs)
    rows = []
    with threadpool_limits(1):
        for call_args, kwargs in calls:
            times = []
            for _ in range(args.runs):
                started = time.perf_counter()
                result = refine(*call_args, **kwargs)
                times.append(time.perf_counter() - started)
            encoding, positions = call_args[0], result.positions
            points = encoding.control_points(positions)
            t = np.linspace(0.0, 1.0, 4001)
            xy = encoding.basis(t, 0) @ points
            length = float(np.hypot(*np.diff(xy, axis=0).T).sum())
            rows.append((length, encoding.count, result.iterations, statistics.median(times)))
    print("| length (m) | control points | steps | refinement (ms) |")
    print("|---|---|---|---|")
    for length, count, steps, seconds in sorted(rows):
        print(f"| {length:.1f} | {count} | {steps} | {1e3 * seconds:.1f} |")
    every = [row[3] for row in rows]
    sixty = [row[3] for row in rows if 55.0 <= row[0] <= 65.0]
    print(f"\nmedian over {len(every)} refinements: {1e3 * statistics.median(every):.1f} ms")
    if sixty:
        print(f"median over the {len(sixty)} of 55-65 m: {1e3 * statistics.median(sixty):.1f} ms")


if __name__ == "__main__":
    main()
