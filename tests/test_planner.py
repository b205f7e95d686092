"""The planner end to end: paper cases, verdicts, failures, determinism and the extras."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from planner_core.geometry.kinematics import wheel_profile
from planner_core.maps import BUILTIN_MAPS, GridMap
from planner_core.maps.clearance import point_clearances
from planner_core.planning import NoPathError, PlanningError, PlanResult, PlanSettings, plan

CASES = BUILTIN_MAPS["paper_fig3"].cases


def _dense_points_ok(grid: GridMap, result: PlanResult) -> bool:
    """The returned curve (of its own method) at 100001 parameters, all in free cells."""
    curve = result.curve.encoding()
    dense = curve.evaluate(result.control_points, np.linspace(0, 1, 100001), 0)
    return bool(grid.points_feasible(dense).all())


@pytest.mark.parametrize("case", ["I", "II"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_paper_cases_are_feasible_with_fixed_endpoints(
    paper_map: GridMap, case: str, seed: int
) -> None:
    start, goal = CASES[case]
    result = plan(paper_map, start, goal, PlanSettings(seed=seed))
    assert result.status == "succeeded" and result.feasible
    np.testing.assert_array_equal(result.control_points[0], start)
    np.testing.assert_array_equal(result.control_points[-1], goal)
    assert (result.x[0], result.y[0]) == start and result.x[-1] == pytest.approx(goal[0])
    assert _dense_points_ok(paper_map, result)
    assert result.min_clearance > 0 and not result.violations
    assert result.seed == seed and result.algorithm == "improved_pso"
    assert result.cost["total"] == pytest.approx(
        result.cost["weighted_length"]
        + result.cost["weighted_curvature"]
        + result.cost["weighted_curvature_derivative"]
        + result.cost["weighted_bending"]
        + result.cost["weighted_curvature_variation"]
        + result.cost["penalty"]
    )
    assert result.max_curvature == pytest.approx(np.abs(result.curvature).max())
    assert result.s[-1] == pytest.approx(result.cost["length"], rel=1e-4)
    assert len(result.t) == 1001 and np.all(np.diff(result.history) <= 0)


def test_same_seed_same_result_bit_for_bit(paper_map: GridMap) -> None:
    start, goal = CASES["II"]
    a = plan(paper_map, start, goal, PlanSettings(seed=11))
    b = plan(paper_map, start, goal, PlanSettings(seed=11))
    np.testing.assert_array_equal(a.control_points, b.control_points)
    np.testing.assert_array_equal(a.history, b.history)
    assert a.cost == b.cost
    c = plan(paper_map, start, goal, PlanSettings(seed=12))
    assert not np.array_equal(a.control_points, c.control_points)


def test_unseeded_plan_echoes_a_seed_that_reproduces_it(paper_map: GridMap) -> None:
    start, goal = CASES["I"]
    first = plan(paper_map, start, goal, PlanSettings(iterations=20))
    again = plan(paper_map, start, goal, PlanSettings(iterations=20, seed=first.seed))
    np.testing.assert_array_equal(first.control_points, again.control_points)


def test_verdict_agrees_with_dense_rechecking_in_paper_mode(paper_map: GridMap) -> None:
    # The paper's exact method grazes corners: the verdict must say so whenever it does.
    start, goal = CASES["I"]
    for seed in range(1, 6):
        result = plan(paper_map, start, goal, PlanSettings.paper(seed=seed))
        if _dense_points_ok(paper_map, result) is False:
            assert not result.feasible and result.status == "infeasible"
        if result.feasible:
            assert _dense_points_ok(paper_map, result)


def _serpentine() -> GridMap:
    """A 1-cell corridor that turns 6 times: no low-degree curve can follow it."""
    rows = [
        "1111111111111",
        "1000000000001",
        "1111111111101",
        "1000000000001",
        "1011111111111",
        "1000000000001",
        "1111111111101",
        "1000000000001",
        "1111111111111",
    ]
    return GridMap.from_occupancy([[int(c) for c in row] for row in reversed(rows)], 1.0)


def test_one_bezier_curve_cannot_follow_a_winding_corridor() -> None:
    grid = _serpentine()
    settings = PlanSettings(
        seed=1, method="bezier", iterations=60, swarm_size=30, max_attempts=2, clearance=0.0
    )
    result = plan(grid, (1.5, 1.5), (1.5, 7.5), settings)
    assert result.status == "infeasible" and not result.feasible
    assert result.violations and len(result.attempts) == 2
    assert [a.control_point_count for a in result.attempts] == [7, 9]
    assert "collides" in result.message


@pytest.mark.parametrize("method", ["composite", "auto"])
def test_composite_curve_threads_a_corridor_with_many_turns(method: str) -> None:
    grid = _serpentine()
    result = plan(grid, (1.5, 1.5), (1.5, 7.5), PlanSettings(seed=1, method=method))
    assert result.feasible and result.status == "succeeded" and result.method == "composite"
    assert result.requested_method == method
    assert result.segments is not None and result.knots is not None
    pieces = result.segments
    assert pieces.shape[1:] == (6, 2)  # quintic Bezier pieces
    np.testing.assert_allclose(pieces[:-1, -1], pieces[1:, 0], atol=1e-9)
    assert result.joint_curvature_jumps is not None
    assert result.joint_curvature_derivative_jumps is not None
    assert result.joint_curvature_jumps.max() < 1e-6
    assert result.joint_curvature_derivative_jumps.max() < 1e-4
    points = np.stack([result.x, result.y], axis=-1)
    assert grid.points_feasible(points).all()
    # the profiles agree with each other: kappa changes by the integral of d kappa / ds
    increments = np.diff(result.curvature)
    integral = 0.5 * (result.curvature_derivative_ds[1:] + result.curvature_derivative_ds[:-1])
    integral *= np.diff(result.s)
    assert np.abs(increments - integral).max() < 0.02 * np.abs(result.curvature).max()
    assert result.s[-1] == pytest.approx(result.cost["length"], rel=1e-3)


def _switchbacks(lanes: int = 20, lane: int = 16, run: int = 60) -> GridMap:
    """``lanes`` lanes of ``lane`` cells (0.05 m) and ``run`` cells long, joined at
    alternate ends: a route of about 50 m with 38 sharp turns."""
    wall = 4
    blocked = np.zeros((lanes * (lane + wall) + wall, run + 2 * wall), dtype=bool)
    blocked[:wall], blocked[-wall:], blocked[:, :wall], blocked[:, -wall:] = True, True, True, True
    for k in range(1, lanes):
        row = k * (lane + wall)
        blocked[row : row + wall] = True
        gap = slice(wall, wall + lane) if k % 2 == 0 else slice(run + wall - lane, run + wall)
        blocked[row : row + wall, gap] = False
    return GridMap(blocked, 0.05)


def test_the_automatic_cap_gives_a_long_winding_route_the_pieces_its_corners_need() -> None:
    # 64 pieces widen every corner of this route; the halving of the corners that collide
    # was undone by the widening, and every attempt failed
    grid = _switchbacks()
    start, goal = (0.65, 0.6), (2.75, 19.6)
    settings = replace(PlanSettings(seed=1, method="composite"), inflation_radius=0.22)
    result = plan(grid, start, goal, settings)
    assert result.feasible and len(result.attempts) == 1
    assert result.attempts[0].pieces > 64
    dense = result.curve.encoding().evaluate(result.control_points, np.linspace(0, 1, 50001), 0)
    assert point_clearances(grid, dense).min() >= 0.22 - 1e-6  # the robot's disc, densely
    capped = plan(grid, start, goal, replace(settings, max_pieces=64, max_attempts=2))
    assert {attempt.pieces for attempt in capped.attempts} == {capped.attempts[0].pieces}
    assert capped.attempts[0].pieces < result.attempts[0].pieces


def test_composite_plan_is_deterministic_per_seed() -> None:
    grid = _serpentine()
    settings = PlanSettings(seed=5, method="composite", iterations=40)
    a = plan(grid, (1.5, 1.5), (1.5, 7.5), settings)
    b = plan(grid, (1.5, 1.5), (1.5, 7.5), settings)
    np.testing.assert_array_equal(a.control_points, b.control_points)
    np.testing.assert_array_equal(a.history, b.history)
    assert a.cost == b.cost
    c = plan(grid, (1.5, 1.5), (1.5, 7.5), PlanSettings(seed=6, method="composite", iterations=40))
    assert not np.array_equal(a.control_points, c.control_points)


@pytest.mark.parametrize("method", ["bezier", "composite"])
def test_same_map_in_another_unit_gives_the_same_path_up_to_scale(
    paper_map: GridMap, method: str
) -> None:
    """Cells 10 units wide or 1.25: a power of two apart, so every rounding of the swarm's
    search scales too and the single curve is the same bit for bit; the composite curve's
    refinement takes square roots of lengths (8 is not a square), so it agrees to rounding."""
    small = GridMap(paper_map.blocked, 1.25)
    start, goal = np.array(CASES["II"][0]), np.array(CASES["II"][1])
    settings = PlanSettings(seed=3, method=method)  # type: ignore[arg-type]
    big = plan(paper_map, start, goal, settings)
    tiny = plan(small, start / 8, goal / 8, settings)
    assert big.feasible and tiny.feasible
    exact = method == "bezier"
    rtol = 0.0 if exact else 1e-9
    np.testing.assert_allclose(tiny.control_points * 8, big.control_points, rtol=rtol, atol=0)
    for name in ("total", "length", "weighted_curvature", "weighted_curvature_derivative"):
        assert tiny.cost[name] * 8 == pytest.approx(big.cost[name], rel=rtol, abs=0)
    assert tiny.max_curvature == pytest.approx(big.max_curvature * 8, rel=rtol, abs=0)


def test_metres_and_centimetres_plan_alike(paper_map: GridMap) -> None:
    """The paper's map with 0.05 m cells and with 5 cm cells: the same quality up to scale."""
    metres = GridMap(paper_map.blocked, 0.05)
    centimetres = GridMap(paper_map.blocked, 5.0)
    start, goal = np.array(CASES["I"][0]) / 10, np.array(CASES["I"][1]) / 10
    a = plan(metres, start * 0.05, goal * 0.05, PlanSettings(seed=2))
    b = plan(centimetres, start * 5, goal * 5, PlanSettings(seed=2))
    assert a.feasible and b.feasible and a.method == b.method
    assert b.cost["total"] == pytest.approx(100 * a.cost["total"], rel=0.02)
    assert b.cost["length"] == pytest.approx(100 * a.cost["length"], rel=0.02)


