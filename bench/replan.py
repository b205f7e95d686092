"""A robot driving along its planned path on a real map, replanning every period to the goal.

The robot starts on a Nav2-style start/goal pair (``bench/real_maps.py``: ``random.seed(33)``,
robot radius 0.22 m) with a fresh plan, then moves ``speed * period`` of arc length along its
current path (0.5 m/s x 0.05 s = 2.5 cm by default, Nav2's 20 Hz planner rate) and asks again
from where it stands: its position, heading and the path's curvature there, with a tracking
error (``--noise``: a lateral offset of that standard deviation in metres, drawn again where
it would put the robot inside the inflated obstacles, and a heading error of
``--heading-noise`` radians) unless it is 0. Each step it runs

* the **replan**: ``planner_core.replan`` continuing its current path, and
* a **fresh plan** from the same pose (the same heading and curvature held), timed in the
  same run,

and drives on along the replan. Reported per map: p50/p95 of both times and their ratio, the
feasible share of each (the planner's exact verdict; every ``--check-every``-th replan is also
written as the API's plan result and checked by ``tools/check_path.py``), replans
infeasible where the fresh plan was feasible, and how much the path changes between
consecutive answers of each: the largest lateral jump, the Hausdorff distance between the
new path and the previous one's part from the robot on.

Run: python bench/replan.py [--maps tb3_sandbox,100by100_10] [--pairs 4] [--max-steps 400]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import statistics
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from real_maps import check as check_file
from real_maps import nav2_pairs, shipped
from scipy.spatial import cKDTree

from planner_core import contract
from planner_core.geometry.poses import Pose
from planner_core.maps.grid import GridMap
from planner_core.planning import PlanResult, PlanSettings, plan, replan


@dataclass
class Run:
    """One pair driven to its goal: per-step times, verdicts and path jumps."""

    name: str
    replan_s: list[float] = field(default_factory=list)
    fresh_s: list[float] = field(default_factory=list)
    replan_ok: list[bool] = field(default_factory=list)
    fresh_ok: list[bool] = field(default_factory=list)
    continued: list[bool] = field(default_factory=list)
    replan_jump: list[float] = field(default_factory=list)
    fresh_jump: list[float] = field(default_factory=list)
    checked: list[bool] = field(default_factory=list)
    trajectory: list[tuple[float, float]] = field(default_factory=list)
    snapshots: list[PlanResult] = field(default_factory=list)


def robot_pose(
    result: PlanResult,
    travel: float,
    free: GridMap,
    rng: np.random.Generator,
    args: argparse.Namespace,
) -> Pose:
    """Where the robot is after ``travel`` along ``result``'s curve, with tracking error (an
    offset that would put it inside the inflated map ``free`` is drawn again)."""
    t = float(np.interp(travel, result.s, result.t))
    curve = result.curve.encoding()
    points = result.control_points
    point, first, second = (curve.evaluate(points, [t], k)[0] for k in (0, 1, 2))
    heading = math.atan2(first[1], first[0])
    kappa = float((first[0] * second[1] - first[1] * second[0]) / np.hypot(*first) ** 3)
    normal = np.array([-math.sin(heading), math.cos(heading)])
    where = point
    for _ in range(20):
        offset = rng.normal(0.0, args.noise) if args.noise > 0 else 0.0
        if free.points_feasible((point + offset * normal)[None])[0]:
            where = point + offset * normal
            break
    turn = rng.normal(0.0, args.heading_noise) if args.heading_noise > 0 else 0.0
    return Pose(float(where[0]), float(where[1]), heading + turn, kappa)


def _path(result: PlanResult) -> np.ndarray:
    return np.stack([result.x, result.y], axis=-1)


def _projection(points: np.ndarray, polyline: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each point's nearest point on a polyline (the two segments around the nearest vertex)
    and the index of that segment's first vertex."""
    _, nearest = cKDTree(polyline).query(points)
    best = np.full(len(points), np.inf)
    foot = np.empty_like(points)
    segment = np.zeros(len(points), dtype=np.int64)
    for shift in (-1, 0):
        first = np.clip(nearest + shift, 0, len(polyline) - 2)
        a, b = polyline[first], polyline[first + 1]
        leg = b - a
        length = np.maximum(np.einsum("ij,ij->i", leg, leg), 1e-300)
        along = np.clip(np.einsum("ij,ij->i", points - a, leg) / length, 0.0, 1.0)
        here = a + along[:, None] * leg
        distance = np.linalg.norm(points - here, axis=1)
        closer = distance < best
        best[closer], foot[closer], segment[closer] = distance[closer], here[closer], first[closer]
    return foot, segment


