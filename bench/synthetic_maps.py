"""Robot maps made here, so the route and the planner are not tuned to three Nav2 maps.

Four families, each drawn from a seeded generator at 0.05 m cells (the Nav2 maps' resolution)
and written as map_server files (trinary PGM + YAML) so the independent checker reads them:

* ``corridor``: two halls joined by a short corridor a little wider than the robot, and an
  open way round the far end of the wall between them (what a flat band around obstacles
  makes a route take when the corridor lies inside the band);
* ``rooms``: an office floor, a grid of rooms with one door each side of random width;
* ``blobs``: round and square obstacles 0.5-3 m across covering 8-20 % of the map;
* ``maze``: a random spanning-tree maze with corridors 0.8-1.4 m wide;
* ``warehouse``: rows of racks with aisles 1.2-3 m wide, cross aisles, pillars and pallets,
  80-150 m by 50-100 m (thousands of cells a side, routes of 40-130 m).

Run: python bench/synthetic_maps.py OUT_DIR [--count 3]   (writes the maps and lists them)
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from planner_core.maps.grid import GridMap

CELL = 0.05
Blocked = NDArray[np.bool_]


def _walls(height: int, width: int) -> Blocked:
    blocked = np.zeros((height, width), dtype=bool)
    blocked[:3], blocked[-3:], blocked[:, :3], blocked[:, -3:] = True, True, True, True
    return blocked


def corridor(rng: np.random.Generator) -> Blocked:
    """Two halls, a narrow corridor through the wall between them, a way round its end."""
    height, width = int(rng.integers(260, 400)), int(rng.integers(300, 480))
    blocked = _walls(height, width)
    wall = int(rng.integers(width // 3, 2 * width // 3))
    thickness = int(rng.integers(20, 60))  # 1-3 m of corridor
    blocked[: height - int(rng.integers(24, 40)), wall : wall + thickness] = True
    middle = int(rng.integers(height // 4, height // 2))
    gap = int(rng.integers(11, 15))  # 0.55-0.7 m: a 0.44 m robot fits, with little room
    blocked[middle : middle + gap, wall : wall + thickness] = False
    for _ in range(int(rng.integers(2, 6))):  # a few pillars in the halls
        row, col = int(rng.integers(20, height - 20)), int(rng.integers(20, width - 20))
        if abs(col - wall) > 30:
            blocked[row - 4 : row + 4, col - 4 : col + 4] = True
    return blocked


def rooms(rng: np.random.Generator) -> Blocked:
    """A grid of rooms 3-6 m across, a door of 0.7-1.2 m in each inner wall."""
    rows, cols = int(rng.integers(3, 6)), int(rng.integers(3, 6))
    sizes_y = rng.integers(60, 120, size=rows)
    sizes_x = rng.integers(60, 120, size=cols)
    height, width = int(sizes_y.sum()) + 4, int(sizes_x.sum()) + 4
    blocked = _walls(height, width)
    ys = 2 + np.concatenate([[0], np.cumsum(sizes_y)])
    xs = 2 + np.concatenate([[0], np.cumsum(sizes_x)])
    for y in ys[1:-1]:
        blocked[y - 2 : y + 2, :] = True
    for x in xs[1:-1]:
        blocked[:, x - 2 : x + 2] = True
    for i in range(rows):
        for j in range(cols):
            door = int(rng.integers(14, 25))
            if j + 1 < cols:  # door in the wall to the right
                at = int(rng.integers(ys[i] + 4, ys[i + 1] - door - 4))
                blocked[at : at + door, xs[j + 1] - 2 : xs[j + 1] + 2] = False
            if i + 1 < rows:  # door in the wall above
                at = int(rng.integers(xs[j] + 4, xs[j + 1] - door - 4))
                blocked[ys[i + 1] - 2 : ys[i + 1] + 2, at : at + door] = False
    for _ in range(rows * cols):  # furniture
        row, col = int(rng.integers(10, height - 10)), int(rng.integers(10, width - 10))
        blocked[row - 3 : row + 3, col - 6 : col + 6] = True
    return blocked


def blobs(rng: np.random.Generator) -> Blocked:
    """Round and square obstacles until 8-20 % of the map is covered."""
    height, width = int(rng.integers(400, 700)), int(rng.integers(400, 700))
    blocked = _walls(height, width)
    share = rng.uniform(0.08, 0.2)
    rows, cols = np.indices((height, width))
    while blocked.mean() < share:
        radius = rng.uniform(5, 30)
        row, col = rng.uniform(0, height), rng.uniform(0, width)
        if rng.random() < 0.5:
            blocked |= (rows - row) ** 2 + (cols - col) ** 2 <= radius**2
        else:
            blocked |= (np.abs(rows - row) <= radius) & (np.abs(cols - col) <= radius)
    return blocked


def maze(rng: np.random.Generator) -> Blocked:
    """A spanning-tree maze (randomised depth-first search) of 1-1.6 m cells."""
    pitch = int(rng.integers(20, 32))
    wall = 4
    passage = pitch - wall
    rows, cols = int(rng.integers(6, 12)), int(rng.integers(6, 12))
    height, width = rows * pitch + wall, cols * pitch + wall
    blocked = np.ones((height, width), dtype=bool)
    seen = np.zeros((rows, cols), dtype=bool)
    stack = [(0, 0)]
    seen[0, 0] = True

    def open_cell(i: int, j: int) -> None:
        blocked[
            wall + i * pitch : wall + i * pitch + passage,
            wall + j * pitch : wall + j * pitch + passage,
        ] = False

    open_cell(0, 0)
    while stack:
        i, j = stack[-1]
        moves = [
            (i + di, j + dj)
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if 0 <= i + di < rows and 0 <= j + dj < cols and not seen[i + di, j + dj]
        ]
        if not moves:
            stack.pop()
            continue
        ni, nj = moves[int(rng.integers(len(moves)))]
        seen[ni, nj] = True
        open_cell(ni, nj)
        top, left = wall + min(i, ni) * pitch, wall + min(j, nj) * pitch
        bottom = wall + max(i, ni) * pitch + passage
        right = wall + max(j, nj) * pitch + passage
        blocked[top:bottom, left:right] = False
        stack.append((ni, nj))
    return blocked


def warehouse(rng: np.random.Generator) -> Blocked:
    """Rack rows 0.8-1.2 m deep and 8-20 m long, aisles of 1.2-3 m between the rows and
    cross aisles of 2-4 m, an open dock of 8-15 m along one side, pillars on a 10 m grid
    and 20-60 pallets 0.8-1.2 m square dropped anywhere free."""
    height, width = int(rng.integers(1000, 2000)), int(rng.integers(1600, 3000))
    blocked = _walls(height, width)
    dock = int(rng.integers(160, 300))
    row = 60
    while row < height - 60:
        depth = int(rng.integers(16, 25))
        col = dock
        while col < width - 60:
            length = int(rng.integers(160, 400))
            blocked[row : row + depth, col : min(col + length, width - 60)] = True
            col += length + int(rng.integers(40, 80))
        row += depth + int(rng.integers(24, 60))
    for pillar_row in range(100, height - 50, 200):
        for pillar_col in range(100, width - 50, 200):
            blocked[pillar_row - 5 : pillar_row + 5, pillar_col - 5 : pillar_col + 5] = True
    free = np.argwhere(~blocked)
    for _ in range(int(rng.integers(20, 60))):
        pallet_row, pallet_col = free[int(rng.integers(len(free)))]
        side = int(rng.integers(16, 25))
        blocked[pallet_row : pallet_row + side, pallet_col : pallet_col + side] = True
    return blocked


FAMILIES: dict[str, Callable[[np.random.Generator], Blocked]] = {
    "corridor": corridor,
    "rooms": rooms,
    "blobs": blobs,
    "maze": maze,
    "warehouse": warehouse,
}


def write_map(
    blocked: Blocked,
    folder: Path,
    name: str,
    cell: float = CELL,
    origin: tuple[float, float] = (0.0, 0.0),
) -> Path:
    """Write ``blocked`` (row 0 at the bottom) as ``name.pgm`` + ``name.yaml``; the YAML path."""
    height, width = blocked.shape
    pixels = np.where(blocked[::-1], 0, 254).astype(np.uint8)
    (folder / f"{name}.pgm").write_bytes(f"P5\n{width} {height}\n255\n".encode() + pixels.tobytes())
    yaml = folder / f"{name}.yaml"
    yaml.write_text(
        f"image: {name}.pgm\nresolution: {cell}\norigin: [{origin[0]}, {origin[1]}, 0.0]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return yaml


def make_maps(
    folder: Path, count: int, seed: int = 17, speckle: float = 0.0
) -> dict[str, tuple[Path, GridMap]]:
    """``count`` maps of every family, written to ``folder``: name -> (YAML path, map);
    with ``speckle``, that share of the cells blocked at random too (single-cell scan noise)."""
    rng = np.random.default_rng(seed)
    maps = {}
    for family, build in FAMILIES.items():
        for index in range(count):
            name = f"{family}_{index}"
            blocked = build(rng)
            if speckle > 0.0:
                blocked |= rng.random(blocked.shape) < speckle
            yaml = write_map(blocked, folder, name)
            maps[name] = (yaml, GridMap(blocked, CELL))
    return maps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("--count", type=int, default=3)
    args = parser.parse_args()
    args.folder.mkdir(parents=True, exist_ok=True)
    for name, (yaml, grid) in make_maps(args.folder, args.count).items():
        print(f"{name}: {grid.width} x {grid.height}, {grid.blocked.mean():.0%} blocked, {yaml}")


if __name__ == "__main__":
    main()
