"""How smooth the returned paths are: the composite curve with and without its refinement, the
default ``auto``, the single Bezier curve and cubic segments, on the same pairs.

Maps: Nav2's ``tb3_sandbox``, ``100by100_10`` and ``100by100_15`` (the built-in maps, see
bench/real_maps.py), and maps made here so the numbers are not tuned to three maps: random
office floors (rooms off corridors, doors 1-1.4 m wide, furniture) and cluttered yards (random
discs and boxes, about 12 % of the yard), 0.05 m cells, written as map_server files. Start/goal
pairs are drawn as Nav2's planner benchmark draws them (bench/real_maps.py ``nav2_pairs``),
robot radius 0.22 m, planner seed 1.

Per variant and map set: the truly feasible share (our verdict confirmed by
``tools/check_path.py`` at the robot radius) and the false claims; over the truly feasible
results the medians of length, max |kappa|, total variation of kappa, bending energy, sign
changes, the plan's wall time and the refinement's (the time spent in
``planner_core.planning.refine.refine`` during the plan, all attempts); and the pairs whose
curvature changes sign more often than their taut grid route's turns do (``unneeded``, against
``turn_signs`` of the route the planner starts from). The variant ``auto, limit 2.5`` plans
with ``curvature_limit`` 2.5 1/m and counts the results within it.

Nav2's smoother-benchmark figures (navigation2 tools/smoother_benchmarking/process_data.py) on
each result's ``nav_msgs/Path`` poses (one every cell of arc length): path smoothness
``sum |p[i+1] - 2 p[i] + p[i-1]|`` x 100; the average turning radius, the radius of the circle
through three consecutive poses (process_data.py's ``arcCenter``: a reversed leg flipped at a
cusp, triples with ``|d1 x d2| < 1e-4`` skipped as straight); the average and the maximum cost
of the poses' cells in a Nav2-style inflated costmap of the raw map (254 blocked, 253 within
the inscribed radius 0.22 m, ``252 exp(-3 (d - 0.22))`` out to the inflation radius 0.55 m, 0
beyond: nav2_bringup's radii and cost_scaling_factor 3, cell-centre distances as Nav2's
inflation layer measures them). Each figure per path, then averaged over the paths as
process_data.py averages them. process_data.py indexes the costmap by ``pose / resolution``;
here the map's origin is subtracted first (its maps start at 0).

Then the comparator of bench/local_smoothing.py applied to every truly feasible result of the
refined composite, ``auto`` and the swarm-only composite: the median ratios ours / smoothed of
max |kappa|, total variation, bending energy and length (smoothed curves with a cusp or that
fail the check are counted apart, not compared; so are straight paths, max |kappa| below
``STRAIGHT_KAPPA``, whose ratios are of rounding-level curvature), and the share of resampled
sets of the pairs (bootstrap, seeded) in which both median ratios stay <= 1, how robust the
medians are to the draw. Finally the README's
example (tb3_sandbox, start -1.6,-0.55, goal 1.6,0.55, radius 0.22, seed 1) for the refined
composite and cubic segments.

With ``--synthetic N``, N maps of every family of ``synthetic_maps.py`` (corridors, rooms,
blobs, mazes, warehouses; pairs at least 10 cells apart, as ``real_maps.py`` draws them there)
are further map sets; ``--maps`` names the built-in maps to use (``""``: none).

Run: python bench/smoothness.py [--pairs 8] [--made 2] [--maps tb3_sandbox,...] [--synthetic 0]
[--json rows.json] [--figure out.png]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from local_smoothing import RawDistance, check_result, smooth_checked
from real_maps import load, nav2_pairs, shipped
from scipy import ndimage
from synthetic_maps import make_maps

from planner_core import contract
from planner_core.geometry.smoothness import smoothness, turn_signs
from planner_core.maps import GridMap
from planner_core.maps.route import route
from planner_core.planning import PlanResult, PlanSettings, plan
from planner_core.planning import search as planner_search

RADIUS = 0.22
CELL = 0.05
LIMIT = 2.5
INFLATION = 0.55
COST_SCALING = 3.0
REAL_MAPS = ("tb3_sandbox", "100by100_10", "100by100_15")
VARIANTS: dict[str, dict[str, Any]] = {
    "composite, swarm only": {"method": "composite", "refine_iterations": 0},
    "composite, refined": {"method": "composite"},
    "auto (default)": {},
    "bezier": {"method": "bezier"},
    "cubic_segments": {"method": "cubic_segments"},
    f"auto, limit {LIMIT}": {"curvature_limit": LIMIT},
}
COMPARED = ("composite, refined", "auto (default)", "composite, swarm only")
# a path whose max |kappa| is below this (a 1 km turning radius) is straight: the comparator's
# ratios of its rounding-level curvature are left out of the medians
BOOTSTRAP_DRAWS = 2000
STRAIGHT_KAPPA = 1e-3
FEASIBLE_KEYS = ("collision_free", "clearance_ok", "path_on_curve")
README_CASE = ((-1.6, -0.55), (1.6, 0.55))


class RefineTimer:
    """Wraps the planner's ``refine`` to add up the time a plan spends in it (installed by
    :func:`main` only, so importing this module changes nothing)."""

    def __init__(self) -> None:
        self.inner = planner_search.refine
        self.total = 0.0

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        started = time.perf_counter()
        try:
            return self.inner(*args, **kwargs)
        finally:
            self.total += time.perf_counter() - started


TIMER = RefineTimer()


def write_map(blocked: np.ndarray, folder: Path, name: str) -> Path:
    """A map_server YAML + PGM of a grid (row 0 at the bottom)."""
    pixels = np.where(blocked[::-1], 0, 254).astype(np.uint8)
    pgm = folder / f"{name}.pgm"
    height, width = blocked.shape
    pgm.write_bytes(f"P5\n{width} {height}\n255\n".encode() + pixels.tobytes())
    yaml = folder / f"{name}.yaml"
    yaml.write_text(
        f"image: {pgm.name}\nresolution: {CELL}\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return yaml


def office(rng: random.Random, width: int = 800, height: int = 600) -> np.ndarray:
    """Rooms off a corridor grid: walls 0.15 m thick, doors 1-1.4 m wide."""
    blocked = np.zeros((height, width), dtype=bool)
    blocked[:3], blocked[-3:], blocked[:, :3], blocked[:, -3:] = True, True, True, True
    xs = sorted(rng.sample(range(120, width - 120, 20), 3))
    ys = sorted(rng.sample(range(120, height - 120, 20), 2))
    for x in xs:
        blocked[:, x : x + 3] = True
        for lo, hi in zip([0, *ys], [*ys, height], strict=True):
            door = rng.randrange(lo + 30, max(lo + 31, hi - 50))
            blocked[door : door + rng.randrange(20, 28), x : x + 3] = False
    for y in ys:
        blocked[y : y + 3] = True
        for lo, hi in zip([0, *xs], [*xs, width], strict=True):
            door = rng.randrange(lo + 30, max(lo + 31, hi - 50))
            blocked[y : y + 3, door : door + rng.randrange(20, 28)] = False
    for _ in range(12):  # furniture
        r, c = rng.randrange(10, height - 40), rng.randrange(10, width - 40)
        blocked[r : r + rng.randrange(12, 30), c : c + rng.randrange(12, 30)] = True
    return blocked


def cluttered(rng: random.Random, size: int = 600) -> np.ndarray:
    """Random discs and boxes, 0.3-1.2 m across, about 12 % of the yard."""
    blocked = np.zeros((size, size), dtype=bool)
    rows, cols = np.indices(blocked.shape)
    while blocked.mean() < 0.12:
        r, c, k = rng.randrange(size), rng.randrange(size), rng.randrange(6, 24)
        if rng.random() < 0.5:
            blocked |= (rows - r) ** 2 + (cols - c) ** 2 < k * k
        else:
            blocked[r : r + k, c : c + rng.randrange(6, 24)] = True
    return blocked


def nav2_costmap(grid: GridMap) -> np.ndarray:
    """A Nav2-style inflated costmap of the raw map (module docstring)."""
    distance = ndimage.distance_transform_edt(~grid.blocked) * grid.cell_size
    inflated = 252.0 * np.exp(-COST_SCALING * (distance - RADIUS))
    cost = np.where(distance <= INFLATION, np.minimum(inflated, 252.0), 0.0)
    cost = np.where(distance <= RADIUS, 253.0, cost)
    return np.where(grid.blocked, 254.0, cost)


def nav2_figures(poses: np.ndarray, costmap: np.ndarray, grid: GridMap) -> dict[str, float]:
    """process_data.py's smoothness, average turning radius and path costs of poses (x, y)."""
    p = poses[:, :2]
    smooth_sum = float(np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=1).sum())
    d1, d2 = p[1:-1] - p[:-2], p[2:] - p[1:-1]
    unit = np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1)
    cusp = (d1 * d2).sum(axis=1) < -0.7 * unit
    d2 = np.where(cusp[:, None], -d2, d2)
    det = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    turning = np.abs(det) >= 1e-4
    # circumradius of (p0, p1, p0 + d1 + d2): |third side| / (2 sin of the angle at p1)
    chord = np.linalg.norm(d1 + d2, axis=1)
    radius = chord * unit / np.maximum(2 * np.abs(det), 1e-300)
    col = np.floor((p[:, 0] - grid.origin[0]) / grid.cell_size).astype(int)
    row = np.floor((p[:, 1] - grid.origin[1]) / grid.cell_size).astype(int)
    costs = costmap[np.clip(row, 0, grid.height - 1), np.clip(col, 0, grid.width - 1)]
    return {
        "nav2_smoothness": 100 * smooth_sum,
        "nav2_turning_radius": float(radius[turning].mean()) if turning.any() else math.nan,
        "nav2_average_cost": float(costs.mean()),
        "nav2_max_cost": float(costs.max()),
    }


