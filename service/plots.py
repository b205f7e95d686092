"""Plots of planned paths (optional: needs matplotlib, ``pip install 'pathplan[plot]'``).

The layout follows the paper: the map with its blocked cells, the control polygon and the curve
(Figs. 9-12), and curvature and curvature derivative against t (Figs. 13-16).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from planner_core.grid_map import GridMap
from planner_core.planner import PlanResult


def plot_plans(
    grid: GridMap,
    results: Sequence[PlanResult],
    labels: Sequence[str],
    path: str | Path,
    title: str = "",
) -> None:
    """Map, control polygons and curves on the left; curvature profiles on the right.

    The file type follows the suffix of ``path`` (PNG or SVG).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    figure = plt.figure(figsize=(12, 5.6))
    layout = figure.add_gridspec(2, 2, width_ratios=[1.1, 1])
    world = figure.add_subplot(layout[:, 0])
    kappa_axis = figure.add_subplot(layout[0, 1])
    dkappa_axis = figure.add_subplot(layout[1, 1], sharex=kappa_axis)
    x0, x1, y0, y1 = grid.extent
    size = grid.cell_size
    for cell in grid.blocked_cells:
        row, col = divmod(int(cell), grid.width)
        world.add_patch(
            Rectangle((x0 + col * size, y0 + row * size), size, size, color="0.15", lw=0)
        )
    colours = ["tab:red", "tab:blue", "tab:green", "tab:orange"]
    for index, (result, label) in enumerate(zip(results, labels, strict=True)):
        colour = colours[index % len(colours)]
        polygon = result.control_points
        if result.segments is None:
            world.plot(
                polygon[:, 0], polygon[:, 1], "o-", color=colour, alpha=0.45, lw=1, mfc="none"
            )
        else:
            world.plot(
                polygon[:, 0], polygon[:, 1], "s--", color=colour, alpha=0.45, lw=1, mfc="none"
            )
        verdict = "feasible" if result.feasible else "INFEASIBLE"
        world.plot(result.x, result.y, color=colour, lw=2.2, label=f"{label} ({verdict})")
        kappa_axis.plot(result.t, result.curvature, color=colour, label=label)
        dkappa_axis.plot(result.t, result.curvature_derivative, color=colour, label=label)
    world.set_xlim(x0, x1)
    world.set_ylim(y0, y1)
    world.set_aspect("equal")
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
