"""Poses: end headings and curvatures held by construction, the ROS output, honest refusals."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from planner_core.contract import PlanRequest, PlanResult, prepare_plan
from planner_core.geometry.bezier import curvature
from planner_core.geometry.curves import BezierCurve, CompositeCurve, CubicSegments, Encoding
from planner_core.geometry.ends import EndCondition, EndConditionError
from planner_core.geometry.poses import along_arc_length, quaternion_yaw, yaw_quaternion
from planner_core.maps import BUILTIN_MAPS, GridMap
from planner_core.planning import PlanningError, PlanSettings, plan
from planner_core.planning.cost import PathCost
from planner_core.planning.result import reversal_reason
from planner_core.planning.verdict import turns_back

CASES = BUILTIN_MAPS["paper_fig3"].cases
ENDS = (EndCondition(0.3, 0.02), EndCondition(-2.0, -0.01))
QUICK = {"iterations": 40, "swarm_size": 30}


def _wrapped(angle: np.ndarray | float) -> np.ndarray:
    return np.abs(np.angle(np.exp(1j * np.asarray(angle))))


def _encodings(ends: tuple[EndCondition, EndCondition]) -> list[Encoding]:
    start, goal = np.array([5.0, 5.0]), np.array([155.0, 155.0])
    box = np.tile([[-40.0, 200.0]], (10, 1))
    steps = np.random.default_rng(0).normal(size=(14, 2)) + [10.0, 10.0]
    polygon = np.cumsum(steps, axis=0)
    knots = CompositeCurve.through(polygon, np.zeros((24, 2))).knots
    composite = CompositeCurve(
        polygon[0], polygon[-1], 12, np.tile([[-40.0, 200.0]], (24, 1)), knots, ends,
        floor=1.0, reference=polygon,
    )  # fmt: skip
    segments_ends = tuple(
        EndCondition(end.heading, None if end.heading is None else 0.0) for end in ends
    )
    return [
        BezierCurve(start, goal, 5, box, ends, floor=2.5),
        composite,
        CubicSegments(start, goal, 5, box, segments_ends, floor=2.5),  # type: ignore[arg-type]
    ]


@pytest.mark.parametrize("index", [0, 1, 2], ids=["bezier", "composite", "cubic_segments"])
def test_every_particle_meets_the_end_conditions(index: int) -> None:
    encoding = _encodings(ENDS)[index]
    lower, upper = encoding.bounds[:, 0], encoding.bounds[:, 1]
    assert np.all(lower < upper) and lower[0] > 0  # a > 0 along the start heading
    particles = np.random.default_rng(1).uniform(lower, upper, (50, encoding.dimension))
    points = encoding.control_points(particles)
    np.testing.assert_allclose(encoding.positions(points), particles, atol=1e-9)
    for curve in points:
        first, second = (encoding.evaluate(curve, [0.0, 1.0], k) for k in (1, 2))
        heading = np.arctan2(first[:, 1], first[:, 0])
        assert _wrapped(heading - [ENDS[0].heading, ENDS[1].heading]).max() < 1e-9
        kappa = curvature(first, second)
        expected = [0.0, 0.0] if index == 2 else [ENDS[0].curvature, ENDS[1].curvature]
        np.testing.assert_allclose(kappa, expected, rtol=1e-9, atol=1e-12)


def test_a_heading_takes_one_scalar_and_a_curvature_another() -> None:
    free = _encodings((EndCondition(), EndCondition()))[0]
    held = _encodings(ENDS)[0]
    assert free.dimension == 10 and held.dimension == 2 + 2 * 1 + 2
    only_heading = _encodings((EndCondition(1.0), EndCondition()))[0]
    assert only_heading.dimension == 1 + 2 * 4


def test_end_conditions_that_cannot_be_met_say_which() -> None:
    start, goal, box = np.zeros(2), np.ones(2), np.zeros((10, 2))
    with pytest.raises(EndConditionError, match="straight") as straight:
        CubicSegments(start, goal, 5, box, (EndCondition(0.0, 0.5), EndCondition()))
    assert (straight.value.end, straight.value.field) == ("start", "curvature")
    with pytest.raises(EndConditionError) as headless:
        BezierCurve(start, goal, 5, box, (EndCondition(), EndCondition(None, 0.1)))
    assert (headless.value.end, headless.value.field) == ("goal", "curvature")
    with pytest.raises(EndConditionError) as crowded:
        BezierCurve(start, goal, 2, np.zeros((4, 2)), ENDS)
    assert crowded.value.field == "control_points"


@pytest.mark.parametrize(
    ("override", "field"),
    [
        (
            {"method": "cubic_segments", "start_heading": 0.0, "start_curvature": 0.1},
            "start_curvature",
        ),
        ({"goal_curvature": 0.1}, "goal_curvature"),
        (
            {
                "method": "bezier",
                "control_point_count": 5,
                **{f"{e}_{p}": 0.1 for e in ("start", "goal") for p in ("heading", "curvature")},
            },
            "control_point_count",
        ),
        (
            {"method": "cubic_segments", "waypoints": 1, "start_heading": 0.0, "goal_heading": 0.0},
            "waypoints",
        ),
        ({"start_heading": math.inf}, "start_heading"),
    ],
)
def test_bad_end_conditions_name_the_field(paper_map: GridMap, override: dict, field: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(PlanningError) as error:
        plan(paper_map, (5, 5), (155, 155), PlanSettings(seed=1, **override))
    assert error.value.field == field


@pytest.mark.parametrize("method", ["bezier", "composite", "cubic_segments", "auto"])
def test_the_path_leaves_and_arrives_along_the_requested_headings(
    paper_map: GridMap, method: str
) -> None:
    start, goal = CASES["I"]
    settings = PlanSettings(
        seed=2,
        method=method,
        start_heading=0.4,
        goal_heading=1.3,
        **QUICK,  # type: ignore[arg-type]
    )
    result = plan(paper_map, start, goal, settings)
    assert result.feasible and result.status == "succeeded"
    assert _wrapped(result.heading[0] - 0.4) < 1e-9 and _wrapped(result.heading[-1] - 1.3) < 1e-9
    assert _wrapped(result.poses[0, 2] - 0.4) < 1e-9 and _wrapped(result.poses[-1, 2] - 1.3) < 1e-9


@pytest.mark.parametrize("method", ["bezier", "composite", "cubic_segments", "auto"])
def test_headings_against_the_route_are_held_never_turned_round(
    paper_map: GridMap, method: str
) -> None:
    """Facing away from the goal at both ends (the goal heading points off the map): whatever
    the verdict, the path leaves and arrives along the headings asked for, and says why when
    it is infeasible."""
    start, goal = CASES["I"]
    settings = PlanSettings(
        seed=2,
        method=method,
        start_heading=-2.4,
        goal_heading=-2.4,
        **QUICK,  # type: ignore[arg-type]
    )
    result = plan(paper_map, start, goal, settings)
    assert _wrapped(result.heading[0] + 2.4) < 1e-9 and _wrapped(result.heading[-1] + 2.4) < 1e-9
    assert _wrapped(result.poses[-1, 2] + 2.4) < 1e-9
    if result.status == "infeasible":
        assert "heading -2.4 rad" in result.message


def test_a_moved_control_point_is_projected_ahead_of_its_end() -> None:
    encoding = _encodings(ENDS)[0]
    points = encoding.control_points(encoding.bounds.mean(axis=1))
    behind = points.copy()
    behind[1] = points[0] - (points[1] - points[0])  # the second point moved behind the start
    behind[-2] = points[-1] - (points[-2] - points[-1])
    particle = encoding.project(behind)
    assert np.all(particle >= encoding.bounds[:, 0]) and np.all(particle <= encoding.bounds[:, 1])
    first = encoding.evaluate(encoding.control_points(particle), [0.0, 1.0], 1)
    heading = np.arctan2(first[:, 1], first[:, 0])
    assert _wrapped(heading - [ENDS[0].heading, ENDS[1].heading]).max() < 1e-9
    assert encoding.positions(behind)[0] < 0  # the bare projection would turn it round


@pytest.mark.parametrize("method", ["bezier", "composite"])
def test_a_requested_start_curvature_is_met(paper_map: GridMap, method: str) -> None:
    start, goal = CASES["II"]
    for kappa in (0.0, 0.01, -0.005):
        settings = PlanSettings(seed=3, method=method, start_heading=2.0, start_curvature=kappa)  # type: ignore[arg-type]
        result = plan(paper_map, start, goal, settings)
        assert result.feasible
        assert result.curvature[0] == pytest.approx(kappa, rel=1e-9, abs=1e-12)
        assert _wrapped(result.heading[0] - 2.0) < 1e-9


def _room() -> tuple[GridMap, float]:
    """A 2 m x 1 m room of 5 cm cells, walls all round; the robot's radius is 0.22 m."""
    occupancy = np.zeros((20, 40), dtype=int)
    occupancy[:, 0] = occupancy[:, -1] = 1
    occupancy[0, :] = occupancy[-1, :] = 1
    return GridMap.from_occupancy(occupancy, 0.05), 0.22


