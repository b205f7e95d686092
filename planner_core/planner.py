"""Plan a smooth, collision-free path on a grid map: the product's core call (paper III-IV).

``plan(grid, start, goal, settings)`` finds a grid route from start to goal (A* on the map
inflated by the robot radius, pulled taut), then optimises a curve along it with a swarm
optimiser minimising the scale-free cost of Eq. 10 (:mod:`planner_core.cost`). The curve is
one of three encodings (:mod:`planner_core.methods`):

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
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from threadpoolctl import threadpool_limits

from planner_core.cost import CostWeights, PathCost
from planner_core.curves import BezierCurve, CubicSegments, Encoding, joint_jumps
from planner_core.feasibility import CurveCheck, check_pieces, clearance
from planner_core.grid_map import GridMap
from planner_core.grid_search import NoGridPathError, Route, route
from planner_core.methods import METHODS, Attempt, AttemptContext, CurveMethod
from planner_core.optimize import ALGORITHMS, IterationInfo, OptimizeResult, minimize

__all__ = [
    "AttemptReport",
    "NoPathError",
    "PlanProgress",
    "PlanResult",
    "PlanSettings",
    "PlanningError",
    "check_settings",
    "plan",
    "validate_endpoints",
]

FloatArray = NDArray[np.float64]
PlanStatus = Literal["succeeded", "infeasible", "stopped", "time_budget_exhausted"]
MethodName = Literal["auto", "bezier", "composite", "cubic_segments"]

AUTO_BEZIER_ATTEMPTS = 2
ROUTE_MARGIN_CELLS = 2.0
OUTPUT_SPACING_CELLS = 0.5
MAX_OUTPUT_SAMPLES = 100_001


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
    segments), ``pieces`` its Bezier pieces.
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
    ``grid_length`` is the length of the 8-connected grid route between cell centres.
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
    ]
    for ok, name, expected in checks:
        if not ok:
            raise PlanningError(f"{name} must be {expected}, got {getattr(settings, name)!r}", name)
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


def _requested_methods(settings: PlanSettings) -> list[CurveMethod]:
    if settings.method == "auto":
        return [METHODS["bezier"], METHODS["composite"]]
    return [METHODS[settings.method]]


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

    @property
    def fallback(self) -> bool:
        """True when the optimised curve collided and the seeded one is kept instead."""
        return self.check is not self.searched

    @property
    def rank(self) -> int:
        """0 an optimised curve that is feasible and keeps the curvature limit; 1 a seeded one
        (attempts go on, and it is kept in case none does better); 2 anything else."""
        if not (self.check.feasible and self.within):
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
    with threadpool_limits(limits=1, user_api="blas"):
        return _plan(grid, start, goal, settings or PlanSettings(), callback)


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
    found, narrow = _find_route(grid, planning_grid, start_xy, goal_xy, settings)
    warm = settings.initial_control_points
    context = AttemptContext(
        grid=planning_grid,
        start=start_xy,
        goal=goal_xy,
        route=found,
        control_points=settings.control_points,
        waypoints=settings.waypoints,
        degree_step=settings.degree_step,
        max_control_points=settings.max_control_points,
        max_pieces=settings.max_pieces,
        bounds_margin=settings.bounds_margin,
        warm_start=None if warm is None else np.asarray(warm, dtype=np.float64),
        tolerance=settings.tolerance,
    )
    schedule = _method_plan(settings, found)
    if narrow is not None:
        context.notes.append(narrow)
        schedule = [(schedule[-1][0], 1)]
    total = sum(count for _, count in schedule)
    sequence = np.random.SeedSequence(settings.seed)
    seed = int(sequence.entropy)  # type: ignore[arg-type]
    children = iter(sequence.spawn(total))
    deadline = None if settings.time_budget_s is None else started + settings.time_budget_s
    reports: list[AttemptReport] = []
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
                AttemptReport(
                    outcome.encoding.method,
                    outcome.encoding.count,
                    len(outcome.encoding.breaks) - 1,
                    settings.weights.penalty_ratio * settings.penalty_growth**attempt,
                    float(result.fun),
                    outcome.searched.feasible,
                    result.nit,
                    result.status,
                    result.elapsed_s,
                )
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
    ratio = settings.weights.penalty_ratio * settings.penalty_growth**attempt
    samples = settings.search_samples or method.search_samples(encoding, context)
    cost = PathCost(
        context.grid,
        encoding.sampled(samples),
        replace(settings.weights, penalty_ratio=ratio),
        settings.clearance_for(context.grid),
        settings.curvature_derivative,
        np.float32 if settings.search_precision == "single" else np.float64,
        settings.max_curvature,
    )
    initial = None
    if settings.initialization == "grid_path":
        initial = method.seeds(
            encoding, context, rng, settings.swarm_size, settings.grid_fraction, settings.grid_noise
        )

    def objective(positions: FloatArray) -> FloatArray:
        return cost(encoding.control_points(positions))

    result = minimize(
        objective,
        encoding.bounds,
        algorithm=settings.algorithm_for(method),
        swarm_size=settings.swarm_size,
        iterations=settings.iterations,
        seed=rng,
        options=settings.algorithm_options,
        callback=relay,
        time_budget_s=remaining,
        initial_positions=initial,
    )
    polished = method.polish(encoding, result.x, objective)
    searched = _exact_check(context.grid, encoding, polished, settings)
    if not searched.feasible and polished is not result.x:
        polished = result.x
        searched = _exact_check(context.grid, encoding, polished, settings)
    positions, check = polished, searched
    if not searched.feasible and initial is not None:
        seeded = _exact_check(context.grid, encoding, initial[0], settings)
        if seeded.feasible:
            positions, check = initial[0], seeded
    return _Outcome(
        encoding,
        result,
        positions,
        check,
        polished,
        searched,
        _within_limit(encoding, positions, settings),
    )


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
    rough = encoding.profile(points, 257)
    samples = _output_samples(settings, planning_grid, float(rough.s[-1]))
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
    if not check.feasible:
        min_clearance = 0.0
    elif planning_grid is grid:
        min_clearance = check.min_clearance  # already measured on the same map
    else:
        min_clearance = clearance(grid, profile.points)
    status: PlanStatus = stop_reason or ("succeeded" if check.feasible and within else "infeasible")
    pieces = None if isinstance(encoding, BezierCurve) else encoding.pieces(points)
    jumps = (None, None) if pieces is None else joint_jumps(pieces)
    notes = list(context.notes)
    if outcome.fallback:
        notes.append("the optimised curve collided, so the seeded curve is returned")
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
        iterations=result.nit,
        status=status,
        message=_message(status, check, within, settings, reports, notes),
        elapsed_s=time.perf_counter() - started,
        attempts=reports,
        grid_path=context.route.cells,
        grid_length=context.route.grid_length,
        segments=pieces,
        knots=getattr(encoding, "knots", None),
        joint_curvature_jumps=jumps[0],
        joint_curvature_derivative_jumps=jumps[1],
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
    return f"best curve exceeds max_curvature {settings.max_curvature} ({tried}){extra}"
