"""One attempt's search: the swarm over an encoding, the objective it minimises, and the
exact verdict on its best curve."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from planner_core.geometry.curves import (
    Encoding,
    SampledCurve,
)
from planner_core.maps.collision import CurveCheck, check_pieces
from planner_core.maps.grid import GridMap
from planner_core.optimize import IterationInfo, OptimizeResult, minimize
from planner_core.planning.cost import PathCost
from planner_core.planning.settings import PlanSettings

__all__ = ["Attempt", "ReversalPenalty", "exact_check", "moves_forward", "objective", "search"]

FloatArray = NDArray[np.float64]
OUTPUT_SPACING_CELLS = 0.5
REVERSAL_SAMPLES = 1001


@dataclass
class Attempt:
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


def objective(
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
    reversal = ReversalPenalty(cost.curve, (ratio - 1.0) * settings.weights.length)

    def objective(positions: FloatArray) -> FloatArray:
        points = encoding.control_points(positions)
        if not encoding.layout.constrained:
            return cost(points)
        return cost(points) + reversal(points)

    return objective


Polish = Callable[[Encoding, FloatArray, Callable[[FloatArray], FloatArray]], FloatArray]


def search(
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
) -> Attempt:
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
    searched = exact_check(grid, encoding, polished, settings)
    if (
        not (searched.feasible and moves_forward(encoding, polished, grid))
        and polished is not result.x
    ):
        polished = result.x
        searched = exact_check(grid, encoding, polished, settings)
    positions, check = polished, searched
    forward = moves_forward(encoding, positions, grid)
    if not (searched.feasible and forward) and initial is not None:
        seeded = exact_check(grid, encoding, initial[0], settings)
        if seeded.feasible and moves_forward(encoding, initial[0], grid):
            positions, check, forward = initial[0], seeded, True
    return Attempt(
        encoding,
        result,
        positions,
        check,
        polished,
        searched,
        within_limit(encoding, positions, settings),
        forward,
    )


def moves_forward(encoding: Encoding, positions: FloatArray, grid: GridMap) -> bool:
    """No reversal (checked only with end conditions, where the search avoids them)."""
    if not encoding.layout.constrained:
        return True
    window = OUTPUT_SPACING_CELLS * grid.cell_size
    points = encoding.control_points(positions)
    return not reversals(encoding, points, REVERSAL_SAMPLES, window)


class ReversalPenalty:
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


def reversals(
    encoding: Encoding, control_points: FloatArray, samples: int, window: float
) -> list[float]:
    """Parameters where the curve turns back (:func:`turns_back`), from the tangents at the
    parameters of ``samples`` profile samples."""
    t, _ = encoding.sample_parameters(samples)
    tangent = encoding.evaluate(control_points, t, 1)
    speed = np.hypot(tangent[:, 0], tangent[:, 1])
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
    return turns_back(t, s, np.arctan2(tangent[:, 1], tangent[:, 0]), window)


def turns_back(t: FloatArray, s: FloatArray, heading: FloatArray, window: float) -> list[float]:
    """Where the heading turns by more than 90 degrees within ``window`` of arc length: a
    cusp (the tangent flips) or a loop of radius below ``2 window / pi``, a turn on the spot
    at that scale. Measured along the arc length, so a turn inside a slow stretch of the
    parameter (samples uniform in t bunch up there) is found too; ``t`` of each run's start."""
    unwrapped = np.unwrap(heading)
    ahead = np.interp(np.minimum(s + window, s[-1]), s, unwrapped)
    turned = np.abs(ahead - unwrapped) > 0.5 * math.pi
    starts = np.flatnonzero(turned & ~np.concatenate([[False], turned[:-1]]))
    return [float(t[i]) for i in starts]


def exact_check(
    grid: GridMap, encoding: Encoding, positions: FloatArray, settings: PlanSettings
) -> CurveCheck:
    points = encoding.control_points(positions)
    return check_pieces(grid, encoding.pieces(points), encoding.breaks, settings.tolerance)


def within_limit(encoding: Encoding, positions: FloatArray, settings: PlanSettings) -> bool:
    if settings.max_curvature is None:
        return True
    profile = encoding.profile(encoding.control_points(positions), 1001)
    return float(np.nanmax(np.abs(profile.curvature))) <= settings.max_curvature
