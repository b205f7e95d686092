"""Plan a smooth, collision-free path on a grid map: the product's core call (paper III-IV).

``plan(grid, start, goal, settings)`` finds a grid route from start to goal (A* on the map
inflated by the robot radius, pulled taut), then optimises a curve along it with a swarm
optimiser minimising the scale-free cost of Eq. 10 (:mod:`planner_core.planning.cost`). The curve is
one of three encodings (:mod:`planner_core.planning.methods`):

* ``bezier``, the paper's method: one high-degree Bezier curve (P0 = start, Pn = goal);
* ``composite``: a chain of quintic Bezier pieces with C4 joints (a clamped B-spline), whose
  control polygon follows the taut route, for long winding routes on real maps;
* ``cubic_segments``, the paper's comparison method [26].

``method="auto"`` (the default) tries the single Bezier curve when the route has few turns
and falls back to the composite curve when it is not feasible; the result says which was
used. Beyond the paper (its Remark 3 notes the swarm is often trapped in infeasible minima):

* part of the swarm is seeded along the grid route;
* the search counts samples closer than ``clearance`` to an obstacle as infeasible, so the
  curve keeps a small margin instead of grazing corners between samples;
* when the best curve is still infeasible, the planner restarts with a new seed, a larger
  curve (or tighter corners) and a steeper penalty (x3) up to ``max_attempts``, reporting
  every attempt;
* the verdict ``feasible`` always comes from the exact curve check, never from the penalty.

``PlanSettings.paper()`` switches all of that off: the single Bezier curve, random
initialisation, one attempt, no margin, 1001 samples and the weights in map units, as in the
paper.

Poses (``docs/design.md``, "Poses and replanning"): ``start_heading``, ``start_curvature``,
``goal_heading`` and ``goal_curvature`` are held by construction by every encoding
(:mod:`planner_core.geometry.ends`); a plan that cannot meet them without a collision is infeasible
and says where. ``warm_start`` continues a previous curve: its part from the point nearest the
start to its end, moved to the new start and goal, checked exactly and kept as it is when
feasible, else repaired by the swarm for ``replan_iterations`` iterations; only when that
fails is a fresh plan made.
:func:`replan` is that call for a previous :class:`PlanResult`. Every result also holds its
poses every ``path_resolution`` of arc length (the ``nav_msgs/Path`` of ROS clients).
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from threadpoolctl import ThreadpoolController

from planner_core.geometry.curves import (
    BezierCurve,
    CubicSegments,
    Curve,
    Encoding,
    SampledCurve,
    joint_jumps,
)
from planner_core.geometry.ends import EndCondition, EndConditionError
from planner_core.geometry.poses import Pose, along_arc_length
from planner_core.maps.collision import CurveCheck, check_pieces, clearance
from planner_core.maps.grid import GridMap
from planner_core.maps.route import NoGridPathError, Route, route
from planner_core.optimize import ALGORITHMS, IterationInfo, OptimizeResult, minimize
from planner_core.planning.cost import CostWeights, PathCost
from planner_core.planning.methods import (
    METHODS,
    Attempt,
    AttemptContext,
    CurveMethod,
    noisy_copies,
)

__all__ = [
    "AttemptReport",
    "NoPathError",
    "PlanProgress",
    "PlanResult",
    "PlanSettings",
    "PlanningError",
    "check_settings",
    "plan",
    "replan",
    "validate_endpoints",
]

FloatArray = NDArray[np.float64]
PlanStatus = Literal["succeeded", "infeasible", "stopped", "time_budget_exhausted"]
MethodName = Literal["auto", "bezier", "composite", "cubic_segments"]

AUTO_BEZIER_ATTEMPTS = 2
ROUTE_MARGIN_CELLS = 2.0
OUTPUT_SPACING_CELLS = 0.5
MAX_OUTPUT_SAMPLES = 100_001
MIN_TAIL_CELLS = 2.0
AHEAD_CELLS = 10.0
REVERSAL_SAMPLES = 1001
CONTINUATION_STREAM = 2**32 - 1  # a spawn key no attempt's stream has (they count from 0)
ENDS = ("start", "goal")


class PlanningError(ValueError):
    """A request that cannot be planned, with the field at fault in ``field``."""

    def __init__(self, message: str, field: str) -> None:
        super().__init__(message)
        self.field = field


class NoPathError(PlanningError):
    """No chain of free cells joins the start to the goal, so no feasible path exists."""


@dataclass(frozen=True)
class PlanSettings:
    """Every setting of a plan; the defaults are the paper's where it gives one.

    Attributes:
        method: ``"auto"``, ``"bezier"`` (the paper's single curve), ``"composite"`` (C4
            quintic pieces) or ``"cubic_segments"`` (the paper's comparison method [26]).
        control_points: n + 1 of the single Bezier curve's first attempt (paper: 7).
        waypoints: way points of the cubic-segments method.
        max_pieces: most quintic pieces of a composite curve.
        swarm_size, iterations: S and kmax (paper: 50 and 100).
        algorithm: registry name; None means ``improved_pso`` (``mdpso`` for cubic segments).
        algorithm_options: overrides of the algorithm's default options.
        weights: Eq. 10 weights, the penalty ratio and the length scale (paper: 1, 10000, 1000,
            30; the length scale ``cell_size / 10``).
        samples: samples of the returned path and profiles; None: 1001, or one per half cell
            of path where that is more.
        search_samples: samples per curve during the search; None: the method's choice (256
            for the single curve, 1001 in paper mode, about one per 1.5 cells of route for
            the composite curve).
        search_precision: float32 (``"single"``, about 1.7x faster) or float64 arithmetic in
            the search's cost; the returned cost and every check are always float64.
        clearance: margin (map units) the search keeps from obstacles and the map edge; None
            means 5 % of the cell size (0.5 units on ``paper_fig3``).
        curvature_derivative: ``"dt"`` or ``"ds"`` in the cost (``docs/design.md``).
        bounds_margin: how far beyond the map edges the free points of the single curve and
            the segments may go; None means a quarter of the map's larger side.
        route_margin: how far from obstacles the grid route keeps where it can; None means
            the robot radius, at least 2 cells.
        initialization: ``"grid_path"`` (part of the swarm along the route) or ``"random"``.
        grid_fraction: share of the swarm seeded along the route.
        grid_noise: standard deviation of the seeding noise, in cells (composite curve: in
            quarters of each control point's box).
        max_attempts: attempts in all (1 = no restarts).
        degree_step: control points added at each restart of the single curve.
        penalty_growth: each restart multiplies the penalty ratio by this, so a swarm that
            settled in an infeasible minimum meets a steeper penalty next time (1 = constant).
        max_control_points: cap on the control points of a single curve.
        initial_control_points: a warm start (e.g. the previous plan), fitted to each
            attempt's curve with the new endpoints, seeding a quarter of the swarm.
        max_curvature: optional limit on max |kappa| (1 / minimum turning radius): the search
            is steered below it and the result says whether it holds.
        inflation_radius: robot radius; cells within it of an obstacle are blocked.
        time_budget_s: stop with the best curve so far after this many seconds.
        seed: seeds every random stream (None: fresh entropy, echoed in the result).
        tolerance: how deep (map units) the exact check lets a curve touch a blocked cell.
        start_heading, goal_heading: the path's heading at the start and the goal (radians,
            counter-clockwise from +x, ROS yaw); None leaves it free.
        start_curvature, goal_curvature: its signed curvature there (1 / map unit; needs
            the heading); the cubic segments are straight at both ends, so only 0 there.
        warm_start: a previous curve to continue (``replan``): its part from the point
            nearest ``start`` to its end seeds the plan; its method is the plan's.
        replan_iterations: iterations of the swarm that repairs a continued curve where
            its remaining part, moved to the new start, collides.
        path_resolution: arc length between the result's poses (None: the map's cell size).
        frame_id: the frame the result's coordinates are in (the ROS output's header).
    """

    method: MethodName = "auto"
    control_points: int = 7
    waypoints: int = 5
    max_pieces: int = 64
    swarm_size: int = 50
    iterations: int = 100
    algorithm: str | None = None
    algorithm_options: dict[str, Any] = field(default_factory=dict)
    weights: CostWeights = field(default_factory=CostWeights)
    samples: int | None = None
    search_samples: int | None = None
    search_precision: Literal["single", "double"] = "single"
    clearance: float | None = None
    curvature_derivative: Literal["dt", "ds"] = "dt"
    bounds_margin: float | None = None
    route_margin: float | None = None
    initialization: Literal["grid_path", "random"] = "grid_path"
    grid_fraction: float = 0.5
    grid_noise: float = 0.5
    max_attempts: int = 4
    degree_step: int = 2
    penalty_growth: float = 3.0
    max_control_points: int = 25
    initial_control_points: tuple[tuple[float, float], ...] | None = None
    max_curvature: float | None = None
    inflation_radius: float = 0.0
    time_budget_s: float | None = None
    seed: int | None = None
    tolerance: float = 1e-6
    start_heading: float | None = None
    start_curvature: float | None = None
    goal_heading: float | None = None
    goal_curvature: float | None = None
    warm_start: Curve | None = None
    replan_iterations: int = 20
    path_resolution: float | None = None
    frame_id: str = "map"

    @classmethod
    def paper(cls, **overrides: Any) -> PlanSettings:
        """The paper's exact method: one Bezier curve, random start, one attempt, no margin,
        1001 samples, the weights in map units."""
        base = cls(
            method="bezier",
            weights=CostWeights(length_scale=1.0),
            initialization="random",
            max_attempts=1,
            clearance=0.0,
            search_samples=1001,
            search_precision="double",
            bounds_margin=0.0,
        )
        return replace(base, **overrides)

    def clearance_for(self, grid: GridMap) -> float:
        """The search margin on ``grid`` (the default scales with the cell size)."""
        return 0.05 * grid.cell_size if self.clearance is None else float(self.clearance)

    def route_margin_for(self, grid: GridMap) -> float:
        """How far the grid route keeps from obstacles where it can (map units)."""
        if self.route_margin is None:
            return max(ROUTE_MARGIN_CELLS * grid.cell_size, self.inflation_radius)
        return float(self.route_margin)

    def algorithm_for(self, method: CurveMethod) -> str:
        """The algorithm a method's attempts use."""
        return self.algorithm if self.algorithm is not None else method.default_algorithm

    @property
    def ends(self) -> tuple[EndCondition, EndCondition]:
        """The start and goal conditions."""
        return (
            EndCondition(self.start_heading, self.start_curvature),
            EndCondition(self.goal_heading, self.goal_curvature),
        )

    def resolution_for(self, grid: GridMap) -> float:
        """Arc length between the result's poses on ``grid``."""
        return grid.cell_size if self.path_resolution is None else float(self.path_resolution)

    @property
    def algorithm_name(self) -> str:
        """The algorithm of the requested method (``auto``: of its single curve)."""
        name = "bezier" if self.method == "auto" else self.method
        return self.algorithm_for(METHODS[name])