def test_a_heading_into_a_wall_is_infeasible_and_says_why() -> None:
    """A robot touching the wall (its disc, radius 0.2 m: the inflated wall's edge is then
    exactly the radius from the wall) cannot leave facing it."""
    grid, _ = _room()
    radius = 0.2
    inflated = grid.inflate(radius)
    edge = 0.05 * np.argmax(~inflated.blocked[10])  # where the inflated west wall ends
    start, goal = (float(edge), 0.5), (1.6, 0.5)
    assert inflated.points_feasible(np.array([start]))[0]
    for method in ("bezier", "composite", "cubic_segments"):
        settings = PlanSettings(
            seed=1,
            method=method,
            inflation_radius=radius,
            start_heading=math.pi,
            **QUICK,  # type: ignore[arg-type]
        )
        result = plan(grid, start, goal, settings)
        assert result.status == "infeasible" and not result.feasible, method
        assert result.violations and result.violations[0][0] < 0.05
        assert _wrapped(result.heading[0] - math.pi) < 1e-9  # held, not dropped
        assert "start heading 3.14159 rad holds the curve" in result.message
        assert "blocked within 0.00625 ahead of the start" in result.message
        away = plan(grid, start, goal, replace(settings, start_heading=0.0))
        assert away.feasible and away.status == "succeeded", method