def needed_sign_changes(grid: GridMap, start: tuple, goal: tuple) -> int:
    """The sign changes of the taut grid route's turns (what the route itself needs)."""
    planning = grid.inflate(RADIUS)
    margin = PlanSettings(inflation_radius=RADIUS).route_margin_for(planning)
    polyline = route(planning, np.asarray(start), np.asarray(goal), margin).polyline
    legs = np.diff(polyline, axis=0)
    return turn_signs(np.arctan2(legs[:, 1], legs[:, 0]))


def result_json(result: PlanResult) -> dict:
    return contract.PlanResult.from_plan(result).model_dump(mode="json")


def spline_of(result: PlanResult) -> tuple[np.ndarray, int]:
    """The knots and degree of a result's curve as one clamped spline."""
    if result.knots is not None:
        return np.asarray(result.knots), 5
    degree = len(result.control_points) - 1  # a single Bezier curve
    return np.concatenate([np.zeros(degree + 1), np.ones(degree + 1)]), degree


def compare(result: PlanResult, grid: GridMap, yaml: Path) -> dict[str, Any]:
    """The comparator's smoothing of a result and the ratios ours / smoothed."""
    knots, degree = spline_of(result)
    distance = RawDistance(grid.blocked, grid.cell_size, grid.origin)
    samples = max(4001, len(result.x))
    status, prof, barrier = smooth_checked(
        result.control_points, knots, degree, distance, RADIUS, yaml, samples
    )
    row: dict[str, Any] = {"smoothed": status, "barrier": barrier}
    if status != "ok":
        return row
    figures = smoothness(prof["s"], prof["curvature"], prof["dkds"])
    ours = result.smoothness
    row.update(
        ratio_kappa=ours.max_curvature / figures.max_curvature,
        ratio_variation=ours.curvature_variation / max(figures.curvature_variation, 1e-12),
        ratio_bending=ours.bending_energy / max(figures.bending_energy, 1e-12),
        ratio_length=result.cost["length"] / float(prof["s"][-1]),
        smoothed_sign_changes=figures.sign_changes,
        smoothed_profile=(prof["s"], prof["curvature"]),
    )
    return row


