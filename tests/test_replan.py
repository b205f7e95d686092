"""Replanning: a previous curve's remaining part continued from the robot's pose."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from planner_core.geometry.curves import BezierCurve, CompositeCurve, CubicSegments, Curve, Encoding
from planner_core.geometry.poses import Pose
from planner_core.maps import BUILTIN_MAPS, GridMap
from planner_core.maps.curve_check import check_curve
from planner_core.planning import PlanningError, PlanResult, PlanSettings, plan, replan
from planner_core.planning.methods import CURVE_METHODS, AttemptContext

CASES = BUILTIN_MAPS["paper_fig3"].cases
QUICK = {"iterations": 60, "swarm_size": 30}


def _polygon(seed: int = 0, count: int = 14) -> np.ndarray:
    steps = np.random.default_rng(seed).normal(size=(count, 2)) + [1.0, 0.0]
    return np.cumsum(steps, axis=0)


def _curves() -> list[tuple[Encoding, np.ndarray]]:
    polygon = _polygon()
    composite = CompositeCurve.through(polygon, np.zeros((2 * (len(polygon) - 2), 2)))
    bezier_points = _polygon(1, 8)
    bezier = BezierCurve(bezier_points[0], bezier_points[-1], 6, np.zeros((12, 2)))
    return [(bezier, bezier_points), (composite, polygon)]


@pytest.mark.parametrize("index", [0, 1], ids=["bezier", "composite"])
@pytest.mark.parametrize("t", [0.0, 0.31, 0.5, 0.97])
def test_the_tail_is_the_same_curve_from_t_on(index: int, t: float) -> None:
    encoding, points = _curves()[index]
    tail = encoding.tail(points, t)
    follow = tail.encoding()
    u = np.linspace(0.0, 1.0, 41)
    np.testing.assert_allclose(
        follow.evaluate(tail.points, u, 0), encoding.evaluate(points, t + u * (1 - t), 0), atol=1e-9
    )
    if index == 1 and t > 0:  # a knot at t inserted p times: fewer pieces as t grows
        assert len(tail.points) <= len(points) and tail.knots is not None
        assert tail.knots[:6] == (0.0,) * 6 and tail.knots[-6:] == (1.0,) * 6


def test_the_tail_at_an_existing_knot_is_exact() -> None:
    encoding, points = _curves()[1]
    assert isinstance(encoding, CompositeCurve)
    knot = float(encoding.knots[8])
    tail = encoding.tail(points, knot)
    follow = tail.encoding()
    u = np.linspace(0.0, 1.0, 21)
    np.testing.assert_allclose(
        follow.evaluate(tail.points, u, 0),
        encoding.evaluate(points, knot + u * (1 - knot), 0),
        atol=1e-9,
    )


def test_cubic_segments_tail_keeps_the_way_points_ahead() -> None:
    points = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [8.0, 4.0], [8.0, 8.0]])
    encoding = CubicSegments(points[0], points[-1], 3, np.zeros((6, 2)))
    at = encoding.evaluate(points, [0.1], 0)[0]
    tail = encoding.tail(points, 0.1)  # on the first, straight piece
    np.testing.assert_allclose(tail.points, np.vstack([at, points[1:]]))
    late = encoding.tail(points, 0.95)  # on the last piece: only the goal is ahead
    assert len(late.points) == 2 and tuple(late.points[-1]) == (8.0, 8.0)


@pytest.mark.parametrize("index", [0, 1], ids=["bezier", "composite"])
def test_nearest_finds_the_parameter_of_a_point_beside_the_curve(index: int) -> None:
    encoding, points = _curves()[index]
    for t in (0.0, 0.2, 0.55, 1.0):
        on = encoding.evaluate(points, [t], 0)[0]
        tangent = encoding.evaluate(points, [t], 1)[0]
        beside = on + 1e-3 * np.array([-tangent[1], tangent[0]]) / np.linalg.norm(tangent)
        assert encoding.nearest(points, beside) == pytest.approx(t, abs=1e-6)


def _pose_on(result: PlanResult, s: float) -> tuple[Pose, float]:
    """The robot on ``result``'s curve at arc length ``s`` (heading and curvature exact)."""
    t = float(np.interp(s, result.s, result.t))
    curve = result.curve.encoding()
    points = result.control_points
    point = curve.evaluate(points, [t], 0)[0]
    first, second = (curve.evaluate(points, [t], k)[0] for k in (1, 2))
    heading = math.atan2(first[1], first[0])
    kappa = float((first[0] * second[1] - first[1] * second[0]) / np.hypot(*first) ** 3)
    return Pose(float(point[0]), float(point[1]), heading, kappa), t