def _reversals(encoding: BezierCurve, points: np.ndarray) -> list[float]:
    """Where the curve turns back, judged on its profile at 1001 samples (window 0.5)."""
    profile = encoding.profile(points, 1001)
    return turns_back(profile.t, profile.s, profile.heading, 0.5)


def test_a_curve_that_turns_back_is_penalised_and_refused() -> None:
    """A cusp meets any heading (a step along it, then back): the search penalises it like a
    curve wholly inside obstacles, and the verdict refuses it and says where and why."""
    ends = (EndCondition(math.pi), EndCondition())
    encoding = BezierCurve((0.0, 0.0), (4.0, 0.0), 2, np.tile([[-5.0, 5.0]], (4, 1)), ends)
    back = encoding.control_points(np.array([1.0, 3.0, 0.0]))  # P1 (-1, 0), P2 (3, 0)
    turn = encoding.control_points(np.array([1.0, -1.0, 3.0]))  # P2 (-1, 3): a loop
    curve = encoding.sampled(256)
    empty = GridMap(np.zeros((20, 20), dtype=bool), 1.0, (-10.0, -10.0))
    plain = PathCost(empty, curve)
    penalised = PathCost(empty, curve, reversal=29.0)
    penalty = penalised(np.stack([back, turn])) - plain(np.stack([back, turn]))
    length = np.hypot(*(curve.matrix[256:512] @ back).T) @ curve.weights
    assert penalty[0] == pytest.approx(29.0 * length) and penalty[1] == 0.0
    cusps = _reversals(encoding, back)
    assert len(cusps) == 1 and 0.0 <= cusps[0] < 0.5 and not _reversals(encoding, turn)
    settings = PlanSettings(start_heading=math.pi)
    reason = reversal_reason(encoding, cusps, settings)
    assert "turns back on itself" in reason and "the start heading" in reason