def measure(pair: tuple, label: str, overrides: dict, costmap: np.ndarray) -> tuple[dict, Any]:
    """One plan of a pair with a variant's settings: its row and its result."""
    set_name, index, yaml, grid, a, b, needed = pair
    settings = replace(PlanSettings(seed=1, inflation_radius=RADIUS), **overrides)
    TIMER.total = 0.0
    started = time.perf_counter()
    result = plan(grid, a, b, settings)
    elapsed = time.perf_counter() - started
    checked = check_result(yaml, result_json(result), RADIUS)
    row: dict[str, Any] = {
        "set": set_name,
        "pair": index,
        "variant": label,
        "claims": result.feasible,
        # truly feasible: the disc clear of the raw map along the curve the path lies on
        # (cubic segments are G1 by construction, so their curvature jumps are reported
        # apart, as ``continuous``)
        "ok": bool(result.feasible and all(checked[k] for k in FEASIBLE_KEYS)),
        "continuous": bool(checked["curvature_continuous"]),
        "time": elapsed,
        "refine_time": TIMER.total,
        "method": result.method,
        "within": result.within_curvature_limit,
        "needed": needed,
        "length": result.cost["length"],
        **result.smoothness.as_dict(),
        **nav2_figures(result.poses, costmap, grid),
    }
    if label in COMPARED and row["ok"]:
        row.update(compare(result, grid, yaml))
    return row, result