def test_a_door_narrower_than_the_robot_gives_a_clear_infeasible_result() -> None:
    blocked = np.zeros((13, 20), dtype=int)
    blocked[6] = 1
    blocked[6, 8:12] = 0  # a door 0.4 m wide in a wall across a map of 0.1 m cells
    grid = GridMap.from_occupancy(blocked, 0.1)
    start, goal = (0.25, 0.25), (1.75, 1.05)
    result = plan(grid, start, goal, PlanSettings(seed=1, inflation_radius=0.25))
    assert result.status == "infeasible" and not result.feasible and result.violations
    assert "narrower than the robot" in result.message
    assert len(result.attempts) == 1
    door = [
        v for v in result.violations if abs(float(np.interp(v[0], result.t, result.y)) - 0.65) < 0.4
    ]
    assert door  # it collides at the door
    fits = plan(grid, start, goal, PlanSettings(seed=1, inflation_radius=0.05))
    assert fits.feasible and fits.min_clearance >= 0.05


def test_a_door_the_inflated_map_closes_but_the_robot_fits_through_is_planned() -> None:
    # a 0.5 m door for a robot of radius 0.22: no cell of it is clear of the door posts
    # anywhere in the cell (the planning grid's inflation closes it), but the robot fits
    blocked = np.zeros((80, 120), dtype=bool)
    blocked[:, 58:62] = True
    blocked[35:45, 58:62] = False
    grid = GridMap(blocked, 0.05)
    assert grid.inflate(0.22).blocked[:, 58:62].all()
    settings = replace(PlanSettings(seed=1), inflation_radius=0.22)
    result = plan(grid, (1.0, 1.0), (5.0, 3.0), settings)
    assert result.feasible and "narrower than the robot" not in result.message
    dense = result.curve.encoding().evaluate(result.control_points, np.linspace(0, 1, 50001), 0)
    assert point_clearances(grid, dense).min() >= 0.22 - 1e-6


