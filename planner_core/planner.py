"""Plan a smooth, collision-free path on a grid map: the product's core call (paper III-IV).

``plan(grid, start, goal, settings)`` encodes the path as one Bezier curve with
``control_points`` points, P0 = start and Pn = goal fixed and the n - 1 inner points free in
the map (2(n - 1) dimensions), and minimises the cost of Eq. 10 with a swarm optimiser. Beyond
the paper (its Remark 3 notes the swarm is often trapped in infeasible minima), by default:

* part of the swarm is seeded along a shortest 8-connected grid path (A*), pulled taut;
* the search counts samples closer than ``clearance`` to an obstacle as infeasible, so the
  curve keeps a small margin instead of grazing corners between samples;
* when the best curve is still infeasible, the planner restarts with a new seed, a higher
  degree (7 -> 9 -> 11 ...) and a steeper penalty (x3) up to ``max_attempts``, reporting
  every attempt;
* the verdict ``feasible`` always comes from the exact curve check, never from the penalty.

``PlanSettings.paper()`` switches all of that off: random initialisation, one attempt, no
margin, 1001 samples, as in the paper.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner_core.bezier import BezierBasis, bernstein, evaluate, sample_curve
from planner_core.cost import CostBreakdown, CostWeights, PathCost
from planner_core.cubic_segments import joint_curvature_jumps, segment_control_points, segment_cost
from planner_core.feasibility import CurveCheck, check_curve, clearance
from planner_core.grid_map import GridMap
from planner_core.grid_search import NoGridPathError, grid_path, shortcut_polyline, spread_along
from planner_core.optimize import ALGORITHMS, IterationInfo, minimize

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
        method: ``"bezier"`` (one high-degree curve, the paper's method) or
            ``"cubic_segments"`` (its comparison method [26]).
        control_points: n + 1 for the first attempt (paper: 7).
        waypoints: way points of the cubic-segments method.
        swarm_size, iterations: S and kmax (paper: 50 and 100).
        algorithm: registry name; None means ``improved_pso`` (``mdpso`` for cubic segments).
        algorithm_options: overrides of the algorithm's default options.
        weights: Eq. 10 weights and the penalty ratio (paper: 1, 10000, 1000, 30).
        samples: samples of the returned path and profiles.
        search_samples: samples per curve during the search.
        search_precision: float32 (``"single"``, about 1.7x faster) or float64 arithmetic in
            the search's cost; the returned cost and every check are always float64.
        clearance: margin (map units) the search keeps from obstacles and the map edge; None
            means 5 % of the cell size (0.5 units on ``paper_fig3``).
        curvature_derivative: ``"dt"`` or ``"ds"`` in the cost (spec Q5).
        bounds_margin: how far beyond the map edges inner control points may go (spec Q7);
            None means a quarter of the map's larger side (40 units on ``paper_fig3``).
        initialization: ``"grid_path"`` (part of the swarm along an A* path) or ``"random"``.
        grid_fraction: share of the swarm seeded along the grid path.
        grid_noise: standard deviation of the seeding noise, in cells.
        max_attempts: attempts in all (1 = no restarts).
        degree_step: control points added at each restart.
        penalty_growth: each restart multiplies the penalty ratio by this, so a swarm that
            settled in an infeasible minimum meets a steeper penalty next time (1 = constant).
        max_control_points: cap on the control points of a restart.
        initial_control_points: a warm start (e.g. the previous plan), fitted to each
            attempt's degree with the new endpoints, seeding a quarter of the swarm.
        max_curvature: optional limit on max |kappa| (1 / minimum turning radius).
        inflation_radius: robot radius; cells within it of an obstacle are blocked.
        time_budget_s: stop with the best curve so far after this many seconds.
        seed: seeds every random stream (None: fresh entropy, echoed in the result).
        tolerance: how deep (map units) the exact check lets a curve touch a blocked cell.
    """

    method: Literal["bezier", "cubic_segments"] = "bezier"
    control_points: int = 7
    waypoints: int = 5
    swarm_size: int = 50
    iterations: int = 100
    algorithm: str | None = None
    algorithm_options: dict[str, Any] = field(default_factory=dict)
    weights: CostWeights = field(default_factory=CostWeights)
    samples: int = 1001
    search_samples: int = 256
    search_precision: Literal["single", "double"] = "single"
    clearance: float | None = None
    curvature_derivative: Literal["dt", "ds"] = "dt"
    bounds_margin: float | None = None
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
        """The paper's exact method: random start, one attempt, no margin, 1001 samples."""
        base = cls(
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

    @property
    def algorithm_name(self) -> str:
        """The algorithm actually used."""
        if self.algorithm is not None:
            return self.algorithm
        return "mdpso" if self.method == "cubic_segments" else "improved_pso"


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
    """One optimiser run of a plan; ``cost`` is its best search cost, with its own penalty."""

    control_points: int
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
    blocked cell of the map as given (before inflation).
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
    iterations: int
    status: PlanStatus
    message: str
    elapsed_s: float
    attempts: list[AttemptReport]
    grid_path: list[int]
    segments: FloatArray | None = None
    joint_curvature_jumps: FloatArray | None = None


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
    checks = [
        (settings.method in ("bezier", "cubic_segments"), "method", "'bezier' or 'cubic_segments'"),
        (
            3 <= settings.control_points <= settings.max_control_points,
            "control_points",
            f"between 3 and max_control_points ({settings.max_control_points})",
        ),
        (1 <= settings.waypoints <= 50, "waypoints", "between 1 and 50"),
        (settings.swarm_size >= 2, "swarm_size", ">= 2"),
        (settings.iterations >= 1, "iterations", ">= 1"),
        (settings.algorithm_name in ALGORITHMS, "algorithm", f"one of {sorted(ALGORITHMS)}"),
        (settings.samples >= 2, "samples", ">= 2"),
        (settings.search_samples >= 2, "search_samples", ">= 2"),
        (settings.search_precision in ("single", "double"), "search_precision", "single or double"),
        (
            0 <= settings.clearance_for(grid) < grid.cell_size / 2,
            "clearance",
            f"in [0, cell_size / 2) = [0, {grid.cell_size / 2:g})",
        ),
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
    try:
        ALGORITHMS[settings.algorithm_name].options(settings.algorithm_options)
    except ValueError as exc:
        raise PlanningError(str(exc), "algorithm_options") from exc


def _fit_inner_points(
    target: FloatArray, t: FloatArray, start: FloatArray, goal: FloatArray, count: int
) -> FloatArray:
    """Least-squares inner control points (``count`` of them) of a curve through ``target``.

    ``target[i]`` is the point wanted at parameter ``t[i]``; P0 = start and Pn = goal are fixed.
    """
    basis = bernstein(count + 1, t)
    rhs = target - np.outer(basis[:, 0], start) - np.outer(basis[:, -1], goal)
    inner, *_ = np.linalg.lstsq(basis[:, 1:-1], rhs, rcond=None)
    return np.asarray(inner, dtype=np.float64)


def _polyline_samples(polyline: FloatArray, count: int = 200) -> tuple[FloatArray, FloatArray]:
    """``count`` points evenly spaced by arc length along a polyline, with their fractions."""
    t = np.linspace(0.0, 1.0, count)
    legs = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    cumulative = np.concatenate([[0.0], np.cumsum(legs)]) / max(legs.sum(), 1e-300)
    points = np.stack(
        [np.interp(t, cumulative, polyline[:, 0]), np.interp(t, cumulative, polyline[:, 1])],
        axis=-1,
    )
    return points, t


def _warm_target(
    curve: FloatArray, start: FloatArray, goal: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Samples of a warm-start curve with its ends moved to the new start and goal."""
    t = np.linspace(0.0, 1.0, 200)
    target = evaluate(curve, t)
    target = target + (1 - t)[:, None] * (start - curve[0]) + t[:, None] * (goal - curve[-1])
    return target, t


class _Problem:
    """One attempt's encoding: particle positions <-> control points, and the swarm cost."""

    def __init__(
        self, grid: GridMap, start: FloatArray, goal: FloatArray, settings: PlanSettings, free: int
    ) -> None:
        self.start, self.goal, self.free = start, goal, free
        self.segments = settings.method == "cubic_segments"
        degree = 3 if self.segments else free + 1
        self.cost = PathCost(
            grid,
            degree,
            settings.search_samples,
            settings.weights,
            settings.clearance_for(grid),
            settings.curvature_derivative,
            np.float32 if settings.search_precision == "single" else np.float64,
        )
        x_min, x_max, y_min, y_max = grid.extent
        margin = settings.bounds_margin
        if margin is None:
            margin = 0.25 * max(x_max - x_min, y_max - y_min)
        lower = np.tile([x_min - margin, y_min - margin], free)
        upper = np.tile([x_max + margin, y_max + margin], free)
        self.bounds = np.stack([lower, upper], axis=1)

    def points(self, positions: FloatArray) -> FloatArray:
        """Free points ``(..., free, 2)`` from positions ``(..., 2 * free)``."""
        return positions.reshape(*positions.shape[:-1], self.free, 2)

    def curve(self, positions: FloatArray) -> FloatArray:
        """Control points of the Bezier curve, or the cubic pieces for segments."""
        inner = self.points(positions)
        if self.segments:
            return segment_control_points(self.start, self.goal, inner)
        batch = inner.shape[:-2]
        ends = (
            np.broadcast_to(self.start, (*batch, 1, 2)),
            np.broadcast_to(self.goal, (*batch, 1, 2)),
        )
        return np.concatenate([ends[0], inner, ends[1]], axis=-2)

    def breakdown(self, positions: FloatArray, cost: PathCost | None = None) -> CostBreakdown:
        scorer = cost or self.cost
        curve = self.curve(positions)
        return segment_cost(scorer, curve) if self.segments else scorer.breakdown(curve)

    def __call__(self, positions: FloatArray) -> FloatArray:
        return self.breakdown(positions).total


def plan(
    grid: GridMap,
    start: ArrayLike,
    goal: ArrayLike,
    settings: PlanSettings | None = None,
    callback: Callable[[PlanProgress], bool | None] | None = None,
) -> PlanResult:
    """Plan a smooth path from ``start`` to ``goal``; see the module docstring.

    Raises:
        PlanningError: a bad start, goal or setting (``.field`` names it).
        NoPathError: no free cell path joins start and goal, so no feasible path exists.
    """
    started = time.perf_counter()
    settings = settings or PlanSettings()
    check_settings(settings, grid)
    planning_grid = grid.inflate(settings.inflation_radius)
    start_xy, goal_xy = validate_endpoints(planning_grid, start, goal)
    try:
        cells = grid_path(
            planning_grid,
            int(planning_grid.cell_of(*start_xy)),
            int(planning_grid.cell_of(*goal_xy)),
        )
    except NoGridPathError as exc:
        raise NoPathError(str(exc), "goal") from exc
    centres = np.array([planning_grid.cell_center(c) for c in cells[1:-1]]).reshape(-1, 2)
    polyline = shortcut_polyline(planning_grid, np.vstack([start_xy, centres, goal_xy]))

    sequence = np.random.SeedSequence(settings.seed)
    seed = int(sequence.entropy)  # type: ignore[arg-type]
    children = sequence.spawn(settings.max_attempts)
    deadline = None if settings.time_budget_s is None else started + settings.time_budget_s
    algorithm = settings.algorithm_name
    reports: list[AttemptReport] = []
    best: tuple[float, int, Any, _Problem, CurveCheck] | None = None
    stop_reason: PlanStatus | None = None

    for attempt in range(settings.max_attempts):
        if settings.method == "bezier":
            free = (
                min(
                    settings.control_points + attempt * settings.degree_step,
                    settings.max_control_points,
                )
                - 2
            )
        else:
            free = settings.waypoints + attempt
        weights = settings.weights
        ratio = weights.penalty_ratio * settings.penalty_growth**attempt
        attempt_settings = replace(settings, weights=replace(weights, penalty_ratio=ratio))
        problem = _Problem(planning_grid, start_xy, goal_xy, attempt_settings, free)
        rng = np.random.default_rng(children[attempt])
        initial = _initial_swarm(problem, settings, polyline, planning_grid.cell_size, rng)
        remaining = None if deadline is None else max(deadline - time.perf_counter(), 0.0)

        def relay(info: IterationInfo, attempt: int = attempt) -> bool | None:
            if callback is None:
                return None
            return callback(
                PlanProgress(
                    attempt + 1,
                    settings.max_attempts,
                    info.iteration,
                    info.iterations,
                    float(info.best_cost[0]),
                    time.perf_counter() - started,
                )
            )

        result = minimize(
            problem,
            problem.bounds,
            algorithm=algorithm,
            swarm_size=settings.swarm_size,
            iterations=settings.iterations,
            seed=rng,
            options=settings.algorithm_options,
            callback=relay,
            time_budget_s=remaining,
            initial_positions=initial,
        )
        check = _exact_check(planning_grid, problem, result.x, settings.tolerance)
        within = _within_limit(problem, result.x, settings)
        reports.append(
            AttemptReport(
                free + 2 if settings.method == "bezier" else free,
                ratio,
                float(result.fun),
                check.feasible,
                result.nit,
                result.status,
                result.elapsed_s,
            )
        )
        rank = (0 if check.feasible and within else 1, float(result.fun))
        if best is None or rank < (best[1], best[0]):
            best = (rank[1], rank[0], result, problem, check)
        if result.status != "succeeded":
            stop_reason = result.status  # type: ignore[assignment]
            break
        if check.feasible and within:
            break
        if deadline is not None and time.perf_counter() >= deadline:
            stop_reason = "time_budget_exhausted"
            break

    assert best is not None
    _, _, result, problem, check = best
    return _assemble(
        grid,
        planning_grid,
        problem,
        result,
        check,
        settings,
        reports,
        cells,
        seed,
        started,
        stop_reason,
    )


def _initial_swarm(
    problem: _Problem,
    settings: PlanSettings,
    polyline: FloatArray,
    cell_size: float,
    rng: np.random.Generator,
) -> FloatArray | None:
    """Seeded particles (warm start, then grid path); the optimiser draws the rest uniformly."""
    seeds: list[FloatArray] = []
    free = problem.free
    size = settings.swarm_size
    if settings.initial_control_points is not None:
        warm = np.asarray(settings.initial_control_points, dtype=np.float64)
        if problem.segments:
            inner = spread_along(warm, free)
        else:
            target, t = _warm_target(warm, problem.start, problem.goal)
            inner = _fit_inner_points(target, t, problem.start, problem.goal, free)
        count = max(1, size // 4)
        noise = rng.normal(0.0, 0.25 * cell_size, (count, free, 2))
        noise[0] = 0.0
        seeds.append((inner + noise).reshape(count, -1))
    if settings.initialization == "grid_path":
        count = min(size - sum(len(s) for s in seeds), round(settings.grid_fraction * size))
        if count > 0:
            if problem.segments:
                inner = spread_along(polyline, free)
            else:
                target, t = _polyline_samples(polyline)
                inner = _fit_inner_points(target, t, problem.start, problem.goal, free)
            noise = rng.normal(0.0, settings.grid_noise * cell_size, (count, free, 2))
            noise[0] = 0.0
            seeds.append((inner + noise).reshape(count, -1))
    if not seeds:
        return None
    lower, upper = problem.bounds[:, 0], problem.bounds[:, 1]
    return np.clip(np.concatenate(seeds), lower, upper)


def _exact_check(grid: GridMap, problem: _Problem, x: FloatArray, tolerance: float) -> CurveCheck:
    curve = problem.curve(x)
    if not problem.segments:
        return check_curve(grid, curve, tolerance)
    checks = [check_curve(grid, piece, tolerance) for piece in curve]
    count = len(checks)
    violations = [
        ((i + a) / count, (i + b) / count, cell)
        for i, c in enumerate(checks)
        for a, b, cell in c.violations
    ]
    return CurveCheck(
        feasible=all(c.feasible for c in checks),
        samples=sum(c.samples for c in checks),
        violations=violations,
        min_clearance=min(c.min_clearance for c in checks),
    )


def _within_limit(problem: _Problem, x: FloatArray, settings: PlanSettings) -> bool:
    if settings.max_curvature is None:
        return True
    kappa = float(problem.breakdown(x).max_curvature)
    return kappa <= settings.max_curvature


def _assemble(
    grid: GridMap,
    planning_grid: GridMap,
    problem: _Problem,
    result: Any,
    check: CurveCheck,
    settings: PlanSettings,
    reports: list[AttemptReport],
    cells: list[int],
    seed: int,
    started: float,
    stop_reason: PlanStatus | None,
) -> PlanResult:
    curve = problem.curve(result.x)
    final_cost = PathCost(
        planning_grid,
        problem.cost.degree,
        settings.samples,
        settings.weights,
        0.0,
        settings.curvature_derivative,
    )
    breakdown = problem.breakdown(result.x, final_cost)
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
    if problem.segments:
        profile = _sample_segments(curve, settings.samples)
        control_points = np.vstack([problem.start, problem.points(result.x), problem.goal])
        segments, jumps = curve, joint_curvature_jumps(curve)
    else:
        samples = sample_curve(curve, settings.samples)
        profile = {
            "t": samples.t,
            "points": samples.points,
            "s": samples.arc_length,
            "heading": samples.heading,
            "curvature": samples.curvature,
            "curvature_derivative": samples.curvature_derivative,
            "curvature_derivative_ds": samples.curvature_derivative_ds,
        }
        control_points, segments, jumps = curve, None, None
    max_kappa = float(np.max(np.abs(profile["curvature"])))
    within = settings.max_curvature is None or max_kappa <= settings.max_curvature
    dense = profile["points"]
    if not check.feasible:
        min_clearance = 0.0
    elif planning_grid is grid and not problem.segments:
        min_clearance = check.min_clearance  # already measured on the same map
    else:
        min_clearance = clearance(grid, dense)
    if stop_reason is not None:
        status: PlanStatus = stop_reason
    else:
        status = "succeeded" if check.feasible and within else "infeasible"
    message = _message(status, check, within, settings, reports)
    return PlanResult(
        control_points=control_points,
        t=profile["t"],
        x=dense[:, 0].copy(),
        y=dense[:, 1].copy(),
        s=profile["s"],
        heading=profile["heading"],
        curvature=profile["curvature"],
        curvature_derivative=profile["curvature_derivative"],
        curvature_derivative_ds=profile["curvature_derivative_ds"],
        cost=cost,
        feasible=check.feasible,
        violations=check.violations,
        min_clearance=min_clearance,
        max_curvature=max_kappa,
        within_curvature_limit=within,
        history=result.history,
        seed=seed,
        algorithm=result.algorithm,
        method=settings.method,
        iterations=result.nit,
        status=status,
        message=message,
        elapsed_s=time.perf_counter() - started,
        attempts=reports,
        grid_path=cells,
        segments=segments,
        joint_curvature_jumps=jumps,
    )


def _message(
    status: PlanStatus,
    check: CurveCheck,
    within: bool,
    settings: PlanSettings,
    reports: list[AttemptReport],
) -> str:
    tried = ", ".join(
        f"{r.control_points} points: {'feasible' if r.feasible else 'infeasible'}" for r in reports
    )
    if status == "succeeded":
        return f"feasible path found ({tried})"
    if status == "stopped":
        return f"stopped on request ({tried})"
    if status == "time_budget_exhausted":
        verdict = "feasible" if check.feasible else "not feasible"
        return (
            f"time budget of {settings.time_budget_s} s used up; best curve is {verdict} ({tried})"
        )
    if not check.feasible:
        where = "; ".join(
            f"t {a:.3f}-{b:.3f} {'map edge' if cell < 0 else f'cell {cell}'}"
            for a, b, cell in check.violations[:5]
        )
        return (
            f"no feasible curve found in {len(reports)} attempt(s) ({tried}); collides at {where}"
        )
    return f"best curve exceeds max_curvature {settings.max_curvature} ({tried})"


def _sample_segments(pieces: FloatArray, samples: int) -> dict[str, FloatArray]:
    """Profiles of a segment path on the global parameter (each piece an equal share)."""
    count = pieces.shape[0]
    per_piece = max(2, math.ceil(samples / count))
    data = sample_curve(pieces, per_piece)
    u = BezierBasis.get(3, per_piece).t
    t = ((np.arange(count)[:, None] + u[None, :]) / count).reshape(-1)
    offsets = np.concatenate([[0.0], np.cumsum(data.arc_length[:, -1])[:-1]])
    return {
        "t": t,
        "points": data.points.reshape(-1, 2),
        "s": (data.arc_length + offsets[:, None]).reshape(-1),
        "heading": data.heading.reshape(-1),
        "curvature": data.curvature.reshape(-1),
        "curvature_derivative": (count * data.curvature_derivative).reshape(-1),
        "curvature_derivative_ds": data.curvature_derivative_ds.reshape(-1),
    }