@pytest.mark.parametrize("method", ["bezier", "composite"])
def test_the_continuation_starts_from_the_previous_curve_exactly(
    paper_map: GridMap, method: str
) -> None:
    start, goal = CASES["I"]
    previous = plan(paper_map, start, goal, PlanSettings(seed=1, method=method, **QUICK))  # type: ignore[arg-type]
    pose, t = _pose_on(previous, 40.0)
    settings = PlanSettings(start_heading=pose.heading, start_curvature=pose.curvature)
    context = AttemptContext(
        grid=paper_map, start=np.array(pose.xy), goal=np.array(goal, dtype=float), route=None,
        control_point_count=7, waypoints=5, degree_step=2, max_control_points=25, max_pieces=64,
        bounds_margin=None, warm_start=None, tolerance=1e-6, ends=settings.ends,
    )  # fmt: skip
    previous_curve = previous.curve.encoding()
    tail = previous_curve.tail(previous.control_points, t)
    encoding, particle = CURVE_METHODS[method].resume(context, tail)
    np.testing.assert_allclose(encoding.control_points(particle), tail.points, atol=1e-9)
    assert np.all(encoding.bounds[:, 0] <= particle) and np.all(particle <= encoding.bounds[:, 1])


@pytest.mark.parametrize("method", ["bezier", "composite"])
def test_replan_from_a_pose_on_the_path_keeps_the_path(paper_map: GridMap, method: str) -> None:
    start, goal = CASES["I"]
    settings = PlanSettings(seed=1, method=method, **QUICK)  # type: ignore[arg-type]
    previous = plan(paper_map, start, goal, settings)
    pose, t = _pose_on(previous, 40.0)
    result = replan(paper_map, previous, pose, replace(settings, seed=2))
    assert result.continued and result.feasible and result.status == "succeeded"
    assert result.method == method and result.grid_path == [] and len(result.attempts) == 1
    assert result.attempts[0].continued and result.attempts[0].iterations == 0  # kept
    assert "continues the previous curve" in result.message
    assert abs(math.remainder(result.heading[0] - pose.heading, math.tau)) < 1e-9  # type: ignore[operator]
    assert result.curvature[0] == pytest.approx(pose.curvature, rel=1e-9, abs=1e-12)
    np.testing.assert_array_equal(result.control_points[-1], goal)
    before = previous.curve.encoding()
    after = result.curve.encoding()
    u = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(
        after.evaluate(result.control_points, u, 0),
        before.evaluate(previous.control_points, t + u * (1 - t), 0),
        atol=1e-9,
    )  # the same path from the robot on


def _wall_beside(grid: GridMap, result: PlanResult, s: float, length: float) -> GridMap:
    """A copy of ``grid`` at a tenth of its cells with a thin wall left of ``result``'s
    curve from arc length ``s`` on for ``length``, overlapping the curve by up to a cell."""
    fine = 10
    size = grid.cell_size / fine
    blocked = np.kron(grid.blocked, np.ones((fine, fine), dtype=bool))
    beside = (result.s >= s) & (result.s <= s + length)
    xy = np.stack([result.x[beside], result.y[beside]], axis=-1)
    left = np.stack([-np.sin(result.heading[beside]), np.cos(result.heading[beside])], axis=-1)
    for offset in (0.4, 1.0, 1.6):  # cells; the nearest row holds the curve
        points = xy + offset * size * left
        rows, cols = (np.floor(points / size).astype(int).T)[::-1]
        blocked[rows, cols] = True
    return GridMap(blocked, size)


