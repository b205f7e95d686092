"""Plans on real robot maps and random grids, every path re-checked independently.

Maps: Nav2's map_server maps shipped as built-in maps (``planner_core/maps/data``: tb3_sandbox
384 x 384, the planner benchmark fields 100by100_10 and 100by100_15, 2000 x 2000, all 0.05 m
cells; ``--cell-size S`` resamples them, merging or splitting cells), with ``--synthetic N``
N maps of each family of ``synthetic_maps.py`` (corridors, rooms, blobs, mazes, warehouses;
0.05 m cells; ``--speckle F`` blocks a share F of their cells at random, as scan noise), and
random 16 x 16 maps with 20 % of their cells blocked in the paper's units (10-unit cells).
Start/goal pairs are drawn as Nav2's planner benchmark draws them (its ``metrics.py``):
``random.seed(33)``, a random cell at least 100 cells (10 on the synthetic maps) from the
border whose costmap cost is below 210, a second one the same way more than 3 m from the
first, kept when both lie in one connected region of the map inflated by the robot radius
(on resampled maps the border kept is 5 m, as 100 cells of 0.05 m). The costmap cost is
Nav2's inflation law,
``252 exp(-3 (d - r))`` at distance ``d`` beyond the robot radius ``r``
(cost_scaling_factor 3.0, Nav2's default), so cost < 210 means ``d > r + 0.061 m``.

The table gives, per map set and method: the truly feasible share and the false claims;
the median and 95th-percentile wall time of a plan and its median CPU time, leaving out the
first plan on each map (it builds the map's fields), whose median is given apart; and, over
the truly feasible plans, the medians of the length divided by the shortest 8-connected cell
path's (exact A* on the map inflated by the robot radius), of the clearance (the distance
from the path to the nearest blocked cell of the map as given), of each plan's max |kappa|
and max |d kappa / ds|, and the largest jump of kappa and d kappa / ds at any joint
(composite curves).

Every result is written as the API's plan-result JSON and checked by
``tools/check_path.py MAP.yaml RESULT.json --radius R`` (the curve rebuilt from its control
points, sampled densely and checked against the raw map, read without this project's code).
"Truly feasible" means the planner says feasible and the check agrees; a "false claim" is a
feasible verdict the check rejects.

Run: python bench/real_maps.py [--pairs 20] [--random-maps 50] [--synthetic 0] [--speckle 0]
[--cell-size 0.05] [--methods auto,bezier,composite]
"""

from __future__ import annotations

import argparse
import json
import math
import random
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy import ndimage
from synthetic_maps import make_maps, write_map

from planner_core import contract
from planner_core.maps import BUILTIN_MAPS, GridMap, read_map_server_occupancy
from planner_core.maps.route import NoGridPathError, grid_path
from planner_core.planning import PlanSettings, plan

CHECKER = Path(__file__).resolve().parents[1] / "tools" / "check_path.py"
REAL_MAPS = ("tb3_sandbox", "100by100_10", "100by100_15")


@dataclass
class Pair:
    name: str
    yaml: Path
    start: tuple[float, float]
    goal: tuple[float, float]
    radius: float