def test_a_robot_standing_nearer_a_wall_than_the_inflation_allows_is_planned_from() -> None:
    # 0.23 m from a wall, a robot of radius 0.22 fits, but its cell is within 0.22 of the
    # wall's squares: the inflated planning grid blocks it
    blocked = np.zeros((100, 100), dtype=bool)
    blocked[:, :40] = True  # x < 2 m
    grid = GridMap(blocked, 0.05)
    settings = replace(PlanSettings(seed=1), inflation_radius=0.22)
    start = (2.23, 2.5)
    assert not grid.inflate(0.22).points_feasible(np.array([start]))[0]
    result = plan(grid, start, (4.0, 4.0), settings)
    assert result.feasible and result.min_clearance >= 0.22
    back = plan(grid, (4.0, 4.0), start, settings)  # and as a goal
    assert back.feasible and back.min_clearance >= 0.22
    with pytest.raises(PlanningError, match=r"start .* from an obstacle") as caught:
        plan(grid, (2.2, 2.5), (4.0, 4.0), settings)  # 0.2 m: the robot does not fit
    assert caught.value.field == "start"


def test_no_grid_path_is_a_clear_error() -> None:
    wall = GridMap.from_occupancy([[0, 1, 0], [0, 1, 0], [0, 1, 0]], 1.0)
    with pytest.raises(NoPathError, match="no free 8-connected cell path"):
        plan(wall, (0.5, 0.5), (2.5, 2.5), PlanSettings(seed=1))
    corner = GridMap.from_occupancy([[0, 1], [1, 0]], 1.0)  # cells touch only at a corner
    with pytest.raises(NoPathError):
        plan(corner, (0.5, 0.5), (1.5, 1.5), PlanSettings(seed=1))