def test_a_pose_off_the_path_is_repaired_by_the_swarm(paper_map: GridMap) -> None:
    """The robot veered by 0.1 rad off the paper's curve: the swarm repairs the
    continuation (a continued curve, not a fresh plan)."""
    start, goal = CASES["I"]
    settings = PlanSettings(seed=1, method="bezier", **QUICK)
    previous = plan(paper_map, start, goal, settings)
    on, _ = _pose_on(previous, 10.0)
    assert on.heading is not None
    turned = Pose(on.x, on.y, on.heading + 0.1, on.curvature)  # the robot veered: 0.1 rad
    result = replan(paper_map, previous, turned, settings)
    assert result.continued and result.feasible and result.attempts[0].iterations == 20
    assert len(result.attempts) == 1 and result.grid_path == []  # repaired, not planned afresh
    assert abs(math.remainder(result.heading[0] - turned.heading, math.tau)) < 1e-9  # type: ignore[operator]
    again = replan(paper_map, previous, turned, settings)
    np.testing.assert_array_equal(again.control_points, result.control_points)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_wall_across_the_composite_continuation_is_repaired_or_planned_afresh(
    paper_map: GridMap, seed: int
) -> None:
    """The composite curve survives the veer; a thin wall put beside its remaining part,
    where it crosses the curve, makes the continuation collide. The swarm's repair is tried
    first (seeded around the continuation); where the exact verdict rejects it (its sampled
    penalty misses a crossing a few fine cells long: most seeds here), a fresh plan follows.
    Either way the result is feasible, starts at the pose and is reproducible."""
    start, goal = CASES["I"]
    settings = PlanSettings(seed=seed, method="composite", **QUICK)
    previous = plan(paper_map, start, goal, settings)
    on, _ = _pose_on(previous, 10.0)
    assert on.heading is not None
    turned = Pose(on.x, on.y, on.heading + 0.1, on.curvature)
    kept = replan(paper_map, previous, turned, settings)
    assert kept.continued and kept.attempts[0].iterations == 0  # survives the veer
    grid = _wall_beside(paper_map, kept, 100.0, 20.0)
    encoding = kept.curve.encoding()
    assert not check_curve(grid, encoding.pieces(kept.control_points), encoding.breaks).feasible
    result = replan(grid, previous, turned, settings)
    first = result.attempts[0]
    assert first.continued and first.iterations == 20  # the repair was tried first
    assert result.feasible and result.status == "succeeded"
    if result.continued:
        assert len(result.attempts) == 1 and result.grid_path == []
    else:
        assert not first.feasible and result.grid_path  # planned afresh on the grid
        assert not any(attempt.continued for attempt in result.attempts[1:])
    assert math.hypot(result.x[0] - turned.x, result.y[0] - turned.y) < 1e-9
    assert abs(math.remainder(result.heading[0] - turned.heading, math.tau)) < 1e-9  # type: ignore[operator]
    again = replan(grid, previous, turned, settings)
    np.testing.assert_array_equal(again.control_points, result.control_points)


