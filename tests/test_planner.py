"""The planner end to end: paper cases, verdicts, failures, determinism and the extras."""

from __future__ import annotations

import numpy as np
import pytest

from planner_core.bezier import evaluate
from planner_core.grid_map import BUILTIN_MAPS, GridMap
from planner_core.kinematics import wheel_profile
from planner_core.planner import NoPathError, PlanningError, PlanSettings, plan

CASES = BUILTIN_MAPS["paper_fig3"].cases


def _dense_points_ok(grid: GridMap, control_points: np.ndarray) -> bool:
    return bool(grid.points_feasible(evaluate(control_points, np.linspace(0, 1, 100001))).all())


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
    assert _dense_points_ok(paper_map, result.control_points)
    assert result.min_clearance > 0 and not result.violations
    assert result.seed == seed and result.algorithm == "improved_pso"
    assert result.cost["total"] == pytest.approx(
        result.cost["weighted_length"]
        + result.cost["weighted_curvature"]
        + result.cost["weighted_curvature_derivative"]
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
        if _dense_points_ok(paper_map, result.control_points) is False:
            assert not result.feasible and result.status == "infeasible"
        if result.feasible:
            assert _dense_points_ok(paper_map, result.control_points)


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


def test_infeasible_status_when_the_only_passage_is_too_tight() -> None:
    grid = _serpentine()
    settings = PlanSettings(seed=1, iterations=60, swarm_size=30, max_attempts=2, clearance=0.0)
    result = plan(grid, (1.5, 1.5), (1.5, 7.5), settings)
    assert result.status == "infeasible" and not result.feasible
    assert result.violations and len(result.attempts) == 2
    assert [a.control_points for a in result.attempts] == [7, 9]
    assert "collides" in result.message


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
        ({"control_points": 2}, "control_points"),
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
    assert inflated.points_feasible(np.stack([result.x, result.y], axis=-1)).all()


def test_max_curvature_limit_is_reported(paper_map: GridMap) -> None:
    start, goal = CASES["I"]
    result = plan(paper_map, start, goal, PlanSettings(seed=1, max_curvature=1e-4, max_attempts=1))
    assert not result.within_curvature_limit and result.status == "infeasible"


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
        assert _dense_points_ok(paper_map, result.control_points)
