"""The batched search cost: the single Bezier curve's dense product, the composite curve's
banded one.

1. S = 50 particles of the paper's curve (7 control points, 1000 samples) on paper_fig3:
   the batched cost against a loop over the particles.
2. S = 50 composite curves along the grid route of the first three of ``real_maps.py``'s
   pairs on the 100by100_10 map at the
   search's settings (float32, one sample per 2.5 cells, the clearance of 5 % of a cell,
   the composite method's integral terms), K control points spread along the route: the
   banded product (``SampledCurve.banded``) against the dense one, and float64 against
   float32 (CPU time, medians of 200 calls, BLAS single-threaded as in ``plan()``).

Run: python bench/bench_cost.py
"""

from __future__ import annotations

import math
import random
import time

import numpy as np
from _timing import median_seconds
from real_maps import nav2_pairs
from threadpoolctl import threadpool_limits

from planner_core.geometry.curves import BezierCurve, CompositeCurve, SampledCurve
from planner_core.geometry.polyline import arc_lengths, points_along
from planner_core.maps import BUILTIN_MAPS
from planner_core.maps.route import route
from planner_core.planning.cost import CostWeights, PathCost
from planner_core.planning.methods.composite import BENDING, CURVATURE_VARIATION
from planner_core.planning.settings import PlanSettings

PAIRS = 3
CONTROL_POINTS = (25, 53, 100)


class DenseSampled(SampledCurve):
    """The same samples without the banded blocks: the cost takes the dense product."""

    @property
    def banded(self) -> None:
        return None


def cpu_seconds(cost: PathCost, swarm: np.ndarray) -> float:
    """Median CPU time of one call of ``cost`` on ``swarm`` (200 calls)."""
    return median_seconds(lambda: cost(swarm), 200, warmup=5, clock=time.thread_time)


def bezier() -> None:
    grid = BUILTIN_MAPS["paper_fig3"].grid
    curve = BezierCurve((5, 5), (155, 155), 5, np.zeros((10, 2))).sampled(1000)
    swarm = np.random.default_rng(0).uniform(0, 160, (50, 7, 2))
    swarm[:, 0], swarm[:, -1] = (5, 5), (155, 155)
    for clearance in (0.0, 0.5):
        cost = PathCost(grid, curve, clearance=clearance)
        batched = median_seconds(lambda cost=cost: cost(swarm), 200, warmup=5)
        looped = median_seconds(lambda cost=cost: [cost(p[None]) for p in swarm], 30, warmup=2)
        assert np.allclose(cost(swarm), [cost(p[None])[0] for p in swarm])
        print(
            f"bezier, clearance={clearance}: batched {batched * 1e3:.2f} ms/swarm, one at a "
            f"time {looped * 1e3:.2f} ms/swarm, speed-up {looped / batched:.1f}x (medians)"
        )


def composite() -> None:
    raw = BUILTIN_MAPS["100by100_10"].grid
    grid = raw.inflate(0.22)
    settings = PlanSettings(inflation_radius=0.22)
    weights = CostWeights(bending=BENDING, curvature_variation=CURVATURE_VARIATION)
    rng = np.random.default_rng(1)
    print("| route | K | M | dense f32 | banded f32 | ratio | banded f64 | f64 / f32 |")
    print("|---|---|---|---|---|---|---|---|")
    for start, goal in nav2_pairs(raw, PAIRS, 0.22, random.Random(33)):
        polyline = route(grid, np.array(start), np.array(goal), 0.22).polyline
        length = float(arc_lengths(polyline)[-1])
        samples = min(2048, math.ceil(length / (2.5 * grid.cell_size)))
        for count in CONTROL_POINTS:
            polygon = points_along(polyline, np.linspace(0.0, length, count))
            encoding = CompositeCurve.through(polygon, np.zeros((2 * (count - 2), 2)))
            sampled = encoding.sampled(max(samples, 4 * (count - 5), 64))
            dense = DenseSampled(sampled.t, sampled.matrix, sampled.weights)
            swarm = polygon + rng.normal(0, 2 * grid.cell_size, (50, count, 2))
            swarm[:, [0, -1]] = polygon[[0, -1]]
            timings = []
            for curve, dtype in ((dense, np.float32), (sampled, np.float32), (sampled, np.float64)):
                cost = PathCost(grid, curve, weights, settings.clearance_for(grid), dtype=dtype)
                timings.append(cpu_seconds(cost, swarm))
            dense_32, banded_32, banded_64 = (t * 1e3 for t in timings)
            print(
                f"| {length:.1f} m | {count} | {sampled.samples} | {dense_32:.3f} ms "
                f"| {banded_32:.3f} ms | {dense_32 / banded_32:.2f}x | {banded_64:.3f} ms "
                f"| {banded_64 / banded_32:.2f}x |"
            )


def main() -> None:
    with threadpool_limits(1, "blas"):
        bezier()
        composite()


if __name__ == "__main__":
    main()