@dataclass(frozen=True)
class PlanProgress:
    """What a plan's callback sees after each iteration."""

    attempt: int
    attempts: int
    iteration: int
    iterations: int
    best_cost: float
    elapsed_s: float


@dataclass(frozen=True)
class AttemptReport:
    """One optimiser run of a plan; ``cost`` is its best search cost, with its own penalty.

    ``control_points`` is K of the attempt's curve (the way points plus the ends for cubic
    segments), ``pieces`` its Bezier pieces; ``continued``: the run refined a previous
    curve's remaining part (``warm_start``).
    """

    method: str
    control_points: int
    pieces: int
    penalty_ratio: float
    cost: float
    feasible: bool
    iterations: int
    status: str
    elapsed_s: float
    continued: bool = False


@dataclass(frozen=True)
class PlanResult:
    """A planned path with its profiles, cost, verdict and provenance.

    The path arrays are aligned: ``t`` (curve parameter in [0, 1]), ``x``, ``y``, ``s`` (arc
    length), ``heading`` (radians), ``curvature`` (signed, 1/unit), ``curvature_derivative``
    (d kappa / dt) and ``curvature_derivative_ds`` (d kappa / ds). ``cost`` is J of Eq. 10 for
    the returned curve at ``samples`` samples, its penalty by Definition 1 (no margin);
    ``history`` is the best search cost (margin included) per iteration of the chosen attempt.
    ``feasible`` is the exact verdict; ``min_clearance`` is the distance to the nearest
    blocked cell of the map as given (before inflation). ``method`` is the curve used (for
    ``auto``: the single curve or the composite one); ``segments`` are the Bezier pieces of a
    composite curve or of cubic segments, ``knots`` the composite curve's knot vector, and
    the joint jumps say how much curvature and ``d kappa / ds`` jump where pieces meet.
    ``grid_length`` is the length of the 8-connected grid route between cell centres (0,
    with an empty ``grid_path``, for a continued curve, which needs no route). ``poses`` are
    ``(x, y, yaw)`` every ``path_resolution`` of arc length and at the goal, in ``frame_id``;
    ``continued`` says the curve continues ``warm_start`` (no fresh plan was needed).
    ``reversals`` are the parameters where a curve with end conditions turns back on itself
    (a cusp); such a curve is ``infeasible`` even when collision-free.
    """

    control_points: FloatArray
    t: FloatArray
    x: FloatArray
    y: FloatArray
    s: FloatArray
    heading: FloatArray
    curvature: FloatArray
    curvature_derivative: FloatArray
    curvature_derivative_ds: FloatArray
    cost: dict[str, float]
    feasible: bool
    violations: list[tuple[float, float, int]]
    min_clearance: float
    max_curvature: float
    within_curvature_limit: bool
    history: FloatArray
    seed: int
    algorithm: str
    method: str
    requested_method: str
    poses: FloatArray
    path_resolution: float
    frame_id: str
    continued: bool
    reversals: list[float]
    iterations: int
    status: PlanStatus
    message: str
    elapsed_s: float
    attempts: list[AttemptReport]
    grid_path: list[int]
    grid_length: float
    segments: FloatArray | None = None
    knots: FloatArray | None = None
    joint_curvature_jumps: FloatArray | None = None
    joint_curvature_derivative_jumps: FloatArray | None = None

    @property
    def curve(self) -> Curve:
        """The returned curve as data (what :func:`replan` continues)."""
        return Curve.of(self.method, self.control_points, self.knots)


