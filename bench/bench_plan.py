"""Median wall time of one default plan on paper_fig3, against pyswarms driving the same cost.

Default plan: S = 50, 100 iterations, 7 control points, improved PSO, case I. The pyswarms
baseline runs GlobalBestPSO (same swarm and iterations) over the same search cost, without
our initialisation, restarts or exact check, so it measures the optimiser loop only.
Run: python bench/bench_plan.py   (needs: pip install pyswarms)
"""

from __future__ import annotations

import logging
import time

import numpy as np
from _timing import median_seconds

from planner_core.maps import BUILTIN_MAPS
from planner_core.optimize import minimize
from planner_core.planning import PlanSettings, first_encoding, plan
from planner_core.planning.cost import PathCost

SEARCH_SAMPLES = 256  # the single Bezier curve's search samples (planner_core.planning.methods)


class SearchCost:
    """The default plan's first-attempt search cost (the single Bezier curve's encoding)."""

    def __init__(self, builtin_name: str, start: np.ndarray, goal: np.ndarray) -> None:
        grid = BUILTIN_MAPS[builtin_name].grid
        settings = PlanSettings(method="bezier")
        encoding = first_encoding(grid, start, goal, settings)
        assert encoding is not None
        self.encoding = encoding
        self.bounds = encoding.bounds
        self.cost = PathCost(
            grid,
            encoding.sampled(SEARCH_SAMPLES),
            settings.weights,
            settings.clearance_for(grid),
            settings.curvature_derivative,
            np.float32,
        )

    def __call__(self, positions: np.ndarray) -> np.ndarray:
        return self.cost(self.encoding.control_points(positions))


def main() -> None:
    logging.disable(logging.INFO)
    builtin = BUILTIN_MAPS["paper_fig3"]
    start, goal = (np.array(p, dtype=float) for p in builtin.cases["I"])
    seeds = iter(range(10**6))
    ours = median_seconds(
        lambda: plan(builtin.grid, start, goal, PlanSettings(seed=next(seeds))), 30
    )
    one_attempt = median_seconds(
        lambda: plan(builtin.grid, start, goal, PlanSettings(seed=next(seeds), max_attempts=1)), 30
    )
    problem = SearchCost("paper_fig3", start, goal)

    def search_only() -> None:
        minimize(problem, problem.bounds, swarm_size=50, iterations=100, seed=next(seeds))

    search = median_seconds(search_only, 30)

    def pyswarms_plan() -> None:
        import pyswarms as ps

        optimizer = ps.single.GlobalBestPSO(
            n_particles=50,
            dimensions=problem.encoding.dimension,
            options={"c1": 2.0, "c2": 2.0, "w": 0.7},
            bounds=(problem.bounds[:, 0], problem.bounds[:, 1]),
        )
        optimizer.optimize(problem, iters=100, verbose=False)

    baseline = median_seconds(pyswarms_plan, 15)
    started = time.perf_counter()
    feasible = sum(
        plan(builtin.grid, start, goal, PlanSettings(seed=s)).feasible for s in range(1, 21)
    )
    rows = [
        ("pyswarms GlobalBestPSO over our cost (search only)", baseline),
        ("our search only (improved PSO, same cost)", search),
        ("our default plan, one attempt", one_attempt),
        ("our default plan (restarts allowed)", ours),
    ]
    for label, seconds in rows:
        print(f"{label:52s} {seconds * 1e3:6.1f} ms ({seconds / baseline:.2f}x pyswarms)")
    print(f"feasible plans over seeds 1..20: {feasible}/20 ({time.perf_counter() - started:.1f} s)")
    print("medians of repeated runs")


if __name__ == "__main__":
    main()
