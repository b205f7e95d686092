"""Paths from one robot pose on tb3_sandbox with three start headings: docs/poses.png.

The robot stands at a Nav2-style start (``bench/real_maps.py``'s first pair on tb3_sandbox,
robot radius 0.22 m), driving straight (start curvature 0), and faces the goal, east, or
away from the goal; the goal is reached heading south. Each path is drawn with its
``nav_msgs/Path`` poses (one per map cell) as arrows; the map inflated by the robot radius
is shaded.

Run: python bench/poses_figure.py [--out docs/poses.png]
"""

from __future__ import annotations

import argparse
import math
import random

from real_maps import nav2_pairs, shipped

from planner_core.planning import PlanSettings, plan
from planner_core.plots import plot_poses

RADIUS = 0.22
HEADINGS = (
    (-math.pi / 2, "facing the goal (-90 deg)"),
    (0.0, "facing east (0 deg)"),
    (math.pi / 2, "facing away (+90 deg)"),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="docs/poses.png")
    args = parser.parse_args()
    grid, _ = shipped("tb3_sandbox")
    start, goal = nav2_pairs(grid, 1, RADIUS, random.Random(33))[0]
    results, labels = [], []
    for heading, label in HEADINGS:
        settings = PlanSettings(
            seed=1,
            inflation_radius=RADIUS,
            start_heading=heading,
            start_curvature=0.0,
            goal_heading=-math.pi / 2,
        )
        result = plan(grid, start, goal, settings)
        print(
            f"{label}: {result.method}, {result.status}, length {result.cost['length']:.2f} m, "
            f"max |k| {result.max_curvature:.1f} 1/m, heading at the start "
            f"{result.heading[0]:.12f}, {len(result.poses)} poses, {result.elapsed_s:.2f} s"
        )
        results.append(result)
        labels.append(label)
    title = "tb3_sandbox: one start, three start headings (start curvature 0, goal heading -90 deg)"
    plot_poses(grid, results, labels, args.out, title, radius=RADIUS)
    print(f"plot: {args.out}")


if __name__ == "__main__":
    main()
