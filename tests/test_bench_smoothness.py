"""The smoothness bench's own measures: the comparator's Bezier pieces, its cusp test, and
Nav2's smoother-benchmark figures on paths whose answers are known."""

from __future__ import annotations

import itertools
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from planner_core.maps import GridMap

# the benches are scripts (``python bench/smoothness.py``) that import their siblings
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from local_smoothing import Smoothed, has_cusp, profile
from smoothness import (
    STRAIGHT_KAPPA,
    nav2_costmap,
    nav2_figures,
    passing_share,
    report_comparator,
)


def _bernstein(points: np.ndarray, t: np.ndarray) -> np.ndarray:
    degree = len(points) - 1
    basis = np.stack(
        [math.comb(degree, i) * t**i * (1 - t) ** (degree - i) for i in range(degree + 1)], -1
    )
    return basis @ points


def test_the_pieces_are_the_spline() -> None:
    knots = np.r_[np.zeros(6), 0.3, 0.65, np.ones(6)]
    points = np.random.default_rng(3).normal(size=(8, 2))
    smoothed = Smoothed(points, knots, 5, 0)
    pieces = smoothed.pieces()
    assert pieces.shape == (3, 6, 2)
    breaks = np.unique(knots)
    t = np.linspace(0.0, 1.0, 7)
    for piece, (left, right) in zip(pieces, itertools.pairwise(breaks), strict=True):
        expected = smoothed.spline()(left + t * (right - left))
        np.testing.assert_allclose(_bernstein(piece, t), expected, atol=1e-12)


def test_a_cusp_is_found_and_a_smooth_curve_passes() -> None:
    knots = np.r_[np.zeros(4), np.ones(4)]
    smooth = Smoothed(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 1.0], [3.0, 0.0]]), knots, 3, 0)
    assert not has_cusp(profile(smooth, 2001))
    # a cubic whose middle control points cross over: it stops and turns back twice
    cusp = Smoothed(np.array([[0.0, 0.0], [3.0, 1.0], [0.0, 1.0], [3.0, 0.0]]), knots, 3, 0)
    assert has_cusp(profile(cusp, 2001))


def test_nav2_figures_of_a_circle_and_a_line() -> None:
    grid = GridMap(np.zeros((200, 200), dtype=bool), 0.05, origin=(-5.0, -5.0))
    costmap = nav2_costmap(grid)
    # poses 5 cm apart on a circle of 0.5 m (on a wider one Nav2's test |d1 x d2| < 1e-4
    # calls every triple straight)
    angles = np.arange(0.0, math.pi, 0.1)
    circle = np.stack([0.5 * np.cos(angles), 0.5 * np.sin(angles)], -1)
    figures = nav2_figures(circle, costmap, grid)
    assert math.isclose(figures["nav2_turning_radius"], 0.5, rel_tol=1e-9)
    step = 2 * 0.5 * math.sin(0.05)  # chord between neighbouring poses
    bend = 2 * step * math.sin(0.05)  # |p[i+1] - 2 p[i] + p[i-1]| on the circle
    assert math.isclose(figures["nav2_smoothness"], 100 * bend * (len(circle) - 2), rel_tol=1e-9)
    assert figures["nav2_average_cost"] == 0.0  # no obstacle anywhere
    line = np.stack([np.linspace(-1, 1, 41), np.zeros(41)], -1)
    straight = nav2_figures(line, costmap, grid)
    assert math.isnan(straight["nav2_turning_radius"]) and straight["nav2_smoothness"] < 1e-9


def test_the_costmap_follows_nav2s_inflation_law() -> None:
    blocked = np.zeros((40, 40), dtype=bool)
    blocked[:, :5] = True
    grid = GridMap(blocked, 0.05)
    costmap = nav2_costmap(grid)
    assert costmap[0, 4] == 254.0 and costmap[0, 8] == 253.0  # 0.20 m: inscribed
    assert math.isclose(costmap[0, 9], 252.0 * math.exp(-3.0 * (0.25 - 0.22)))
    assert costmap[0, 15] > 0.0 and costmap[0, 16] == 0.0  # beyond 0.55 m: not inflated


def test_straight_paths_are_left_out_of_the_comparators_ratios(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """A straight path's max |kappa| is rounding: its ratio to the smoothed one's is noise and
    does not enter the medians, but it is counted."""

    def row(kappa: float, ratio: float) -> dict[str, object]:
        return {
            "variant": "auto (default)",
            "smoothed": "ok",
            "max_curvature": kappa,
            "ratio_kappa": ratio,
            "ratio_variation": ratio,
            "ratio_bending": ratio,
            "ratio_length": 1.0,
            "sign_changes": 0,
            "needed": 0,
            "smoothed_sign_changes": 0,
            "barrier": 10.0,
        }

    rows = [row(0.1, 0.9), row(0.2, 0.95), row(0.3, 1.2)]
    rows += [row(1e-7 * STRAIGHT_KAPPA, 23.0), row(1e-9 * STRAIGHT_KAPPA, 40.0)]
    report_comparator(rows)
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("| auto"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[1:5] == ["5/5", "2", "0 / 0", "0.950"]
    assert re.fullmatch(r"\d/3", cells[-3])
    assert re.fullmatch(r"\d+%", cells[-1])


def test_the_share_of_resampled_draws_passing_follows_the_ratios() -> None:
    """All ratios below 1 pass on every resampled draw, all above on none; a set whose
    median sits on the bound passes on some (straight and unchecked pairs never count)."""

    def row(ratio: float, smoothed: str = "ok", kappa: float = 0.1) -> dict[str, object]:
        return {
            "smoothed": smoothed,
            "max_curvature": kappa,
            "ratio_kappa": ratio,
            "ratio_variation": ratio,
        }

    assert passing_share([row(0.9)] * 9 + [row(5.0, "cusp")]) == 1.0
    assert passing_share([row(1.1)] * 9 + [row(0.5, kappa=1e-9)]) == 0.0
    share = passing_share([row(0.9), row(0.95), row(1.05), row(1.1), row(1.0)])
    assert 0.2 < share < 0.8
