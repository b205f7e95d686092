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
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from threadpoolctl import ThreadpoolController

from planner_core.geometry import polyline
from planner_core.geometry.curves import (
    Encoding,
)
from planner_core.geometry.ends import EndConditionError
from planner_core.geometry.poses import Pose
from planner_core.maps.grid import GridMap
from planner_core.maps.route import NoGridPathError, Route, route
from planner_core.optimize import IterationInfo, OptimizeResult
from planner_core.planning.methods import CURVE_METHODS, METHODS, AttemptContext, CurveMethod
from planner_core.planning.methods.base import noisy_copies
from planner_core.planning.result import AttemptReport, PlanResult, PlanStatus, assemble
from planner_core.planning.search import Attempt, objective, search
from planner_core.planning.settings import NoPathError, PlanSettings
from planner_core.planning.validation import check_settings, validate_endpoints
from planner_core.planning.verdict import judge

__all__ = ["PlanProgress", "first_encoding", "plan", "replan"]

FloatArray = NDArray[np.float64]
MIN_TAIL_CELLS = 2.0
CONTINUATION_STREAM = 2**32 - 1  # a spawn key no attempt's stream has (they count from 0)


@dataclass(frozen=True)
class PlanProgress:
    """What a plan's callback sees after each iteration."""

    attempt: int
    attempts: int
    iteration: int
    iterations: int
    best_cost: float
    elapsed_s: float