def validate_endpoints(
    grid: GridMap, start: ArrayLike, goal: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Start and goal as arrays; PlanningError naming which one is outside, blocked or equal."""
    points = {}
    for name, value in (("start", start), ("goal", goal)):
        point = np.asarray(value, dtype=np.float64).reshape(-1)
        if point.size != 2 or not np.all(np.isfinite(point)):
            raise PlanningError(f"{name} must be two finite numbers, got {value!r}", name)
        if grid.cell_of(point[0], point[1]) < 0:
            x_min, x_max, y_min, y_max = grid.extent
            raise PlanningError(
                f"{name} ({point[0]:g}, {point[1]:g}) is outside the map "
                f"[{x_min:g}, {x_max:g}) x [{y_min:g}, {y_max:g})",
                name,
            )
        if not grid.points_feasible(point[None])[0]:
            cell = int(grid.cell_of(point[0], point[1]))
            raise PlanningError(
                f"{name} ({point[0]:g}, {point[1]:g}) is in blocked cell {cell}", name
            )
        points[name] = point
    if np.allclose(points["start"], points["goal"], rtol=0, atol=1e-9):
        raise PlanningError("start and goal are the same point", "goal")
    return points["start"], points["goal"]


def check_settings(settings: PlanSettings, grid: GridMap) -> None:
    """PlanningError naming the first setting out of range for this map."""
    methods = ("auto", *METHODS)
    checks = [
        (settings.method in methods, "method", f"one of {list(methods)}"),
        (
            3 <= settings.control_points <= settings.max_control_points,
            "control_points",
            f"between 3 and max_control_points ({settings.max_control_points})",
        ),
        (1 <= settings.waypoints <= 50, "waypoints", "between 1 and 50"),
        (settings.max_pieces >= 1, "max_pieces", ">= 1"),
        (settings.swarm_size >= 2, "swarm_size", ">= 2"),
        (settings.iterations >= 1, "iterations", ">= 1"),
        (settings.samples is None or settings.samples >= 2, "samples", ">= 2"),
        (
            settings.search_samples is None or settings.search_samples >= 2,
            "search_samples",
            ">= 2",
        ),
        (settings.search_precision in ("single", "double"), "search_precision", "single or double"),
        (
            0 <= settings.clearance_for(grid) < grid.cell_size / 2,
            "clearance",
            f"in [0, cell_size / 2) = [0, {grid.cell_size / 2:g})",
        ),
        (settings.route_margin_for(grid) >= 0, "route_margin", ">= 0"),
        (0 <= settings.grid_fraction <= 1, "grid_fraction", "in [0, 1]"),
        (settings.grid_noise >= 0, "grid_noise", ">= 0"),
        (settings.max_attempts >= 1, "max_attempts", ">= 1"),
        (settings.degree_step >= 0, "degree_step", ">= 0"),
        (settings.penalty_growth >= 1, "penalty_growth", ">= 1"),
        (settings.bounds_margin is None or settings.bounds_margin >= 0, "bounds_margin", ">= 0"),
        (settings.tolerance > 0, "tolerance", "> 0"),
        (settings.replan_iterations >= 1, "replan_iterations", ">= 1"),
        (
            settings.path_resolution is None
            or (math.isfinite(settings.path_resolution) and settings.path_resolution > 0),
            "path_resolution",
            "> 0",
        ),
    ]
    for name in ("start_heading", "start_curvature", "goal_heading", "goal_curvature"):
        value = getattr(settings, name)
        checks.append((value is None or math.isfinite(value), name, "a finite number"))
    for ok, name, expected in checks:
        if not ok:
            raise PlanningError(f"{name} must be {expected}, got {getattr(settings, name)!r}", name)
    _check_ends(settings)
    if settings.warm_start is not None:
        _check_warm_start(settings.warm_start)
    scale = settings.weights.length_scale
    if scale is not None and not (math.isfinite(scale) and scale > 0):
        raise PlanningError(f"length_scale must be > 0, got {scale!r}", "length_scale")
    names = [settings.algorithm_for(m) for m in _requested_methods(settings)]
    for name in names:
        if name not in ALGORITHMS:
            raise PlanningError(
                f"algorithm must be one of {sorted(ALGORITHMS)}, got {name!r}", "algorithm"
            )
        try:
            ALGORITHMS[name].options(settings.algorithm_options)
        except ValueError as exc:
            raise PlanningError(str(exc), "algorithm_options") from exc


def _check_ends(settings: PlanSettings) -> None:
    """PlanningError naming the end condition (or the curve size) no method can meet."""
    fixed = 0
    for end, condition in zip(ENDS, settings.ends, strict=True):
        if condition.heading is None and condition.curvature is not None:
            raise PlanningError(f"{end}_curvature needs {end}_heading", f"{end}_curvature")
        if condition.curvature and settings.method == "cubic_segments":
            raise PlanningError(
                f"{end}_curvature {condition.curvature:g} cannot be met by cubic_segments, "
                f"whose end legs are straight (curvature 0)",
                f"{end}_curvature",
            )
        fixed += (condition.heading is not None) + (condition.curvature is not None)
    if settings.method in ("auto", "bezier") and settings.control_points - 2 < fixed:
        raise PlanningError(
            f"control_points must be at least {fixed + 2} for the end conditions, which fix "
            f"{fixed} inner control points; got {settings.control_points}",
            "control_points",
        )
    headings = sum(condition.heading is not None for condition in settings.ends)
    if settings.method == "cubic_segments" and settings.waypoints < headings:
        raise PlanningError(
            f"waypoints must be at least {headings} for the end headings, got {settings.waypoints}",
            "waypoints",
        )


def _check_warm_start(curve: Curve) -> None:
    """PlanningError (field ``warm_start``) for a curve that is not one of its method's."""
    fewest = {"bezier": 3, "cubic_segments": 2, "composite": 6}
    if curve.method not in fewest:
        raise PlanningError(
            f"warm_start method must be one of {sorted(fewest)}, got {curve.method!r}",
            "warm_start",
        )
    points = curve.points
    if len(points) < fewest[curve.method] or not np.all(np.isfinite(points)):
        raise PlanningError(
            f"warm_start needs at least {fewest[curve.method]} finite control points for "
            f"{curve.method}, got {len(points)}",
            "warm_start",
        )
    if curve.method != "composite":
        return
    knots = np.asarray(curve.knots if curve.knots is not None else [], dtype=np.float64)
    clamped = (
        knots.size == len(points) + 6
        and bool(np.all(np.isfinite(knots)))
        and bool(np.all(np.diff(knots) >= 0))
        and bool(np.all(knots[:6] == 0.0))
        and bool(np.all(knots[-6:] == 1.0))
        and bool(np.all(np.diff(knots[5:-5]) > 0))
    )
    if not clamped:
        raise PlanningError(
            f"warm_start of a composite curve needs its clamped knot vector of "
            f"{len(points) + 6} knots (6 zeros, increasing inner knots, 6 ones)",
            "warm_start",
        )


def _requested_methods(settings: PlanSettings) -> list[CurveMethod]:
    if settings.method == "auto":
        return [METHODS["bezier"], METHODS["composite"]]
    return [METHODS[settings.method]]


def first_encoding(
    grid: GridMap, start: ArrayLike, goal: ArrayLike, settings: PlanSettings
) -> Encoding | None:
    """The first attempt's curve encoding (its ``dimension`` is the particle's size).

    None where the curve's size follows the grid route (``composite``, and ``auto``, which
    picks its method by the route).
    """
    methods = _requested_methods(settings)
    if len(methods) != 1 or methods[0].follows_route:
        return None
    start_point = np.asarray(start, dtype=np.float64)
    goal_point = np.asarray(goal, dtype=np.float64)
    context = _context(grid, start_point, goal_point, None, settings)
    return methods[0].encoding(context, 0, None)


def _method_plan(settings: PlanSettings, found: Route) -> list[tuple[CurveMethod, int]]:
    """The methods to try, in order, with their number of attempts.

    ``auto`` tries the single Bezier curve first (at most two attempts) when the taut route
    turns no more often than the curve has control points, and the composite curve otherwise
    or when the single curve stays infeasible.
    """
    if settings.method != "auto":
        return [(METHODS[settings.method], settings.max_attempts)]
    composite = (METHODS["composite"], settings.max_attempts)
    turns = len(found.polyline) - 2
    if turns <= settings.control_points:
        return [(METHODS["bezier"], min(AUTO_BEZIER_ATTEMPTS, settings.max_attempts)), composite]
    return [composite]


@dataclass
class _Outcome:
    """One attempt's result, kept while the attempts go on: the curve it returns and its
    verdict, and the verdict of the optimised curve (another when that one collided)."""

    encoding: Encoding
    result: OptimizeResult
    positions: FloatArray
    check: CurveCheck
    searched_positions: FloatArray
    searched: CurveCheck
    within: bool
    forward: bool = True

    @property
    def fallback(self) -> bool:
        """True when the optimised curve collided and the seeded one is kept instead."""
        return self.check is not self.searched

    @property
    def rank(self) -> int:
        """0 an optimised curve that is feasible, keeps the curvature limit and does not turn
        back; 1 a seeded one (attempts go on, and it is kept in case none does better); 2
        anything else."""
        if not (self.check.feasible and self.within and self.forward):
            return 2
        return 1 if self.fallback else 0


def plan(
    grid: GridMap,
    start: ArrayLike,
    goal: ArrayLike,
    settings: PlanSettings | None = None,
    callback: Callable[[PlanProgress], bool | None] | None = None,
) -> PlanResult:
    """Plan a smooth path from ``start`` to ``goal``; see the module docstring.

    BLAS runs single-threaded inside (the search's matrix products are small: threads only
    contend, and on a busy machine they slow a plan several times over).

    Raises:
        PlanningError: a bad start, goal or setting (``.field`` names it).
        NoPathError: no free cell path joins start and goal, so no feasible path exists.
    """
    with _blas_controller().limit(limits=1, user_api="blas"):
        return _plan(grid, start, goal, settings or PlanSettings(), callback)


@functools.cache
def _blas_controller() -> ThreadpoolController:
    """The process's thread pools, found once (looking them up costs milliseconds, as much
    as a short replan's search)."""
    return ThreadpoolController()


def replan(
    grid: GridMap,
    previous: PlanResult,
    pose: Pose,
    settings: PlanSettings | None = None,
    goal: ArrayLike | None = None,
    callback: Callable[[PlanProgress], bool | None] | None = None,
) -> PlanResult:
    """Plan again from the robot's ``pose`` to ``goal`` (default: ``previous``'s goal),
    continuing ``previous``'s curve (``docs/design.md``, "Poses and replanning").

    ``settings`` are those of the plan (``warm_start``, ``start_heading`` and
    ``start_curvature`` are taken from ``previous`` and ``pose``); the map's derived fields
    are reused as long as ``grid`` is the same map object.
    """
    base = settings or PlanSettings()
    target = previous.control_points[-1] if goal is None else goal
    continued = replace(
        base,
        warm_start=previous.curve,
        start_heading=pose.heading,
        start_curvature=pose.curvature,
    )
    return plan(grid, pose.xy, target, continued, callback)


def _plan(
    grid: GridMap,
    start: ArrayLike,
    goal: ArrayLike,
    settings: PlanSettings,
    callback: Callable[[PlanProgress], bool | None] | None,
) -> PlanResult:
    started = time.perf_counter()
    check_settings(settings, grid)
    planning_grid = grid.inflate(settings.inflation_radius)
    start_xy, goal_xy = validate_endpoints(planning_grid, start, goal)
    sequence = np.random.SeedSequence(settings.seed)
    seed = int(sequence.entropy)  # type: ignore[arg-type]
    deadline = None if settings.time_budget_s is None else started + settings.time_budget_s
    reports: list[AttemptReport] = []
    notes: list[str] = []
    if settings.warm_start is not None:
        child = np.random.SeedSequence(sequence.entropy, spawn_key=(CONTINUATION_STREAM,))
        continued = _continue(planning_grid, start_xy, goal_xy, settings, child, callback, deadline)
        if continued is None:
            notes.append("the previous curve has no part left after the start: planned afresh")
        else:
            outcome, context, report = continued
            reports.append(report)
            status = outcome.result.status
            if status != "succeeded" or outcome.rank < 2:
                stop = None if status == "succeeded" else status
                return _assemble(
                    grid, planning_grid, outcome, settings, context, reports, seed, started, stop
                )  # type: ignore[arg-type]
            notes.append("the previous curve's remaining part collides: planned afresh")
    found, narrow = _find_route(grid, planning_grid, start_xy, goal_xy, settings)
    context = _context(planning_grid, start_xy, goal_xy, found, settings)
    context.notes.extend(notes)
    schedule = _method_plan(settings, found)
    if narrow is not None:
        context.notes.append(narrow)
        schedule = [(schedule[-1][0], 1)]
    total = sum(count for _, count in schedule)
    children = iter(sequence.spawn(total))
    best: tuple[tuple[int, float], _Outcome] | None = None
    stop_reason: PlanStatus | None = None
    number = 0

    for method, attempts in schedule:
        previous: Attempt | None = None
        for attempt in range(attempts):
            number += 1
            outcome = _attempt(
                method,
                context,
                settings,
                attempt,
                previous,
                np.random.default_rng(next(children)),
                _relay(callback, number, total, started),
                None if deadline is None else max(deadline - time.perf_counter(), 0.0),
            )
            result = outcome.result
            reports.append(
                _report(outcome, settings.weights.penalty_ratio * settings.penalty_growth**attempt)
            )
            rank = (outcome.rank, float(result.fun))
            if best is None or rank < best[0]:
                best = (rank, outcome)
            previous = Attempt(outcome.encoding, outcome.searched_positions, outcome.searched)
            if result.status != "succeeded":
                stop_reason = result.status  # type: ignore[assignment]
                break
            if outcome.rank == 0:
                break
            if deadline is not None and time.perf_counter() >= deadline:
                stop_reason = "time_budget_exhausted"
                break
        if stop_reason is not None or (best is not None and best[0][0] == 0):
            break

    assert best is not None
    return _assemble(
        grid, planning_grid, best[1], settings, context, reports, seed, started, stop_reason
    )


def _context(
    grid: GridMap,
    start: FloatArray,
    goal: FloatArray,
    found: Route | None,
    settings: PlanSettings,
    tail_length: float = 0.0,
) -> AttemptContext:
    warm = settings.initial_control_points
    return AttemptContext(
        grid=grid,
        start=start,
        goal=goal,
        route=found,
        control_points=settings.control_points,
        waypoints=settings.waypoints,
        degree_step=settings.degree_step,
        max_control_points=settings.max_control_points,
        max_pieces=settings.max_pieces,
        bounds_margin=settings.bounds_margin,
        warm_start=None if warm is None else np.asarray(warm, dtype=np.float64),
        tolerance=settings.tolerance,
        ends=settings.ends,
        tail_length=tail_length,
    )


def _report(outcome: _Outcome, penalty_ratio: float, continued: bool = False) -> AttemptReport:
    result = outcome.result
    return AttemptReport(
        outcome.encoding.method,
        outcome.encoding.count,
        len(outcome.encoding.breaks) - 1,
        penalty_ratio,
        float(result.fun),
        outcome.searched.feasible,
        result.nit,
        result.status,
        result.elapsed_s,
        continued,
    )


def _continue(
    grid: GridMap,
    start: FloatArray,
    goal: FloatArray,
    settings: PlanSettings,
    child: np.random.SeedSequence,
    callback: Callable[[PlanProgress], bool | None] | None,
    deadline: float | None,
) -> tuple[_Outcome, AttemptContext, AttemptReport] | None:
    """Continue ``settings.warm_start`` from ``start`` (``docs/design.md``, "Poses and
    replanning"): its part from the point nearest the start, its ends moved to the new
    ones and held to the end conditions. Kept as it is when the exact check passes (no
    search: the path does not change where nothing forces it to); otherwise repaired by a
    swarm seeded around it (the first particle exactly at it) for ``replan_iterations``.
    None when no part of at least ``MIN_TAIL_CELLS`` cells is left, or the part left cannot
    carry the end conditions (a fresh plan follows)."""
    assert settings.warm_start is not None
    method = METHODS[settings.warm_start.method]
    previous = method.curve(settings.warm_start)
    points = settings.warm_start.points
    t = previous.nearest(points, start)
    if t >= 1.0:
        return None
    tail = previous.tail(points, t)
    length = float(np.linalg.norm(np.diff(tail.points, axis=0), axis=1).sum())
    if length < MIN_TAIL_CELLS * grid.cell_size:
        return None
    context = _context(grid, start, goal, None, settings, length)
    try:
        encoding, centre = method.resume(context, tail)
    except EndConditionError:
        return None
    began = time.perf_counter()
    samples = settings.search_samples or method.search_samples(encoding, context)
    objective = _objective(encoding, samples, settings, grid, settings.weights.penalty_ratio)
    algorithm = settings.algorithm_for(method)
    check = _exact_check(grid, encoding, centre, settings)
    if (
        check.feasible
        and _forward(encoding, centre, grid)
        and _within_limit(encoding, centre, settings)
    ):
        value = float(objective(centre[None])[0])
        kept = OptimizeResult(
            x=centre,
            fun=value,
            history=np.array([value]),
            nit=0,
            nfev=1,
            seed=None,
            algorithm=algorithm,
            message="the remaining part is feasible: kept as it is",
            elapsed_s=time.perf_counter() - began,
        )
        outcome = _Outcome(encoding, kept, centre, check, centre, check, True)
    else:
        rng = np.random.default_rng(child)
        lower, upper = encoding.bounds[:, 0], encoding.bounds[:, 1]
        spread = np.minimum(0.25 * (upper - lower), grid.cell_size) * settings.grid_noise
        initial = np.clip(noisy_copies(centre, settings.swarm_size, spread, rng), lower, upper)
        outcome = _search(
            encoding,
            objective,
            initial,
            settings,
            grid,
            settings.replan_iterations,
            algorithm,
            rng,
            _relay(callback, 1, 1, time.perf_counter()),
            None if deadline is None else max(deadline - time.perf_counter(), 0.0),
        )
    return outcome, context, _report(outcome, settings.weights.penalty_ratio, continued=True)


def _find_route(
    grid: GridMap,
    planning_grid: GridMap,
    start: FloatArray,
    goal: FloatArray,
    settings: PlanSettings,
) -> tuple[Route, str | None]:
    """The route on the planning grid; or, when only passages narrower than the robot join
    start and goal, the route on the map as given and a note saying so (the plan is then one
    attempt whose verdict, on the planning grid, is infeasible where the robot does not fit).

    Raises:
        NoPathError: no route even on the map as given.
    """
    margin = settings.route_margin_for(planning_grid)
    try:
        return route(planning_grid, start, goal, margin), None
    except NoGridPathError as exc:
        if planning_grid is grid:
            raise NoPathError(str(exc), "goal") from exc
        try:
            found = route(grid, start, goal, margin)
        except NoGridPathError:
            raise NoPathError(str(exc), "goal") from exc
    return found, (
        f"start and goal are joined only through passages narrower than the robot "
        f"(inflation_radius {settings.inflation_radius:g}): the curve follows the map's "
        "narrowest route and collides where the robot does not fit"
    )


def _relay(
    callback: Callable[[PlanProgress], bool | None] | None,
    number: int,
    total: int,
    started: float,
) -> Callable[[IterationInfo], bool | None]:
    def relay(info: IterationInfo) -> bool | None:
        if callback is None:
            return None
        return callback(
            PlanProgress(
                number,
                total,
                info.iteration,
                info.iterations,
                float(info.best_cost[0]),
                time.perf_counter() - started,
            )
        )

    return relay


def _attempt(
    method: CurveMethod,
    context: AttemptContext,
    settings: PlanSettings,
    attempt: int,
    previous: Attempt | None,
    rng: np.random.Generator,
    relay: Callable[[IterationInfo], bool | None],
    remaining: float | None,
) -> _Outcome:
    """One optimiser run of ``method``: encoding, seeded swarm, search, exact verdict."""
    encoding = method.encoding(context, attempt, previous)
    initial = None
    if settings.initialization == "grid_path":
        initial = method.seeds(
            encoding, context, rng, settings.swarm_size, settings.grid_fraction, settings.grid_noise
        )
    samples = settings.search_samples or method.search_samples(encoding, context)
    ratio = settings.weights.penalty_ratio * settings.penalty_growth**attempt
    return _search(
        encoding,
        _objective(encoding, samples, settings, context.grid, ratio),
        initial,
        settings,
        context.grid,
        settings.iterations,
        settings.algorithm_for(method),
        rng,
        relay,
        remaining,
        method.polish,
    )


def _objective(
    encoding: Encoding, samples: int, settings: PlanSettings, grid: GridMap, ratio: float
) -> Callable[[FloatArray], FloatArray]:
    """The search cost of particles of ``encoding`` (with the reversal penalty where end
    conditions hold it)."""
    cost = PathCost(
        grid,
        encoding.sampled(samples),
        replace(settings.weights, penalty_ratio=ratio),
        settings.clearance_for(grid),
        settings.curvature_derivative,
        np.float32 if settings.search_precision == "single" else np.float64,
        settings.max_curvature,
    )
    reversal = _ReversalPenalty(cost.curve, (ratio - 1.0) * settings.weights.length)

    def objective(positions: FloatArray) -> FloatArray:
        points = encoding.control_points(positions)
        if not encoding.layout.constrained:
            return cost(points)
        return cost(points) + reversal(points)

    return objective


Polish = Callable[[Encoding, FloatArray, Callable[[FloatArray], FloatArray]], FloatArray]


def _search(
    encoding: Encoding,
    objective: Callable[[FloatArray], FloatArray],
    initial: FloatArray | None,
    settings: PlanSettings,
    grid: GridMap,
    iterations: int,
    algorithm: str,
    rng: np.random.Generator,
    relay: Callable[[IterationInfo], bool | None],
    remaining: float | None,
    polish: Polish | None = None,
) -> _Outcome:
    """The swarm's search over ``encoding`` from ``initial``, the method's polish of its
    best, and the exact verdict; the unpolished best replaces a polished one that collides
    or turns back, and the first initial particle is returned instead when only it is
    feasible (and does not turn back)."""
    result = minimize(
        objective,
        encoding.bounds,
        algorithm=algorithm,
        swarm_size=settings.swarm_size,
        iterations=iterations,
        seed=rng,
        options=settings.algorithm_options,
        callback=relay,
        time_budget_s=remaining,
        initial_positions=initial,
    )
    polished = result.x if polish is None else polish(encoding, result.x, objective)
    searched = _exact_check(grid, encoding, polished, settings)
    if not (searched.feasible and _forward(encoding, polished, grid)) and polished is not result.x:
        polished = result.x
        searched = _exact_check(grid, encoding, polished, settings)
    positions, check = polished, searched
    forward = _forward(encoding, positions, grid)
    if not (searched.feasible and forward) and initial is not None:
        seeded = _exact_check(grid, encoding, initial[0], settings)
        if seeded.feasible and _forward(encoding, initial[0], grid):
            positions, check, forward = initial[0], seeded, True
    return _Outcome(
        encoding,
        result,
        positions,
        check,
        polished,
        searched,
        _within_limit(encoding, positions, settings),
        forward,
    )


def _forward(encoding: Encoding, positions: FloatArray, grid: GridMap) -> bool:
    """No reversal (checked only with end conditions, where the search avoids them)."""
    if not encoding.layout.constrained:
        return True
    window = OUTPUT_SPACING_CELLS * grid.cell_size
    points = encoding.control_points(positions)
    return not _reversals(encoding, points, REVERSAL_SAMPLES, window)


class _ReversalPenalty:
    """``(rho - 1) w1 L`` for each curve whose tangent turns by more than 90 degrees between
    neighbouring samples: a cusp, where the curve stops and turns back. With end conditions
    the search would otherwise meet a heading that points away from the route by a tiny
    step along it and a turn on the spot (``docs/design.md``, "Poses and replanning")."""

    def __init__(self, curve: SampledCurve, weight: float) -> None:
        count = curve.samples
        self.tangent = np.ascontiguousarray(curve.matrix[count : 2 * count])
        self.weights = curve.weights
        self.weight = weight

    def __call__(self, control_points: FloatArray) -> FloatArray:
        tx = control_points[..., 0] @ self.tangent.T
        ty = control_points[..., 1] @ self.tangent.T
        turned = (tx[..., :-1] * tx[..., 1:] + ty[..., :-1] * ty[..., 1:] < 0).any(axis=-1)
        length = np.hypot(tx, ty) @ self.weights
        return np.asarray(np.where(turned, self.weight * length, 0.0))


def _reversals(
    encoding: Encoding, control_points: FloatArray, samples: int, window: float
) -> list[float]:
    """Parameters where the curve turns back (:func:`_turns`), from the tangents at the
    parameters of ``samples`` profile samples."""
    t, _ = encoding.sample_parameters(samples)
    tangent = encoding.evaluate(control_points, t, 1)
    speed = np.hypot(tangent[:, 0], tangent[:, 1])
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
    return _turns(t, s, np.arctan2(tangent[:, 1], tangent[:, 0]), window)


def _turns(t: FloatArray, s: FloatArray, heading: FloatArray, window: float) -> list[float]:
    """Where the heading turns by more than 90 degrees within ``window`` of arc length: a
    cusp (the tangent flips) or a loop of radius below ``2 window / pi``, a turn on the spot
    at that scale. Measured along the arc length, so a turn inside a slow stretch of the
    parameter (samples uniform in t bunch up there) is found too; ``t`` of each run's start."""
    unwrapped = np.unwrap(heading)
    ahead = np.interp(np.minimum(s + window, s[-1]), s, unwrapped)
    turned = np.abs(ahead - unwrapped) > 0.5 * math.pi
    starts = np.flatnonzero(turned & ~np.concatenate([[False], turned[:-1]]))
    return [float(t[i]) for i in starts]


def _exact_check(
    grid: GridMap, encoding: Encoding, positions: FloatArray, settings: PlanSettings
) -> CurveCheck:
    points = encoding.control_points(positions)
    return check_pieces(grid, encoding.pieces(points), encoding.breaks, settings.tolerance)


def _within_limit(encoding: Encoding, positions: FloatArray, settings: PlanSettings) -> bool:
    if settings.max_curvature is None:
        return True
    profile = encoding.profile(encoding.control_points(positions), 1001)
    return float(np.nanmax(np.abs(profile.curvature))) <= settings.max_curvature


def _output_samples(settings: PlanSettings, grid: GridMap, length: float) -> int:
    """The requested count, or 1001 and at least one sample per half cell of path."""
    if settings.samples is not None:
        return settings.samples
    dense = math.ceil(length / (OUTPUT_SPACING_CELLS * grid.cell_size)) + 1
    return int(min(MAX_OUTPUT_SAMPLES, max(1001, dense)))


def _assemble(
    grid: GridMap,
    planning_grid: GridMap,
    outcome: _Outcome,
    settings: PlanSettings,
    context: AttemptContext,
    reports: list[AttemptReport],
    seed: int,
    started: float,
    stop_reason: PlanStatus | None,
) -> PlanResult:
    encoding, result, check = outcome.encoding, outcome.result, outcome.check
    points = encoding.control_points(outcome.positions)
    knots = np.unique(np.concatenate([encoding.breaks, np.linspace(0.0, 1.0, 33)]))
    length = float(encoding.arc_length(points, knots)[-1])
    samples = _output_samples(settings, planning_grid, length)
    if isinstance(encoding, CubicSegments):
        samples = max(2, math.ceil(samples / (len(encoding.breaks) - 1)))
    profile = encoding.profile(points, samples)
    final_cost = PathCost(
        planning_grid,
        encoding.sampled(samples),
        settings.weights,
        0.0,
        settings.curvature_derivative,
    )
    breakdown = final_cost.breakdown(points)
    cost = {
        name: float(getattr(breakdown, name))
        for name in (
            "total",
            "length",
            "max_curvature",
            "max_curvature_derivative",
            "weighted_length",
            "weighted_curvature",
            "weighted_curvature_derivative",
            "penalty",
            "infeasible_length",
        )
    }
    cost["infeasible_samples"] = int(breakdown.infeasible_samples)
    max_kappa = float(np.max(np.abs(profile.curvature)))
    within = settings.max_curvature is None or max_kappa <= settings.max_curvature
    reversals: list[float] = []
    if encoding.layout.constrained:
        window = OUTPUT_SPACING_CELLS * planning_grid.cell_size
        reversals = _turns(profile.t, profile.s, profile.heading, window)
    if not check.feasible:
        min_clearance = 0.0
    elif planning_grid is grid:
        min_clearance = check.min_clearance  # already measured on the same map
    else:
        min_clearance = clearance(grid, profile.points)
    acceptable = check.feasible and within and not reversals
    status: PlanStatus = stop_reason or ("succeeded" if acceptable else "infeasible")
    all_pieces = encoding.pieces(points)
    pieces = None if isinstance(encoding, BezierCurve) else all_pieces
    jumps = (None, None) if pieces is None else joint_jumps(pieces)
    notes = list(context.notes)
    continued = any(report.continued for report in reports) and context.route is None
    if continued:
        notes.insert(0, "continues the previous curve from the point nearest the start")
    if outcome.fallback:
        notes.append("the optimised curve collided or turned back, so the seeded curve is returned")
    if not check.feasible:
        notes.extend(_end_reasons(planning_grid, encoding, check, settings))
    elif reversals:
        notes.append(_reversal_reason(encoding, reversals, settings))
    resolution = settings.resolution_for(planning_grid)
    return PlanResult(
        control_points=points,
        t=profile.t,
        x=profile.points[:, 0].copy(),
        y=profile.points[:, 1].copy(),
        s=profile.s,
        heading=profile.heading,
        curvature=profile.curvature,
        curvature_derivative=profile.curvature_derivative,
        curvature_derivative_ds=profile.curvature_derivative_ds,
        cost=cost,
        feasible=check.feasible,
        violations=check.violations,
        min_clearance=min_clearance,
        max_curvature=max_kappa,
        within_curvature_limit=within,
        history=result.history,
        seed=seed,
        algorithm=result.algorithm,
        method=encoding.method,
        requested_method=settings.method,
        poses=_poses(all_pieces, points, resolution),
        path_resolution=resolution,
        frame_id=settings.frame_id,
        continued=continued,
        iterations=result.nit,
        status=status,
        message=_message(status, check, within, settings, reports, notes),
        reversals=reversals,
        elapsed_s=time.perf_counter() - started,
        attempts=reports,
        grid_path=[] if context.route is None else context.route.cells,
        grid_length=0.0 if context.route is None else context.route.grid_length,
        segments=pieces,
        knots=getattr(encoding, "knots", None),
        joint_curvature_jumps=jumps[0],
        joint_curvature_derivative_jumps=jumps[1],
    )


def _poses(pieces: FloatArray, control_points: FloatArray, spacing: float) -> FloatArray:
    """The poses every ``spacing``, the first and last exactly at the curve's ends (its end
    control points; a composite curve's pieces hold them only to rounding)."""
    poses = along_arc_length(pieces, spacing)
    poses[0, :2], poses[-1, :2] = control_points[0], control_points[-1]
    return poses


def _end_reasons(
    grid: GridMap, encoding: Encoding, check: CurveCheck, settings: PlanSettings
) -> list[str]:
    """Why a curve that meets its end conditions collides, for each end it collides near.

    A collision at ``t`` below the start's reach (above the goal's, see
    :meth:`~planner_core.geometry.curves.Encoding.reach`) lies where the end's fixed control points
    hold the curve; the note names the condition and how far the planning grid stays free
    along the heading from that end (``AHEAD_CELLS`` cells are looked at).
    """
    reach = encoding.reach()
    reasons = []
    for index, (end, condition) in enumerate(zip(ENDS, settings.ends, strict=True)):
        if condition.heading is None:
            continue
        near = [v for v in check.violations if (v[0] < reach[0] if index == 0 else v[1] > reach[1])]
        what = f"{end} heading {condition.heading:.6g} rad"
        if condition.curvature is not None:
            what += f" and curvature {condition.curvature:.6g}"
        if not near:
            reasons.append(f"the {what} is held")
            continue
        sign = 1.0 if index == 0 else -1.0
        origin = encoding.start if index == 0 else encoding.goal
        direction = sign * np.array([math.cos(condition.heading), math.sin(condition.heading)])
        step = grid.cell_size / 8
        distance = np.arange(1, round(8 * AHEAD_CELLS) + 1) * step
        free = grid.points_feasible(origin + distance[:, None] * direction)
        verb = "leaves the start" if index == 0 else "reaches the goal"
        text = (
            f"it collides where the {what} holds the curve "
            f"(t {'<' if index == 0 else '>'} {reach[index]:.3f}): no collision-free curve "
            f"that {verb} that way was found"
        )
        if not free.all():
            blocked = float(distance[int(np.argmin(free))])
            side = "ahead of the start" if index == 0 else "before the goal"
            text += (
                f"; the planning grid (the map inflated by the robot radius) is blocked "
                f"within {blocked:.4g} {side} along that heading"
            )
        reasons.append(text)
    return reasons


def _reversal_reason(encoding: Encoding, reversals: list[float], settings: PlanSettings) -> str:
    """Why a collision-free curve that meets its end conditions is refused: it turns back."""
    reach = encoding.reach()
    ends = [
        name
        for index, (name, condition) in enumerate(zip(ENDS, settings.ends, strict=True))
        if condition.heading is not None
        and any((t < reach[0]) if index == 0 else (t > reach[1]) for t in reversals)
    ]
    held = " and ".join(f"the {name} heading" for name in ends) or "the end conditions"
    where = ", ".join(f"{t:.4f}" for t in reversals[:5])
    return (
        f"the curve turns back on itself at t {where} (a cusp, where the robot would stop and "
        f"turn on the spot): no collision-free curve was found that meets {held} and keeps "
        "moving forward"
    )


def _message(
    status: PlanStatus,
    check: CurveCheck,
    within: bool,
    settings: PlanSettings,
    reports: list[AttemptReport],
    notes: list[str],
) -> str:
    tried = ", ".join(
        f"{r.method} {r.control_points} points: {'feasible' if r.feasible else 'infeasible'}"
        for r in reports
    )
    extra = "".join(f"; {note}" for note in notes)
    if status == "succeeded":
        return f"feasible path found ({tried}){extra}"
    if status == "stopped":
        return f"stopped on request ({tried}){extra}"
    if status == "time_budget_exhausted":
        verdict = "feasible" if check.feasible else "not feasible"
        return (
            f"time budget of {settings.time_budget_s} s used up; best curve is {verdict} "
            f"({tried}){extra}"
        )
    if not check.feasible:
        where = "; ".join(
            f"t {a:.3f}-{b:.3f} {'map edge' if cell < 0 else f'cell {cell}'}"
            for a, b, cell in check.violations[:5]
        )
        return (
            f"no feasible curve found in {len(reports)} attempt(s) ({tried}); "
            f"collides at {where}{extra}"
        )
    if not within:
        return f"best curve exceeds max_curvature {settings.max_curvature} ({tried}){extra}"
    return f"no curve without a reversal found in {len(reports)} attempt(s) ({tried}){extra}"