def test_a_hook_in_a_slow_stretch_is_a_turn_on_the_spot_too() -> None:
    """Heading east, the curve slows down and turns west a few centimetres on: no two
    neighbouring samples (uniform in t, bunched up where it is slow) differ by 90 degrees,
    but along the arc length it turns by more than 90 degrees within the window."""
    points = np.array([[0.0, 0.0], [0.05, 0.0], [-0.2, -0.02], [-2.0, -0.02], [-2.0, -1.0]])
    encoding = BezierCurve(points[0], points[-1], 3, np.zeros((6, 2)))
    tangent = encoding.evaluate(points, np.linspace(0.0, 1.0, 1001), 1)
    assert not (np.einsum("ij,ij->i", tangent[:-1], tangent[1:]) < 0).any()
    assert _reversals(encoding, points)


def _composite(polygon: np.ndarray) -> Encoding:
    return CompositeCurve.through(polygon, np.zeros((56, 2)))


def _single(polygon: np.ndarray) -> Encoding:
    return BezierCurve(polygon[0], polygon[-1], len(polygon) - 2, np.zeros((2 * len(polygon), 2)))


@pytest.mark.parametrize(
    ("encoding_of", "count", "offset"),
    [(_composite, 30, 0.0), (_single, 31, 1000.0)],
    ids=["composite", "single-degree-30-far-from-origin"],
)
def test_poses_every_resolution_of_arc_length_lie_on_the_curve(
    encoding_of: object, count: int, offset: float
) -> None:
    """On a composite curve's quintic pieces, and on a single curve of a high degree far from
    the origin (where a monomial form would be off by centimetres)."""
    steps = np.random.default_rng(1).normal(size=(count, 2)) + [1.0, 0.3]
    polygon = np.cumsum(steps, axis=0) + offset
    curve = encoding_of(polygon)  # type: ignore[operator]
    poses = along_arc_length(curve.pieces(polygon), 0.05)
    dense = curve.profile(polygon, 400_001 if count < 31 else 100_001)
    total = dense.s[-1]
    assert len(poses) == math.floor(total / 0.05) + 1 + (total % 0.05 > 1e-9)
    stations = np.minimum(np.arange(len(poses)) * 0.05, total)
    t = np.interp(stations, dense.s, dense.t)
    np.testing.assert_allclose(poses[:, :2], curve.evaluate(polygon, t, 0), atol=1e-5)
    np.testing.assert_allclose(poses[[0, -1], :2], polygon[[0, -1]], atol=1e-12)
    tangent = curve.evaluate(polygon, t, 1)
    assert _wrapped(poses[:, 2] - np.arctan2(tangent[:, 1], tangent[:, 0])).max() < 1e-5


def test_quaternions_round_trip_and_bad_ones_are_refused() -> None:
    yaws = np.linspace(-math.pi, math.pi, 13)
    for yaw, q in zip(yaws, yaw_quaternion(yaws), strict=True):
        assert q[0] == q[1] == 0.0 and np.linalg.norm(q) == pytest.approx(1.0)
        assert _wrapped(quaternion_yaw(*q) - yaw) < 1e-12
    assert quaternion_yaw(0.0, 0.0, 2**-0.5, 2**-0.5 * 1.001) == pytest.approx(
        math.pi / 2, abs=1e-3
    )
    for bad in ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 1.0)):
        with pytest.raises(ValueError, match="unit quaternion"):
            quaternion_yaw(*bad)


def _ros_pose(x: float, y: float, yaw: float) -> dict:  # type: ignore[type-arg]
    qx, qy, qz, qw = yaw_quaternion(yaw).tolist()
    return {
        "position": {"x": x, "y": y, "z": 0.0},
        "orientation": {"x": qx, "y": qy, "z": qz, "w": qw},
    }