def draw_pairs(args: argparse.Namespace, folder: Path) -> list[tuple]:
    """(set, index, yaml, grid, start, goal, needed sign changes) for every pair."""
    rng = random.Random(33)
    maps: dict[str, list[tuple[Path, GridMap]]] = {}
    for name in filter(None, args.maps.split(",")):
        grid, yaml = shipped(name)
        maps[name] = [(yaml, grid)]
    made = random.Random(7)
    for kind, build in (("office", office), ("cluttered", cluttered)):
        maps[kind] = []
        for index in range(args.made):
            yaml = write_map(build(made), folder, f"{kind}_{index}")
            maps[kind].append((yaml, load(yaml)))
    for name, (yaml, grid) in make_maps(folder, args.synthetic).items():
        maps.setdefault(f"synthetic {name.rsplit('_', 1)[0]}", []).append((yaml, grid))
    pairs = []
    for set_name, entries in maps.items():
        if not entries:  # --made 0
            continue
        per_map = max(1, args.pairs // len(entries))
        # the made families' maps are small: pairs at least 10 cells apart, as real_maps.py
        buffer = 10 if set_name.startswith("synthetic") else 100
        for yaml, grid in entries:
            for a, b in nav2_pairs(grid, per_map, RADIUS, rng, buffer=buffer):
                index = len(pairs)
                pairs.append((set_name, index, yaml, grid, a, b, needed_sign_changes(grid, a, b)))
    return pairs


def median(values: list[float]) -> float:
    return statistics.median(values) if values else math.nan


def report(rows: list[dict], pairs: list) -> None:
    print(f"{len(pairs)} pairs on {len({id(p[3]) for p in pairs})} maps, radius {RADIUS} m")
    print(
        "| set | variant | truly feasible | false claims | length | max abs kappa "
        "| TV kappa | bending | sign changes | unneeded | plan time | refinement |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    sets = ["all", *dict.fromkeys(r["set"] for r in rows)]
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    for set_name in sets:
        for variant in variants:
            chosen = [r for r in rows if r["variant"] == variant and set_name in ("all", r["set"])]
            good = [r for r in chosen if r["ok"]]
            false = sum(r["claims"] and not r["ok"] for r in chosen)
            unneeded = sum(r["sign_changes"] > r["needed"] for r in good)
            print(
                f"| {set_name} | {variant} | {len(good)}/{len(chosen)} | {false} "
                f"| {median([r['length'] for r in good]):.3f} "
                f"| {median([r['max_curvature'] for r in good]):.3g} "
                f"| {median([r['curvature_variation'] for r in good]):.3g} "
                f"| {median([r['bending_energy'] for r in good]):.3g} "
                f"| {median([r['sign_changes'] for r in good]):.0f} | {unneeded}/{len(good)} "
                f"| {median([r['time'] for r in chosen]):.3f} s "
                f"| {1e3 * median([r['refine_time'] for r in chosen]):.1f} ms |"
            )
    for variant in variants:
        good = [r for r in rows if r["variant"] == variant and r["ok"]]
        print(
            f"{variant}: curvature continuous at the joints per the check "
            f"{sum(r['continuous'] for r in good)}/{len(good)}"
        )
    limited = [r for r in rows if r["variant"] == f"auto, limit {LIMIT}"]
    within = [r for r in limited if r["ok"] and r["within"]]
    if limited:
        print(
            f"\nwith curvature_limit {LIMIT}: {len(within)}/{len(limited)} truly feasible within it"
        )
    for r in limited:
        if not (r["ok"] and r["within"]):
            print(
                f"  pair {r['pair']} ({r['set']}): ok {r['ok']}, within {r['within']}, "
                f"max |kappa| {r['max_curvature']:.3f}, method {r['method']}"
            )
    report_nav2(rows)
    report_comparator(rows)


def report_nav2(rows: list[dict]) -> None:
    print("\nNav2 smoother-benchmark figures (averages over the truly feasible results)")
    print(
        "| variant | path smoothness (x100) | average turning radius (m), paths with a turn "
        "| average cost | max cost |"
    )
    print("|---|---|---|---|---|")
    for variant in dict.fromkeys(r["variant"] for r in rows):
        good = [r for r in rows if r["variant"] == variant and r["ok"]]
        radii = [r["nav2_turning_radius"] for r in good if math.isfinite(r["nav2_turning_radius"])]
        print(
            f"| {variant} | {np.mean([r['nav2_smoothness'] for r in good]):.2f} "
            f"| {np.mean(radii) if radii else math.nan:.2f}, {len(radii)}/{len(good)} "
            f"| {np.mean([r['nav2_average_cost'] for r in good]):.1f} "
            f"| {np.mean([r['nav2_max_cost'] for r in good]):.1f} |"
        )


def report_comparator(rows: list[dict]) -> None:
    print("\nAgainst the comparator (bench/local_smoothing.py) of each variant's own curves")
    print(
        "| variant | compared | straight, not in the ratios | cusp / check failed "
        "| median ratio max abs kappa | TV kappa "
        "| bending | length | unneeded sign changes | more sign changes than smoothed "
        "| stronger barrier | draws both medians <= 1 |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for variant in (v for v in COMPARED if any(r["variant"] == v for r in rows)):
        tried = [r for r in rows if r["variant"] == variant and "smoothed" in r]
        compared = [r for r in tried if r["smoothed"] == "ok"]
        # a straight path's curvature is rounding (1e-14 to 1e-6 1/m): its ratios are noise
        chosen = [r for r in compared if r["max_curvature"] >= STRAIGHT_KAPPA]
        straight = len(compared) - len(chosen)
        cusps = sum(r["smoothed"] == "cusp" for r in tried)
        failed = sum(r["smoothed"] == "check failed" for r in tried)
        unneeded = sum(r["sign_changes"] > r["needed"] for r in tried)
        more = sum(r["sign_changes"] > r["smoothed_sign_changes"] for r in chosen)
        stronger = sum(r["barrier"] > 10.0 for r in chosen)
        print(
            f"| {variant} | {len(compared)}/{len(tried)} | {straight} | {cusps} / {failed} "
            f"| {median([r['ratio_kappa'] for r in chosen]):.3f} "
            f"| {median([r['ratio_variation'] for r in chosen]):.3f} "
            f"| {median([r['ratio_bending'] for r in chosen]):.3f} "
            f"| {median([r['ratio_length'] for r in chosen]):.4f} "
            f"| {unneeded}/{len(tried)} | {more}/{len(chosen)} | {stronger} "
            f"| {passing_share(tried):.0%} |"
        )


def passing_share(tried: list[dict], draws: int = BOOTSTRAP_DRAWS) -> float:
    """The share of ``draws`` resampled sets of the pairs (with replacement, seeded) in which
    the median max |kappa| and TV ratios over the compared curved pairs are both <= 1: how
    far the medians above are from the bound on another draw of as many pairs (40 pairs read
    0.975 where 80 read 1.053, BENCHMARKS.md)."""
    rng = np.random.default_rng(0)
    ok = np.array(
        [r["smoothed"] == "ok" and r["max_curvature"] >= STRAIGHT_KAPPA for r in tried], bool
    )
    kappa = np.array([r.get("ratio_kappa", math.nan) for r in tried], float)
    variation = np.array([r.get("ratio_variation", math.nan) for r in tried], float)
    passed = 0
    for pick in rng.integers(0, len(tried), (draws, len(tried))):
        chosen = pick[ok[pick]]
        if chosen.size and max(np.median(kappa[chosen]), np.median(variation[chosen])) <= 1.0:
            passed += 1
    return passed / draws


def readme_example() -> None:
    """The README's tb3_sandbox example: the refined composite curve against cubic segments."""
    grid, yaml = shipped("tb3_sandbox")
    (a, b), needed = README_CASE, needed_sign_changes(grid, *README_CASE)
    print(
        f"\nREADME example, tb3_sandbox {a} -> {b}, radius {RADIUS}, seed 1 (route needs {needed})"
    )
    print("| method | truly feasible | length | max abs kappa | TV kappa | sign changes |")
    print("|---|---|---|---|---|---|")
    for method in ("composite", "cubic_segments", "auto"):
        settings = PlanSettings(seed=1, inflation_radius=RADIUS, method=method)
        result = plan(grid, a, b, settings)
        checked = check_result(yaml, result_json(result), RADIUS)
        ok = result.feasible and all(checked[k] for k in FEASIBLE_KEYS)
        figures = result.smoothness
        print(
            f"| {method} ({result.method}) | {ok} | {result.cost['length']:.3f} "
            f"| {figures.max_curvature:.3f} | {figures.curvature_variation:.3f} "
            f"| {figures.sign_changes} |"
        )


def figure(profiles: list[tuple], out: Path) -> None:
    """Curvature along the arc length before and after the refinement, for a few pairs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(profiles), 1, figsize=(8, 2.2 * len(profiles)), squeeze=False)
    for ax, (title, before, after, smoothed) in zip(axes[:, 0], profiles, strict=True):
        ax.plot(before.s, before.curvature, lw=0.8, color="tab:red", label="swarm only")
        ax.plot(after.s, after.curvature, lw=1.2, color="tab:blue", label="refined")
        if smoothed is not None:
            s, kappa = smoothed
            ax.plot(s, kappa, lw=0.8, ls="--", color="k", label="comparator on refined")
        ax.axhline(0.0, color="0.7", lw=0.5)
        ax.set_title(title, fontsize=9)
        ax.set_ylabel("kappa (1/m)")
    axes[0, 0].legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("arc length s (m)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pairs", type=int, default=8, help="pairs per map set")
    parser.add_argument("--made", type=int, default=2, help="made maps of each kind")
    parser.add_argument(
        "--maps", default=",".join(REAL_MAPS), help="the built-in maps (comma-separated)"
    )
    parser.add_argument(
        "--synthetic", type=int, default=0, help="maps per family of synthetic_maps.py"
    )
    parser.add_argument("--json", default="", help="write every row here")
    parser.add_argument("--figure", default="", help="draw curvature profiles here")
    parser.add_argument(
        "--variant",
        action="append",
        default=[],
        help="a variant to run (repeat for more; default: every one)",
    )
    args = parser.parse_args()
    variants = VARIANTS
    if args.variant:
        unknown = sorted(set(args.variant) - set(VARIANTS))
        if unknown:
            parser.error(f"unknown variants {unknown}; known: {sorted(VARIANTS)}")
        variants = {name: VARIANTS[name] for name in args.variant}
    planner_search.refine = TIMER  # type: ignore[assignment]  # the plans' refinement timed
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    folder = Path(tempfile.mkdtemp(prefix="smoothness-"))
    pairs = draw_pairs(args, folder)
    rows: list[dict] = []
    profiles: dict[str, tuple] = {}  # the first refined composite of each map set
    for pair in pairs:
        costmap = nav2_costmap(pair[3])
        results = {}
        for label, overrides in variants.items():
            row, results[label] = measure(pair, label, overrides, costmap)
            rows.append(row)
        before, after = results.get("composite, swarm only"), results.get(COMPARED[0])
        refined = next((r for r in rows[-len(variants) :] if r["variant"] == COMPARED[0]), None)
        if before and after and refined and refined["ok"] and pair[0] not in profiles:
            title = f"{pair[0]}, pair {pair[1]}: {after.cost['length']:.1f} m"
            profiles[pair[0]] = (title, before, after, refined.get("smoothed_profile"))
        print(f"pair {pair[1] + 1}/{len(pairs)} done", file=sys.stderr)
    report(rows, pairs)
    readme_example()
    print(f"load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if args.figure and profiles:
        figure(list(profiles.values()), Path(args.figure))
    if args.json:
        for row in rows:
            row.pop("smoothed_profile", None)
        Path(args.json).write_text(json.dumps(rows, indent=1, default=float))


if __name__ == "__main__":
    main()