def polyline_distance(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance from each point to a polyline."""
    foot, _ = _projection(points, polyline)
    return np.asarray(np.linalg.norm(points - foot, axis=1))


def jump(previous: PlanResult, new: PlanResult) -> float:
    """Hausdorff distance between ``new`` and ``previous``'s part from the point nearest
    ``new``'s start on (both as their dense sample polylines)."""
    old, fresh = _path(previous), _path(new)
    foot, segment = _projection(fresh[:1], old)
    remaining = np.vstack([foot, old[int(segment[0]) + 1 :]])
    if len(remaining) < 2:
        return 0.0
    there = float(polyline_distance(fresh, remaining).max())
    back = float(polyline_distance(remaining, fresh).max())
    return max(there, back)


def check(yaml: Path, result: PlanResult, radius: float, folder: Path, tag: str) -> bool:
    """``tools/check_path.py`` on the API's plan result of ``result``."""
    target = folder / f"{tag}.json"
    target.write_text(json.dumps(contract.PlanResult.from_plan(result).model_dump(mode="json")))
    return bool(check_file(yaml, target, radius)["ok"])


def drive(
    name: str,
    grid: GridMap,
    yaml: Path,
    start: tuple[float, float],
    goal: tuple[float, float],
    args: argparse.Namespace,
    folder: Path,
) -> Run:
    """Drive from ``start`` to ``goal`` replanning every step; see the module docstring."""
    settings = PlanSettings(
        seed=1,
        inflation_radius=args.radius,
        replan_iterations=args.replan_iterations,
    )
    rng = np.random.default_rng(7)
    free = grid.inflate(args.radius)
    step = args.speed * args.period
    current = plan(grid, start, goal, settings)
    previous_fresh: PlanResult | None = None
    run = Run(name)
    run.trajectory.append(start)
    run.snapshots.append(current)
    for index in range(args.max_steps):
        if current.s[-1] <= step + args.stop_distance:
            break
        pose = robot_pose(current, step, free, rng, args)
        run.trajectory.append(pose.xy)
        seeded = replace(settings, seed=index + 2)
        began = time.perf_counter()
        answer = replan(grid, current, pose, seeded, goal)
        run.replan_s.append(time.perf_counter() - began)
        held = replace(seeded, start_heading=pose.heading, start_curvature=pose.curvature)
        began = time.perf_counter()
        fresh = plan(grid, pose.xy, goal, held)
        run.fresh_s.append(time.perf_counter() - began)
        run.replan_ok.append(answer.feasible and answer.status == "succeeded")
        run.fresh_ok.append(fresh.feasible and fresh.status == "succeeded")
        run.continued.append(answer.continued)
        run.replan_jump.append(jump(current, answer))
        if previous_fresh is not None:
            run.fresh_jump.append(jump(previous_fresh, fresh))
        previous_fresh = fresh
        if args.check_every and index % args.check_every == 0:
            tag = f"{name.replace('/', '_')}-{index}"
            run.checked.append(check(yaml, answer, args.radius, folder, tag))
        if index % args.snapshot_every == 0:
            run.snapshots.append(answer)
        current = answer
    return run


def percentile(values: list[float], share: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, math.ceil(share * len(ordered)) - 1)]