def test_a_ros_pose_in_gives_its_quaternion_back_in_the_nav_msgs_path() -> None:
    request = PlanRequest.model_validate(
        {
            "map": {"builtin": "paper_fig3"},
            "start": _ros_pose(5, 5, 0.7),
            "goal": _ros_pose(155, 155, 0.9),
            "optimizer": {"seed": 4, **QUICK},
            "ros": {"frame_id": "odom", "path_resolution": 2.5},
        }
    )
    assert request.start.heading == pytest.approx(0.7, abs=1e-12)
    prepared = prepare_plan(request)
    result = plan(prepared.grid, prepared.start, prepared.goal, prepared.settings)
    assert result.feasible
    body = PlanResult.from_plan(result, request.kinematics).model_dump(mode="json")
    path = body["nav_msgs_path"]
    assert path["header"]["frame_id"] == "odom" and path["header"]["stamp"] == {
        "sec": 0,
        "nanosec": 0,
    }
    first, last = path["poses"][0]["pose"], path["poses"][-1]["pose"]
    sent_start = _ros_pose(5, 5, 0.7)["orientation"]
    sent_goal = _ros_pose(155, 155, 0.9)["orientation"]
    for got, sent_q in ((first["orientation"], sent_start), (last["orientation"], sent_goal)):
        sign = 1.0 if got["w"] * sent_q["w"] >= 0 else -1.0  # q and -q are one rotation
        for key in "xyzw":
            assert got[key] == pytest.approx(sign * sent_q[key], abs=1e-9)
    assert (first["position"]["x"], first["position"]["y"]) == (5.0, 5.0)
    assert (last["position"]["x"], last["position"]["y"]) == (155.0, 155.0)


def test_the_nav_msgs_path_agrees_with_the_path_samples() -> None:
    request = PlanRequest.model_validate(
        {
            "map": {"builtin": "paper_fig3"},
            "start": {"x": 155, "y": 5, "heading": 1.9, "curvature": 0.01},
            "goal": {"x": 5, "y": 155, "heading": 3.0},
            "curve": {"method": "composite"},
            "optimizer": {"seed": 5, **QUICK},
        }
    )
    prepared = prepare_plan(request)
    result = plan(prepared.grid, prepared.start, prepared.goal, prepared.settings)
    body = PlanResult.from_plan(result, request.kinematics).model_dump(mode="json")
    poses = body["nav_msgs_path"]["poses"]
    assert all(p["header"]["frame_id"] == "map" for p in poses)
    xy = np.array([[p["pose"]["position"]["x"], p["pose"]["position"]["y"]] for p in poses])
    yaw = np.array([quaternion_yaw(**p["pose"]["orientation"]) for p in poses])
    path = body["path"]
    s, x, y = (np.asarray(path[k]) for k in ("s", "x", "y"))
    heading = np.unwrap(np.asarray(path["heading"]))
    spacing = 10.0  # the map's cell size, one pose per cell
    stations = np.minimum(np.arange(len(poses)) * spacing, s[-1])
    assert len(poses) == math.ceil(s[-1] / spacing - 1e-6) + 1
    step = float(np.diff(s).max())
    bound = (
        0.5 * float(np.abs(result.curvature).max()) * step**2 + 1e-6
    )  # chord sag between samples
    np.testing.assert_allclose(xy[:, 0], np.interp(stations, s, x), atol=bound)
    np.testing.assert_allclose(xy[:, 1], np.interp(stations, s, y), atol=bound)
    assert _wrapped(yaw - np.interp(stations, s, heading)).max() < 1e-3
    chords = np.hypot(*np.diff(xy, axis=0).T)[:-1]  # a chord is shorter than its arc
    sag = (spacing * float(np.abs(result.curvature).max())) ** 2 / 24
    assert np.all(chords <= spacing + 1e-9) and np.all(chords >= spacing * (1 - sag) - 1e-9)