def test_replan_plans_afresh_where_the_remaining_part_collides(paper_map: GridMap) -> None:
    start, goal = CASES["I"]
    settings = PlanSettings(seed=1, method="composite", **QUICK)
    previous = plan(paper_map, start, goal, settings)
    pose, _ = _pose_on(previous, 30.0)
    ahead = np.interp(120.0, previous.s, previous.x), np.interp(120.0, previous.s, previous.y)
    blocked = paper_map.blocked.copy()
    row, col = int(ahead[1] // 10), int(ahead[0] // 10)
    blocked[row, col] = True  # a new obstacle on the remaining part
    changed = GridMap(blocked, paper_map.cell_size)
    result = replan(changed, previous, pose, settings)
    assert not result.continued and result.attempts[0].continued
    assert not result.attempts[0].feasible and len(result.attempts) >= 2
    assert "remaining part collides: planned afresh" in result.message
    assert result.grid_path and result.feasible
    assert abs(math.remainder(result.heading[0] - pose.heading, math.tau)) < 1e-9  # type: ignore[operator]
    held = replace(settings, start_heading=pose.heading, start_curvature=pose.curvature)
    fresh = plan(changed, pose.xy, goal, held)  # the fallback is exactly the fresh plan
    np.testing.assert_array_equal(result.control_points, fresh.control_points)


def test_a_robot_at_the_end_of_the_previous_curve_plans_afresh(paper_map: GridMap) -> None:
    start, goal = CASES["I"]
    settings = PlanSettings(seed=1, method="bezier", **QUICK)
    previous = plan(paper_map, start, goal, settings)
    near_goal = Pose(152.0, 152.0, math.pi / 4)
    result = replan(paper_map, previous, near_goal, settings, goal=(5.0, 155.0))
    assert not result.continued and "no part left" in result.message


@pytest.mark.parametrize(
    ("curve", "text"),
    [
        (Curve("composite", ((0.0, 0.0),) * 6, None), "knot vector"),
        (Curve("composite", ((0.0, 0.0),) * 6, (0.0,) * 12), "knot vector"),
        (Curve("spline", ((0.0, 0.0),) * 6), "method must be one of"),
        (Curve("bezier", ((0.0, 0.0), (1.0, 1.0))), "at least 3"),
        (Curve("bezier", ((0.0, 0.0), (math.nan, 1.0), (2.0, 2.0))), "finite"),
    ],
)
def test_a_bad_warm_start_names_the_field(paper_map: GridMap, curve: Curve, text: str) -> None:
    with pytest.raises(PlanningError, match=text) as error:
        plan(paper_map, (5, 5), (155, 155), PlanSettings(seed=1, warm_start=curve))
    assert error.value.field == "warm_start"


def _curvature_mismatch(result: PlanResult) -> float:
    """check_path.py's continuity measure: curvature steps against the integral of d k/ds."""
    steps = np.diff(result.curvature)
    integral = 0.5 * (result.curvature_derivative_ds[1:] + result.curvature_derivative_ds[:-1])
    return float(np.abs(steps - integral * np.diff(result.s)).max())


def test_a_robot_off_its_path_just_before_a_knot_gets_a_smooth_correction(
    paper_map: GridMap,
) -> None:
    """Just before a knot the remaining first span is a sliver; the robot 0.3 units off its
    path and turned by 0.02 rad: the correction is spread over ten cells and the sliver is
    merged into the next span, so the curvature leaves the robot's own without a jump. (The
    search keeps a unit from obstacles, so the offset continuation stays clear of them.)"""
    start, goal = CASES["I"]
    settings = PlanSettings(seed=1, method="composite", clearance=1.0, **QUICK)
    previous = plan(paper_map, start, goal, settings)
    assert previous.knots is not None
    knot = float(previous.knots[7])
    t = knot - 1e-4 * (knot - float(previous.knots[6]))
    s = float(np.interp(t, previous.t, previous.s))
    on, _ = _pose_on(previous, s)
    assert on.heading is not None
    normal = np.array([-math.sin(on.heading), math.cos(on.heading)])
    x, y = np.array(on.xy) + 0.3 * normal
    off = Pose(float(x), float(y), on.heading + 0.02, on.curvature)
    result = replan(paper_map, previous, off, settings)
    assert result.continued and result.feasible and result.knots is not None
    spans = np.diff(np.unique(result.knots))
    assert spans[0] >= 0.1 * spans[1]  # no sliver left at the start
    assert result.curvature[0] == pytest.approx(on.curvature, rel=1e-9, abs=1e-12)
    assert _curvature_mismatch(result) <= 0.02 * np.abs(result.curvature).max()
    reach = min(10 * paper_map.cell_size, 0.5 * (previous.s[-1] - s))  # at most
    ahead = previous.s >= s + reach + 1.0
    assert ahead.sum() > 100
    far = np.stack([previous.x[ahead], previous.y[ahead]], axis=-1)
    dense = result.curve.encoding().evaluate(result.control_points, np.linspace(0, 1, 20001), 0)
    gaps = cKDTree(dense).query(far)[0]  # to the curve, not to its samples
    assert gaps.max() < 0.5 * 0.3  # beyond the blend it moved by less than half the offset
