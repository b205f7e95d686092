"""Figures of plans and benchmark runs (optional: matplotlib, ``pip install 'pathplan[plot]'``).

matplotlib is imported inside the functions, so importing this module costs nothing. The plan
figure follows the paper: the map, the control polygon and the curve (Figs. 9-12), and the
curvature and its derivative along the path (Figs. 13-16); the benchmark figure is Figs. 5-8.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from planner_core.maps.grid import GridMap
from planner_core.optimize import ALGORITHMS
from planner_core.optimize.benchmarks import FUNCTIONS
from planner_core.optimize.suite import CellResult
from planner_core.planning import PlanResult

COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:orange")


def plot_plans(
    grid: GridMap,
    results: Sequence[PlanResult],
    labels: Sequence[str],
    path: str | Path,
    title: str = "",
) -> None:
    """Map, control polygons and curves on the left; curvature profiles on the right.

    The map is drawn as one image (fast on a 2000 x 2000 map); a curve's collisions
    (``violations``) are shaded in grey. The file type follows the suffix of
    ``path`` (PNG or SVG).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure = plt.figure(figsize=(12, 5.6))
    layout = figure.add_gridspec(2, 2, width_ratios=[1.1, 1])
    world = figure.add_subplot(layout[:, 0])
    kappa_axis = figure.add_subplot(layout[0, 1])
    dkappa_axis = figure.add_subplot(layout[1, 1], sharex=kappa_axis)
    x0, x1, y0, y1 = grid.extent
    _map_image(world, grid)
    for index, (result, label) in enumerate(zip(results, labels, strict=True)):
        colour = COLOURS[index % len(COLOURS)]
        polygon = result.control_points
        marker = "o-" if result.segments is None else "s--"
        world.plot(polygon[:, 0], polygon[:, 1], marker, color=colour, alpha=0.45, lw=1, mfc="none")
        verdict = "feasible" if result.feasible else "INFEASIBLE"
        world.plot(result.x, result.y, color=colour, lw=2.2, label=f"{label} ({verdict})")
        if result.violations:
            inside = np.zeros(result.t.shape, dtype=bool)
            for t_start, t_end, _cell in result.violations:
                inside |= (result.t >= t_start) & (result.t <= t_end)
            world.plot(
                np.where(inside, result.x, np.nan),
                np.where(inside, result.y, np.nan),
                color="black",
                lw=6,
                alpha=0.35,
                solid_capstyle="butt",
            )
        kappa_axis.plot(result.t, result.curvature, color=colour, label=label)
        dkappa_axis.plot(result.t, result.curvature_derivative, color=colour, label=label)
    left, right, bottom, top = _view(grid, results)
    world.set_xlim(left, right)
    world.set_ylim(bottom, top)
    world.set_aspect("equal")
    if grid.width <= 64 and grid.height <= 64:  # cell lines on small maps, as in Fig. 3
        size = grid.cell_size
        world.set_xticks(np.arange(x0, x1 + size / 2, size * max(1, grid.width // 8)))
        world.set_yticks(np.arange(y0, y1 + size / 2, size * max(1, grid.height // 8)))
    world.grid(True, color="0.85", lw=0.5)
    world.legend(loc="lower right", fontsize=8)
    world.set_title(title or "planned path")
    kappa_axis.set_ylabel("curvature")
    kappa_axis.grid(True, color="0.9")
    kappa_axis.legend(fontsize=8)
    dkappa_axis.set_ylabel("d curvature / dt")
    dkappa_axis.set_xlabel("t")
    dkappa_axis.grid(True, color="0.9")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _view(grid: GridMap, results: Sequence[PlanResult]) -> tuple[float, float, float, float]:
    """The whole map when the paths span most of it, else the paths' box plus a margin."""
    x0, x1, y0, y1 = grid.extent
    xs = np.concatenate([r.x for r in results])
    ys = np.concatenate([r.y for r in results])
    pad = max(0.15 * max(np.ptp(xs), np.ptp(ys)), 4 * grid.cell_size)
    left, right = max(x0, xs.min() - pad), min(x1, xs.max() + pad)
    bottom, top = max(y0, ys.min() - pad), min(y1, ys.max() + pad)
    if (right - left) * (top - bottom) > 0.5 * (x1 - x0) * (y1 - y0):
        return x0, x1, y0, y1
    return float(left), float(right), float(bottom), float(top)


def plot_curves(cells: Sequence[CellResult], path: str | Path) -> None:
    """Figs. 5-8 layout: log10 mean best fitness vs iteration, a panel per function."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    functions = list(dict.fromkeys(c.function for c in cells))
    columns = min(2, len(functions))
    rows = (len(functions) + columns - 1) // columns
    figure, axes = plt.subplots(rows, columns, figsize=(6 * columns, 4 * rows), squeeze=False)
    styles = ["-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1))]
    for axis, function in zip(axes.flat, functions, strict=False):
        for index, cell in enumerate(c for c in cells if c.function == function):
            curve = np.log10(np.maximum(np.asarray(cell.curve), 1e-300))
            axis.plot(
                cell.curve_iterations,
                curve,
                linestyle=styles[index % len(styles)],
                label=ALGORITHMS[cell.algorithm].title.split(" (")[0],
            )
        axis.set_title(f"Mean fitness of function {FUNCTIONS[function].title}")
        axis.set_xlabel("iteration")
        axis.set_ylabel("log10(mean fitness)")
        axis.legend(fontsize=8)
    for axis in list(axes.flat)[len(functions) :]:
        axis.set_visible(False)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _map_image(axis: Any, grid: GridMap) -> None:
    from matplotlib.colors import ListedColormap

    x0, x1, y0, y1 = grid.extent
    axis.imshow(
        grid.blocked.astype(np.uint8),
        cmap=ListedColormap(["white", "0.15"]),
        vmin=0,
        vmax=1,
        origin="lower",
        extent=(x0, x1, y0, y1),
        interpolation="nearest",
    )


def _zoom(axis: Any, points: np.ndarray, grid: GridMap, pad: float) -> None:
    """Limit the axes to the points' box grown by ``pad`` (within the map), equal aspect."""
    x0, x1, y0, y1 = grid.extent
    low, high = points.min(axis=0) - pad, points.max(axis=0) + pad
    axis.set_xlim(max(x0, low[0]), min(x1, high[0]))
    axis.set_ylim(max(y0, low[1]), min(y1, high[1]))
    axis.set_aspect("equal")


def plot_poses(
    grid: GridMap,
    results: Sequence[PlanResult],
    labels: Sequence[str],
    path: str | Path,
    title: str = "",
    radius: float = 0.0,
    zoom: float | None = None,
) -> None:
    """Paths planned from robot poses (left) and the start in close-up (right, ``zoom`` map
    units either side; default a tenth of the paths' extent), each path with its
    ``nav_msgs/Path`` poses as arrows; the map inflated by ``radius`` is shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    every = np.concatenate([np.stack([r.x, r.y], axis=-1) for r in results])
    size = float(np.ptp(every, axis=0).max())
    near = zoom if zoom is not None else 0.1 * size
    figure, (world, close) = plt.subplots(1, 2, figsize=(12, 6.2))
    start = np.array([results[0].x[0], results[0].y[0]])
    for axis, arrow, step in ((world, 0.03 * size, 4), (close, 0.12 * near, 1)):
        _map_image(axis, grid)
        if radius > 0:
            grown = grid.inflate(radius).blocked & ~grid.blocked
            x0, x1, y0, y1 = grid.extent
            shade = np.ma.masked_where(~grown, grown.astype(np.uint8))
            axis.imshow(
                shade, cmap="Greys", vmin=0, vmax=4, origin="lower", extent=(x0, x1, y0, y1),
                interpolation="nearest", alpha=0.6,
            )  # fmt: skip
        for index, (result, label) in enumerate(zip(results, labels, strict=True)):
            colour = COLOURS[index % len(COLOURS)]
            verdict = "feasible" if result.feasible else "INFEASIBLE"
            axis.plot(result.x, result.y, color=colour, lw=2, label=f"{label} ({verdict})")
            poses = result.poses[::step]
            axis.quiver(
                poses[:, 0], poses[:, 1], np.cos(poses[:, 2]) * arrow,
                np.sin(poses[:, 2]) * arrow, color=colour, angles="xy", scale_units="xy",
                scale=1, width=0.004, alpha=0.85,
            )  # fmt: skip
        axis.plot(*start, "ko", ms=7)
        axis.plot(results[0].x[-1], results[0].y[-1], "k*", ms=11)
    _zoom(world, every, grid, 0.08 * size)
    _zoom(close, np.array([start - near, start + near]), grid, 0.0)
    world.legend(loc="best", fontsize=8)
    world.set_title("the paths (every 4th pose drawn)")
    close.set_title("the start: every nav_msgs/Path pose")
    figure.suptitle(title or "paths from a robot pose")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_replanning(
    grid: GridMap,
    trajectory: np.ndarray,
    snapshots: Sequence[PlanResult],
    replan_s: Sequence[float],
    fresh_s: Sequence[float],
    path: str | Path,
    title: str = "",
    radius: float = 0.0,
) -> None:
    """A replanning drive: the robot's trajectory over some of the paths it was given (left;
    the map inflated by ``radius`` shaded) and the time of each replan against a fresh plan
    from the same pose (right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (world, times) = plt.subplots(1, 2, figsize=(12, 5.4), width_ratios=[1, 1.2])
    _map_image(world, grid)
    if radius > 0:
        grown = grid.inflate(radius).blocked & ~grid.blocked
        x0, x1, y0, y1 = grid.extent
        shade = np.ma.masked_where(~grown, grown.astype(np.uint8))
        world.imshow(
            shade, cmap="Greys", vmin=0, vmax=4, origin="lower", extent=(x0, x1, y0, y1),
            interpolation="nearest", alpha=0.6,
        )  # fmt: skip
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, max(len(snapshots), 1)))
    for index, (result, colour) in enumerate(zip(snapshots, colours, strict=True)):
        label = "first plan" if index == 0 else ("later answers" if index == 1 else None)
        world.plot(result.x, result.y, color=colour, lw=1.2, alpha=0.9, label=label)
    world.plot(trajectory[:, 0], trajectory[:, 1], "k-", lw=0.8, label="robot")
    world.plot(*trajectory[0], "ko", ms=6)
    world.plot(snapshots[0].x[-1], snapshots[0].y[-1], "k*", ms=10)
    every = np.concatenate([trajectory] + [np.stack([r.x, r.y], axis=-1) for r in snapshots])
    _zoom(world, every, grid, 0.1 * float(np.ptp(every, axis=0).max()))
    world.legend(loc="lower right", fontsize=8)
    world.set_title("the drive (every 25th answer drawn)")
    steps = np.arange(1, len(replan_s) + 1)
    times.semilogy(steps, 1e3 * np.asarray(fresh_s), color="tab:blue", lw=1, label="fresh plan")
    times.semilogy(steps, 1e3 * np.asarray(replan_s), color="tab:red", lw=1, label="replan")
    times.axhline(50.0, color="0.4", ls=":", lw=1, label="50 ms")
    times.set_xlabel("replan (one per 0.05 s of travel)")
    times.set_ylabel("time, ms")
    times.grid(True, color="0.9", which="both")
    times.legend(fontsize=8, loc="center right")
    times.set_title("time of each answer from the same pose")
    figure.suptitle(title or "a replanning drive")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