@pytest.mark.parametrize(
    ("start", "goal", "field", "text"),
    [
        ((-1, 5), (155, 155), "start", "outside the map"),
        ((5, 5), (155, 170), "goal", "outside the map"),
        ((75, 5), (155, 155), "start", "blocked cell 7"),
        ((5, 5), (5, 5), "goal", "same point"),
        ((float("nan"), 5), (155, 155), "start", "finite"),
    ],
)
def test_bad_endpoints_say_which(paper_map: GridMap, start, goal, field: str, text: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(PlanningError, match=text) as error:
        plan(paper_map, start, goal, PlanSettings(seed=1))
    assert error.value.field == field


@pytest.mark.parametrize(
    ("override", "field"),
    [
        ({"control_point_count": 2}, "control_point_count"),
        ({"clearance": 6.0}, "clearance"),
        ({"algorithm": "nope"}, "algorithm"),
        ({"algorithm_options": {"x": 1}}, "algorithm_options"),
    ],
)
def test_bad_settings_name_the_field(paper_map: GridMap, override: dict, field: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(PlanningError) as error:
        plan(paper_map, (5, 5), (155, 155), PlanSettings(seed=1, **override))
    assert error.value.field == field


def test_warm_start_seeds_the_swarm(paper_map: GridMap) -> None:
    start, goal = CASES["I"]
    first = plan(paper_map, start, goal, PlanSettings(seed=5))
    moved = (155.0, 145.0)
    warm = plan(
        paper_map,
        start,
        moved,
        PlanSettings(seed=6, initial_control_points=tuple(map(tuple, first.control_points))),
    )
    assert warm.feasible
    np.testing.assert_array_equal(warm.control_points[-1], moved)


def test_stop_and_time_budget(paper_map: GridMap) -> None:
    start, goal = CASES["I"]
    stopped = plan(
        paper_map, start, goal, PlanSettings(seed=1), callback=lambda p: p.iteration >= 5
    )
    assert stopped.status == "stopped" and stopped.iterations == 5
    hurried = plan(
        paper_map, start, goal, PlanSettings(seed=1, iterations=10**6, time_budget_s=0.2)
    )
    assert hurried.status == "time_budget_exhausted" and hurried.elapsed_s < 2


def test_inflation_is_honoured(paper_map: GridMap) -> None:
    # The paper map at 2-unit cells; a robot of radius 1 blocks every cell touching an obstacle.
    fine = GridMap.from_occupancy(np.kron(paper_map.blocked, np.ones((5, 5))).astype(int), 2.0)
    start, goal = CASES["I"]
    result = plan(fine, start, goal, PlanSettings(seed=2, inflation_radius=1.0))
    assert result.feasible and result.min_clearance >= 1.0
    inflated = fine.inflate(1.0)
    assert inflated.blocked.sum() > fine.blocked.sum()
    dense = result.curve.encoding().evaluate(result.control_points, np.linspace(0, 1, 20001), 0)
    least = point_clearances(fine, dense).min()
    assert least >= 1.0 - 1e-6  # the robot's disc, densely
    # the reported clearance is the exact check's, on the map as given: the dense least to
    # within the check's chord (1 % of a cell) and the samples' spacing
    assert result.min_clearance == pytest.approx(least, abs=0.01 * fine.cell_size)


def test_max_curvature_limit_is_honoured_or_reported(paper_map: GridMap) -> None:
    start, goal = CASES["I"]
    free = plan(paper_map, start, goal, PlanSettings(seed=1, method="bezier"))
    limit = 1.5 * free.max_curvature
    kept = plan(
        paper_map, start, goal, PlanSettings(seed=2, method="bezier", curvature_limit=limit)
    )
    assert kept.feasible and kept.within_curvature_limit and kept.max_curvature <= limit
    impossible = PlanSettings(seed=1, method="bezier", curvature_limit=1e-4, max_attempts=1)
    result = plan(paper_map, start, goal, impossible)
    assert result.status == "infeasible"
    assert not (result.feasible and result.within_curvature_limit)


def test_cubic_segments_method_reports_joint_jumps(paper_map: GridMap) -> None:
    start, goal = CASES["I"]
    result = plan(paper_map, start, goal, PlanSettings(seed=3, method="cubic_segments"))
    assert result.algorithm == "mdpso" and result.segments is not None
    assert result.segments.shape == (7, 4, 2)
    assert result.joint_curvature_jumps is not None and result.joint_curvature_jumps.shape == (6,)
    assert result.joint_curvature_jumps.max() > 0  # G1 joints: the curvature jumps
    np.testing.assert_array_equal(result.segments[0, 0], start)
    np.testing.assert_array_equal(result.segments[-1, -1], goal)
    joined = result.segments[:-1, -1] - result.segments[1:, 0]
    np.testing.assert_allclose(joined, 0, atol=1e-12)  # the pieces meet


def test_wheel_speeds() -> None:
    kappa = np.array([0.0, 0.1, -0.2])
    profile = wheel_profile(kappa, wheel_base=0.5, speed=1.0)
    np.testing.assert_allclose(profile.angular_velocity, [0, 0.1, -0.2])
    np.testing.assert_allclose(
        (profile.right_wheel - profile.left_wheel) / 0.5, profile.angular_velocity
    )
    np.testing.assert_allclose((profile.right_wheel + profile.left_wheel) / 2, 1.0)
    limited = wheel_profile(kappa, wheel_base=0.5, speed=1.0, max_wheel_speed=1.02)
    assert np.all(
        np.maximum(np.abs(limited.left_wheel), np.abs(limited.right_wheel)) <= 1.02 + 1e-12
    )
    assert limited.reduced.tolist() == [False, True, True]
    paper = wheel_profile(kappa, wheel_base=0.5, speed=1.0, paper_eq6=True)
    np.testing.assert_allclose(
        (paper.right_wheel - paper.left_wheel) / 0.25, paper.angular_velocity
    )


@pytest.mark.slow
@pytest.mark.parametrize("case", ["I", "II"])
def test_paper_cases_feasible_for_seeds_1_to_20(paper_map: GridMap, case: str) -> None:
    start, goal = CASES[case]
    verdicts = {
        seed: plan(paper_map, start, goal, PlanSettings(seed=seed)) for seed in range(1, 21)
    }
    assert [s for s, r in verdicts.items() if not r.feasible] == []
    for result in verdicts.values():
        assert _dense_points_ok(paper_map, result)