def summary(runs: list[Run]) -> dict[str, float]:
    replans = [v for r in runs for v in r.replan_s]
    fresh = [v for r in runs for v in r.fresh_s]
    ok_r = [v for r in runs for v in r.replan_ok]
    ok_f = [v for r in runs for v in r.fresh_ok]
    worse = sum(
        f and not r for run in runs for r, f in zip(run.replan_ok, run.fresh_ok, strict=True)
    )
    jumps_r = [v for r in runs for v in r.replan_jump]
    jumps_f = [v for r in runs for v in r.fresh_jump]
    checked = [v for r in runs for v in r.checked]
    ratios = [a / b for r in runs for a, b in zip(r.replan_s, r.fresh_s, strict=True)]
    return {
        "steps": len(replans),
        "replan_p50_ms": 1e3 * statistics.median(replans),
        "replan_p95_ms": 1e3 * percentile(replans, 0.95),
        "fresh_p50_ms": 1e3 * statistics.median(fresh),
        "fresh_p95_ms": 1e3 * percentile(fresh, 0.95),
        "p95_ratio": percentile(replans, 0.95) / percentile(fresh, 0.95),
        "median_step_ratio": statistics.median(ratios),
        "replan_feasible": sum(ok_r) / len(ok_r),
        "fresh_feasible": sum(ok_f) / len(ok_f),
        "replan_worse": worse,
        "continued": sum(v for r in runs for v in r.continued) / len(replans),
        "replan_jump_p50_m": statistics.median(jumps_r),
        "replan_jump_max_m": max(jumps_r),
        "fresh_jump_p50_m": statistics.median(jumps_f) if jumps_f else math.nan,
        "fresh_jump_max_m": max(jumps_f) if jumps_f else math.nan,
        "checked": len(checked),
        "checked_ok": sum(checked),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maps", default="tb3_sandbox")
    parser.add_argument("--pairs", type=int, default=4)
    parser.add_argument("--speed", type=float, default=0.5, help="m/s")
    parser.add_argument("--period", type=float, default=0.05, help="s between replans")
    parser.add_argument("--noise", type=float, default=0.01, help="lateral tracking error, m")
    parser.add_argument("--heading-noise", type=float, default=0.02, help="heading error, rad")
    parser.add_argument("--radius", type=float, default=0.22)
    parser.add_argument("--replan-iterations", type=int, default=PlanSettings.replan_iterations)
    parser.add_argument("--max-steps", type=int, default=400, help="per pair")
    parser.add_argument("--stop-distance", type=float, default=0.1, help="m before the goal")
    parser.add_argument("--check-every", type=int, default=10, help="check_path.py every k")
    parser.add_argument("--snapshot-every", type=int, default=25)
    parser.add_argument("--json", default="", help="write the summary and every run here")
    parser.add_argument("--plot", default="", help="a figure of the first pair's drive")
    args = parser.parse_args()
    rng = random.Random(33)
    folder = Path(tempfile.mkdtemp(prefix="replan-"))
    report: dict[str, object] = {"settings": vars(args), "maps": {}}
    print(
        f"speed {args.speed} m/s, a replan every {args.period} s "
        f"({1e3 * args.speed * args.period:.0f} mm), tracking noise {args.noise} m / "
        f"{args.heading_noise} rad, robot radius {args.radius} m, "
        f"replan_iterations {args.replan_iterations}, load average {os.getloadavg()[0]:.1f}"
    )
    print(
        "| map | steps | replan p50 / p95 | fresh p50 / p95 | p95 ratio | median step ratio "
        "| feasible replan / fresh | replan infeasible where fresh feasible | continued "
        "| jump replan p50 / max | jump fresh p50 / max | check_path.py |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    first_run: tuple[GridMap, Run] | None = None
    for name in [m for m in args.maps.split(",") if m]:
        grid, yaml = shipped(name)
        runs = []
        for index, (start, goal) in enumerate(nav2_pairs(grid, args.pairs, args.radius, rng)):
            runs.append(drive(f"{name}/{index}", grid, yaml, start, goal, args, folder))
            if first_run is None:
                first_run = (grid, runs[-1])
        s = summary(runs)
        report["maps"][name] = {  # type: ignore[index]
            "summary": s,
            "runs": [{k: v for k, v in vars(r).items() if k not in ("snapshots",)} for r in runs],
        }
        print(
            f"| {name} | {s['steps']} | {s['replan_p50_ms']:.1f} / {s['replan_p95_ms']:.1f} ms "
            f"| {s['fresh_p50_ms']:.0f} / {s['fresh_p95_ms']:.0f} ms | {s['p95_ratio']:.3f} "
            f"| {s['median_step_ratio']:.3f} | {100 * s['replan_feasible']:.1f} % / "
            f"{100 * s['fresh_feasible']:.1f} % | {s['replan_worse']} | "
            f"{100 * s['continued']:.1f} % | {1e3 * s['replan_jump_p50_m']:.2f} / "
            f"{1e3 * s['replan_jump_max_m']:.1f} mm | {1e3 * s['fresh_jump_p50_m']:.1f} / "
            f"{1e3 * s['fresh_jump_max_m']:.0f} mm | {s['checked_ok']}/{s['checked']} ok |"
        )
    print(f"load average at the end {os.getloadavg()[0]:.1f}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1, default=float))
    if args.plot and first_run is not None:
        from planner_core.plots import plot_replanning

        grid, run = first_run
        title = (
            f"{run.name}: {args.speed} m/s, a replan every {args.period} s, tracking error "
            f"{100 * args.noise:g} cm / {args.heading_noise:g} rad"
        )
        plot_replanning(
            grid,
            np.array(run.trajectory),
            run.snapshots,
            run.replan_s,
            run.fresh_s,
            args.plot,
            title,
            args.radius,
        )
        print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