def resampled(grid: GridMap, cell_size: float, folder: Path, name: str) -> tuple[GridMap, Path]:
    """``grid`` with cells of ``cell_size`` (a whole multiple or fraction of its own): cells
    merged ``k`` x ``k`` (blocked where one of them is) or split; and its map_server YAML."""
    ratio = cell_size / grid.cell_size
    factor = round(ratio if ratio >= 1 else 1 / ratio)
    assert math.isclose(factor, ratio if ratio >= 1 else 1 / ratio), "not a whole ratio"
    blocked = grid.blocked
    if ratio >= 1:
        height, width = (blocked.shape[0] // factor) * factor, (blocked.shape[1] // factor) * factor
        blocks = blocked[:height, :width].reshape(height // factor, factor, width // factor, factor)
        blocked = blocks.any(axis=(1, 3))
    else:
        blocked = np.kron(blocked, np.ones((factor, factor), dtype=bool))
    yaml = write_map(blocked, folder, name, cell_size, grid.origin)
    return GridMap(blocked, cell_size, origin=grid.origin), yaml


def load(yaml: Path) -> GridMap:
    """A map_server map as plans see it (unknown cells blocked)."""
    return read_map_server_occupancy(yaml).grid()


def shipped(name: str) -> tuple[GridMap, Path]:
    """A built-in ROS map's grid and its map_server YAML."""
    builtin = BUILTIN_MAPS[name]
    assert builtin.yaml is not None, f"{name} is not a map_server map"
    return builtin.grid, builtin.yaml


def nav2_pairs(
    grid: GridMap, count: int, radius: float, rng: random.Random, buffer: int = 100
) -> list[tuple]:
    """Start/goal pairs drawn the way Nav2's planner benchmark does (module docstring);
    ``buffer`` cells from the border (Nav2's ``side_buffer``)."""
    size = grid.cell_size
    distance = ndimage.distance_transform_edt(~grid.blocked) * size
    candidate = distance > radius + math.log(252 / 210) / 3.0
    candidate[:buffer], candidate[-buffer:] = False, False
    candidate[:, :buffer], candidate[:, -buffer:] = False, False
    cells = np.flatnonzero(candidate.reshape(-1))
    labels, _ = ndimage.label(~grid.inflate(radius).blocked, structure=np.ones((3, 3)))
    flat = labels.reshape(-1)
    pairs: list[tuple] = []
    while len(pairs) < count:
        first = cells[rng.randrange(cells.size)]
        second = cells[rng.randrange(cells.size)]
        a, b = grid.cell_center(int(first)), grid.cell_center(int(second))
        if math.dist(a, b) <= 3.0 or flat[first] == 0 or flat[first] != flat[second]:
            continue
        pairs.append((a, b))
    return pairs


def random_maps(count: int, pairs: int, rng: random.Random, folder: Path) -> list[Pair]:
    """16 x 16 maps with 20 % of the cells blocked (10-unit cells), as map_server files."""
    result = []
    for index in range(count):
        blocked = np.zeros(256, dtype=bool)
        blocked[rng.sample(range(256), 51)] = True
        grid = GridMap(blocked.reshape(16, 16), 10.0)
        labels, _ = ndimage.label(~grid.blocked)
        free = np.flatnonzero(~blocked)
        yaml = folder / f"random_{index}.yaml"
        pgm = folder / f"random_{index}.pgm"
        pixels = np.where(grid.blocked[::-1], 0, 254).astype(np.uint8)
        pgm.write_bytes(b"P5\n16 16\n255\n" + pixels.tobytes())
        yaml.write_text(
            f"image: {pgm.name}\nresolution: 10.0\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
            "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
        )
        drawn = 0
        while drawn < pairs:
            a, b = rng.sample(list(free), 2)
            pa, pb = grid.cell_center(int(a)), grid.cell_center(int(b))
            if labels.reshape(-1)[a] != labels.reshape(-1)[b] or math.dist(pa, pb) <= 30.0:
                continue
            result.append(Pair(f"random16/{index}", yaml, pa, pb, 0.0))
            drawn += 1
    return result


def shortest_grid_length(grid: GridMap, start: tuple, goal: tuple, radius: float) -> float:
    """Length of the shortest 8-connected cell path on the map inflated by the robot radius,
    between cell centres (exact A*, not the planner's weighted one); on the map inflated at
    the cells' centres where that has none (as the planner does)."""
    planning = grid.inflate(radius)
    try:
        cells = grid_path(planning, int(planning.cell_of(*start)), int(planning.cell_of(*goal)))
    except NoGridPathError:
        planning = grid.inflate_centres(radius)
        cells = grid_path(planning, int(planning.cell_of(*start)), int(planning.cell_of(*goal)))
    rows, cols = np.divmod(np.asarray(cells), grid.width)
    return float(np.hypot(np.diff(rows), np.diff(cols)).sum() * grid.cell_size)


def check(yaml: Path, result_json: Path, radius: float) -> dict:
    """``tools/check_path.py``'s verdict on a written plan result."""
    run = subprocess.run(
        [sys.executable, str(CHECKER), str(yaml), str(result_json), "--radius", str(radius)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    return json.loads(run.stdout)


def summarise(rows: list[dict]) -> dict:
    warm = [r for r in rows if not r["cold"]] or rows
    times = sorted(r["time"] for r in warm)
    cpu = sorted(r["cpu"] for r in warm)
    cold = [r["time"] for r in rows if r["cold"]]
    true = sum(r["claims"] and r["ok"] for r in rows)
    false = sum(r["claims"] and not r["ok"] for r in rows)
    feasible = [r for r in rows if r["claims"] and r["ok"]] or rows

    def median(key: str) -> float:
        return statistics.median(r[key] for r in feasible)

    return {
        "n": len(rows),
        "true": true,
        "false": false,
        "median_s": statistics.median(times),
        "p95_s": times[min(len(times) - 1, math.ceil(0.95 * len(times)) - 1)],
        "median_cpu": statistics.median(cpu),
        "cold_s": statistics.median(cold) if cold else math.nan,
        "clearance": median("clearance"),
        "length_ratio": median("ratio"),
        "kappa": median("kappa"),
        "dkappa_ds": median("dkappa_ds"),
        "jump_kappa": max(r["jump_kappa"] for r in rows),
        "jump_dkappa": max(r["jump_dkappa"] for r in rows),
        "composite": sum(r["method"] == "composite" for r in rows),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maps", default=",".join(REAL_MAPS))
    parser.add_argument("--pairs", type=int, default=20)
    parser.add_argument("--random-maps", type=int, default=50)
    parser.add_argument("--random-pairs", type=int, default=2)
    parser.add_argument(
        "--synthetic", type=int, default=0, help="maps per family of bench/synthetic_maps.py"
    )
    parser.add_argument("--synthetic-pairs", type=int, default=5)
    parser.add_argument(
        "--cell-size", type=float, default=None, help="the shipped maps resampled to this cell"
    )
    parser.add_argument(
        "--speckle", type=float, default=0.0, help="share of the made maps' cells blocked at random"
    )
    parser.add_argument("--methods", default="auto,bezier,composite")
    parser.add_argument("--radius", type=float, default=0.22)
    parser.add_argument("--seed", type=int, default=1, help="planner seed of every plan")
    parser.add_argument("--json", default="", help="write every row here")
    args = parser.parse_args()
    rng = random.Random(33)
    folder = Path(tempfile.mkdtemp(prefix="real-maps-"))
    sets: dict[str, list[Pair]] = {}
    grids: dict[Path, GridMap] = {}
    for name in [m for m in args.maps.split(",") if m]:
        grid, yaml = shipped(name)
        if args.cell_size is not None:
            grid, yaml = resampled(grid, args.cell_size, folder, name)
        grids[yaml] = grid
        buffer = round(5.0 / grid.cell_size)  # Nav2's 100 cells of 0.05 m
        drawn = nav2_pairs(grids[yaml], args.pairs, args.radius, rng, buffer=buffer)
        sets[name] = [Pair(name, yaml, a, b, args.radius) for a, b in drawn]
    made = make_maps(folder, args.synthetic, speckle=args.speckle) if args.synthetic else {}
    for name, (yaml, grid) in made.items():
        grids[yaml] = grid
        family = f"synthetic {name.rsplit('_', 1)[0]}"
        drawn = nav2_pairs(grid, args.synthetic_pairs, args.radius, rng, buffer=10)
        sets.setdefault(family, []).extend(Pair(name, yaml, a, b, args.radius) for a, b in drawn)
    if args.random_maps:
        sets["random 16x16"] = random_maps(args.random_maps, args.random_pairs, rng, folder)
        for pair in sets["random 16x16"]:
            grids.setdefault(pair.yaml, load(pair.yaml))
    methods = [m for m in args.methods.split(",") if m]
    shortest = {
        (pair.name, pair.start, pair.goal): shortest_grid_length(
            grids[pair.yaml], pair.start, pair.goal, pair.radius
        )
        for pairs in sets.values()
        for pair in pairs
    }
    rows: list[dict] = []
    pool = ThreadPoolExecutor(max_workers=2)
    pending: list[tuple[dict, Pair, Path]] = []
    planned: set[Path] = set()  # maps planned on once: their fields are built
    for set_name, pairs in sets.items():
        for method in methods:
            for index, pair in enumerate(pairs):
                grid = grids[pair.yaml]
                settings = replace(
                    PlanSettings(seed=args.seed, method=method), inflation_radius=pair.radius
                )
                started, cpu = time.perf_counter(), time.process_time()
                result = plan(grid, pair.start, pair.goal, settings)
                elapsed, cpu = time.perf_counter() - started, time.process_time() - cpu
                path = (
                    folder / f"{set_name.replace(' ', '_').replace('/', '_')}-{method}-{index}.json"
                )
                path.write_text(
                    json.dumps(contract.PlanResult.from_plan(result).model_dump(mode="json"))
                )
                kappa_jump = result.joint_curvature_jumps
                dkappa_jump = result.joint_curvature_derivative_jumps
                row = {
                    "set": set_name,
                    "map": pair.name,
                    "method_requested": method,
                    "method": result.method,
                    "start": pair.start,
                    "goal": pair.goal,
                    "claims": result.feasible,
                    "cold": pair.yaml not in planned,
                    "time": elapsed,
                    "cpu": cpu,
                    "ratio": result.cost["length"] / shortest[(pair.name, pair.start, pair.goal)],
                    "clearance": result.min_clearance,
                    "kappa": result.max_curvature,
                    "dkappa_ds": float(np.nanmax(np.abs(result.curvature_derivative_ds))),
                    "jump_kappa": 0.0
                    if kappa_jump is None or not kappa_jump.size
                    else float(kappa_jump.max()),
                    "jump_dkappa": 0.0
                    if dkappa_jump is None or not dkappa_jump.size
                    else float(dkappa_jump.max()),
                    "attempts": len(result.attempts),
                    "message": result.message,
                }
                rows.append(row)
                planned.add(pair.yaml)
                pending.append((row, pair, path))
    # The checks run after every plan, so their CPU does not slow the plans being timed.
    futures = [
        (row, pool.submit(check, pair.yaml, path, pair.radius)) for row, pair, path in pending
    ]
    for row, future in futures:
        verdict = future.result()
        row["ok"] = bool(verdict["ok"])
        row["check"] = verdict
    print(f"seed {args.seed}, robot radius {args.radius} m on the real maps, 0 on the random ones")
    print(
        "| map set | method | truly feasible | false claims | median plan | p95 plan "
        "| median CPU | first plan | length / shortest grid path | clearance | max abs kappa "
        "| max abs dkappa/ds | max joint jump kappa, dkappa/ds | composite used |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for set_name in sets:
        for method in methods:
            s = summarise(
                [r for r in rows if r["set"] == set_name and r["method_requested"] == method]
            )
            share = 100 * s["true"] / s["n"]
            print(
                f"| {set_name} | {method} | {s['true']}/{s['n']} = {share:.0f} % "
                f"| {s['false']} | {s['median_s']:.3f} s | {s['p95_s']:.3f} s "
                f"| {s['median_cpu']:.3f} s | {s['cold_s']:.3f} s "
                f"| {s['length_ratio']:.3f} | {s['clearance']:.3f} "
                f"| {s['kappa']:.3g} | {s['dkappa_ds']:.3g} "
                f"| {s['jump_kappa']:.1e}, {s['jump_dkappa']:.1e} | {s['composite']}/{s['n']} |"
            )
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1, default=float))


if __name__ == "__main__":
    main()