def first_encoding(
    grid: GridMap, start: ArrayLike, goal: ArrayLike, settings: PlanSettings
) -> Encoding | None:
    """The first attempt's curve encoding (its ``dimension`` is the particle's size).

    None where the curve's size follows the grid route (``composite``, and ``auto``, which
    picks its method by the route).
    """
    methods = METHODS[settings.method].curve_methods()
    if len(methods) != 1 or methods[0].follows_route:
        return None
    start_point = np.asarray(start, dtype=np.float64)
    goal_point = np.asarray(goal, dtype=np.float64)
    context = _context(grid, start_point, goal_point, None, settings)
    return methods[0].encoding(context, 0, None)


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
                return assemble(
                    grid, planning_grid, outcome, settings, context, reports, seed, started, stop
                )  # type: ignore[arg-type]
            notes.append("the previous curve's remaining part collides: planned afresh")
    found, narrow, planning_grid = _find_route(grid, planning_grid, start_xy, goal_xy, settings)
    context = _context(planning_grid, start_xy, goal_xy, found, settings)
    context.notes.extend(notes)
    policy = METHODS[settings.method]
    schedule = policy.schedule(settings, found)
    if narrow is not None:
        context.notes.append(narrow)
        schedule = [(schedule[-1][0], 1)]
    total = sum(count for _, count in schedule)
    children = iter(sequence.spawn(total))
    best: tuple[tuple[int, float], Attempt] | None = None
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
            # an acceptable curve the policy does not settle for is kept like a seeded one,
            # in case none does better (auto: a single curve that wiggles)
            settled = outcome.rank > 0 or policy.settles(method, outcome, context)
            rank = (outcome.rank if settled else 1, float(result.fun))
            if best is None or rank < best[0]:
                best = (rank, outcome)
            previous = outcome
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
    return assemble(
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
        control_point_count=settings.control_point_count,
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


def _report(outcome: Attempt, penalty_ratio: float, continued: bool = False) -> AttemptReport:
    result = outcome.result
    return AttemptReport(
        outcome.encoding.method,
        outcome.encoding.count,
        len(outcome.encoding.breaks) - 1,
        penalty_ratio,
        float(result.fun),
        outcome.searched.check.feasible,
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
) -> tuple[Attempt, AttemptContext, AttemptReport] | None:
    """Continue ``settings.warm_start`` from ``start`` (``docs/design.md``, "Poses and
    replanning"): its part from the point nearest the start, its ends moved to the new
    ones and held to the end conditions. Kept as it is when the exact check passes (no
    search: the path does not change where nothing forces it to); otherwise repaired by a
    swarm seeded around it (the first particle exactly at it) for ``replan_iterations``.
    None when no part of at least ``MIN_TAIL_CELLS`` cells is left, or the part left cannot
    carry the end conditions (a fresh plan follows)."""
    assert settings.warm_start is not None
    method = CURVE_METHODS[settings.warm_start.method]
    previous = settings.warm_start.encoding()
    points = settings.warm_start.points
    t = previous.nearest(points, start)
    if t >= 1.0:
        return None
    tail = previous.tail(points, t)
    length = polyline.length(tail.points)
    if length < MIN_TAIL_CELLS * grid.cell_size:
        return None
    context = _context(grid, start, goal, None, settings, length)
    try:
        encoding, centre = method.resume(context, tail)
    except EndConditionError:
        return None
    began = time.perf_counter()
    samples = settings.search_samples or method.search_samples(encoding, context)
    cost = objective(encoding, samples, settings, grid, method.cost_weights(settings.weights))
    algorithm = method.algorithm(settings)
    verdict = judge(grid, encoding, centre, settings)
    if verdict.acceptable:
        value = float(cost(centre[None])[0])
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
        outcome = Attempt(encoding, kept, centre, verdict, centre, verdict)
    else:
        rng = np.random.default_rng(child)
        lower, upper = encoding.bounds[:, 0], encoding.bounds[:, 1]
        spread = np.minimum(0.25 * (upper - lower), grid.cell_size) * settings.grid_noise
        initial = np.clip(noisy_copies(centre, settings.swarm_size, spread, rng), lower, upper)
        outcome = search(
            encoding,
            cost,
            initial,
            settings,
            grid,
            settings.swarm_size,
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
) -> tuple[Route, str | None, GridMap]:
    """The route on the planning grid, and the grid to plan on. Where the planning grid
    (conservative by up to a cell) closes every way, the route on the map inflated at the
    cells' centres (:meth:`~planner_core.maps.grid.GridMap.inflate_centres`), planned on
    that grid (the verdict stays exact); where that closes them too, only passages narrower
    than the robot join start and goal: the route on the map as given and a note saying so
    (the plan is then one attempt whose verdict is infeasible where the robot does not fit).

    Raises:
        NoPathError: no route even on the map as given.
    """
    margin = settings.route_margin_for(planning_grid)
    try:
        return route(planning_grid, start, goal, margin), None, planning_grid
    except NoGridPathError as exc:
        if planning_grid is grid:
            raise NoPathError(str(exc), "goal") from exc
        looser = grid.inflate_centres(settings.inflation_radius)
        try:
            return route(looser, start, goal, margin), None, looser
        except NoGridPathError:
            pass
        try:
            found = route(grid, start, goal, margin)
        except NoGridPathError:
            raise NoPathError(str(exc), "goal") from exc
    note = (
        f"start and goal are joined only through passages narrower than the robot "
        f"(inflation_radius {settings.inflation_radius:g}): the curve follows the map's "
        "narrowest route and collides where the robot does not fit"
    )
    return found, note, planning_grid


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
) -> Attempt:
    """One optimiser run of ``method``: encoding, seeded swarm, search, exact verdict."""
    encoding = method.encoding(context, attempt, previous)
    initial = None
    swarm_size = method.swarm_size(settings)
    if settings.initialization == "grid_path":
        initial = method.seeds(
            encoding, context, rng, swarm_size, method.grid_fraction(settings), settings.grid_noise
        )
    samples = settings.search_samples or method.search_samples(encoding, context)
    ratio = settings.weights.penalty_ratio * settings.penalty_growth**attempt
    weights = replace(method.cost_weights(settings.weights), penalty_ratio=ratio)
    return search(
        encoding,
        objective(encoding, samples, settings, context.grid, weights),
        initial,
        settings,
        context.grid,
        swarm_size,
        method.swarm_iterations(settings),
        method.algorithm(settings),
        rng,
        relay,
        remaining,
        method,
    )
