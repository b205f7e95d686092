"""Evaluations per second of the batched path cost against a one-particle-at-a-time loop.

S = 50 particles, degree n = 6 (7 control points), M = 1000 samples, on paper_fig3.
Run: python bench/bench_cost.py
"""

from __future__ import annotations

import numpy as np
from _timing import median_seconds

from planner_core.maps import BUILTIN_MAPS
from planner_core.planning.cost import PathCost


def main() -> None:
    grid = BUILTIN_MAPS["paper_fig3"].grid
    swarm = np.random.default_rng(0).uniform(0, 160, (50, 7, 2))
    swarm[:, 0], swarm[:, -1] = (5, 5), (155, 155)
    for clearance in (0.0, 0.5):
        cost = PathCost(grid, 6, 1000, clearance=clearance)
        batched = median_seconds(lambda cost=cost: cost(swarm), 200, warmup=5)
        looped = median_seconds(lambda cost=cost: [cost(p[None]) for p in swarm], 30, warmup=2)
        assert np.allclose(cost(swarm), [cost(p[None])[0] for p in swarm])
        print(
            f"clearance={clearance}: batched {batched * 1e3:.2f} ms/swarm = "
            f"{50 / batched:,.0f} evaluations/s; one at a time {looped * 1e3:.2f} ms/swarm = "
            f"{50 / looped:,.0f} evaluations/s; speed-up {looped / batched:.1f}x (medians)"
        )


if __name__ == "__main__":
    main()
