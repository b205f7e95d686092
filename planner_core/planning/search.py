"""One attempt's search: the swarm over an encoding, the objective it minimises, and the
exact verdict on its best curve."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from planner_core.geometry.curves import CurveProfile, Encoding
from planner_core.maps.grid import GridMap
from planner_core.optimize import IterationInfo, OptimizeResult, minimize
from planner_core.planning.cost import CostWeights, PathCost
from planner_core.planning.peaks import PEAK_ITERATIONS, lowered, polish_starts
from planner_core.planning.refine import refine
from planner_core.planning.settings import PlanSettings
from planner_core.planning.verdict import Verdict, judge

__all__ = ["Attempt", "Finish", "objective", "search"]

FloatArray = NDArray[np.float64]

REFINED_LENGTH_RATIO = 1.10
REFINED_SPIKE_RATIO = 2.0


@dataclass
class Attempt:
    """One attempt's outcome, kept while the attempts go on: the curve it returns and its
    verdict, and the optimised curve's (another when that one collided or turned back)."""

    encoding: Encoding
    result: OptimizeResult
    positions: FloatArray
    verdict: Verdict
    searched_positions: FloatArray
    searched: Verdict

    @property
    def fallback(self) -> bool:
        """True when the optimised curve collided and the seeded one is kept instead."""
        return self.verdict is not self.searched

    @property
    def rank(self) -> int:
        """0 an optimised curve that is feasible, keeps the curvature limit and does not turn
        back; 1 a seeded one (attempts go on, and it is kept in case none does better); 2
        anything else."""
        if not self.verdict.acceptable:
            return 2
        return 1 if self.fallback else 0


def objective(
    encoding: Encoding, samples: int, settings: PlanSettings, grid: GridMap, weights: CostWeights
) -> Callable[[FloatArray], FloatArray]:
    """The search cost of particles of ``encoding`` under ``weights`` (with the reversal
    penalty, ``(rho - 1) w1 L`` for a curve that turns back, where end conditions hold it)."""
    reversal = (weights.penalty_ratio - 1.0) * settings.weights.length
    cost = PathCost(
        grid,
        encoding.sampled(samples),
        weights,
        settings.clearance_for(grid),
        settings.curvature_derivative,
        np.float32 if settings.search_precision == "single" else np.float64,
        settings.curvature_limit,
        reversal=reversal if encoding.layout.constrained else None,
    )

    def objective(positions: FloatArray) -> FloatArray:
        return cost(encoding.control_points(positions))

    return objective


def keeps_shape(refined: CurveProfile, searched: CurveProfile) -> bool:
    """Whether a refined curve keeps the swarm curve's shape where the refinement's energy
    does not look: at most ``REFINED_LENGTH_RATIO`` times as long, and its largest
    ``|dkappa/ds|`` at most ``REFINED_SPIKE_RATIO`` times the swarm curve's (on 20 real-map
    pairs, without these, one refined curve grew 23 % longer and another had a spike of
    ``|dkappa/dt|`` 910 where the swarm's peaked at 3.7)."""
    longer = refined.s[-1] > REFINED_LENGTH_RATIO * searched.s[-1]
    peak = float(np.max(np.abs(refined.curvature_derivative_ds)))
    spike = peak > REFINED_SPIKE_RATIO * float(np.max(np.abs(searched.curvature_derivative_ds)))
    return not (longer or spike)


class Finish(Protocol):
    """What a curve method does to the swarm's best curve before the verdict."""

    refines: bool
    """Whether the smoothness refinement (:mod:`planner_core.planning.refine`) follows."""

    lowers_peaks: bool
    """Whether Eq. 10's peaks are lowered after the polish (:mod:`planner_core.planning.peaks`)."""

    def polish(
        self, encoding: Encoding, positions: FloatArray, cost: Callable[[FloatArray], FloatArray]
    ) -> FloatArray:
        """The swarm's best after the method's own polish (lowering ``cost``)."""
        ...


def search(
    encoding: Encoding,
    objective: Callable[[FloatArray], FloatArray],
    initial: FloatArray | None,
    settings: PlanSettings,
    grid: GridMap,
    swarm_size: int,
    iterations: int,
    algorithm: str,
    rng: np.random.Generator,
    relay: Callable[[IterationInfo], bool | None],
    remaining: float | None,
    finish: Finish | None = None,
) -> Attempt:
    """The swarm's search (``swarm_size`` particles, ``iterations`` iterations) over
    ``encoding`` from ``initial``, the method's polish (the single curve's peaks lowered from
    its best and another basin's, :func:`~planner_core.planning.peaks.lowered`, the first
    the exact check passes) and refinement of its best (kept when the exact verdict accepts
    it and :func:`keeps_shape`), and the exact verdict; the unpolished best replaces a
    polished one that collides or turns back, and the first initial particle is returned
    instead when only it is feasible (and does not turn back)."""
    result = minimize(
        objective,
        encoding.bounds,
        algorithm=algorithm,
        swarm_size=swarm_size,
        iterations=iterations,
        seed=rng,
        options=settings.algorithm_options,
        callback=relay,
        time_budget_s=remaining,
        initial_positions=initial,
    )
    polished = result.x if finish is None else finish.polish(encoding, result.x, objective)
    candidates = [polished]
    if finish is not None and finish.lowers_peaks and settings.refine_iterations > 0:
        starts = polish_starts(polished, result, grid.cell_size)
        candidates = lowered(
            encoding,
            starts,
            grid,
            settings.weights,
            settings.clearance_for(grid),
            settings.curvature_derivative,
            settings.curvature_limit,
            objective,
            PEAK_ITERATIONS,
        )
    # the best lowered curve the exact check passes (the polish sees only samples)
    for polished in candidates:
        searched = judge(grid, encoding, polished, settings)
        if searched.check.feasible and not searched.reversals:
            break
    if (
        finish is not None
        and finish.refines
        and settings.refine_iterations > 0
        and searched.acceptable
    ):
        refinement = refine(
            encoding,
            polished,
            grid,
            settings.route_margin_for(grid),
            settings.curvature_limit,
            iterations=settings.refine_iterations,
        )
        # the second stage's curve, else the first's (module docstring of refine)
        for refined in (refinement.positions, refinement.first_stage):
            if refined is None:
                continue
            verdict = judge(grid, encoding, refined, settings)
            if verdict.acceptable and keeps_shape(verdict.profile, searched.profile):
                polished, searched = refined, verdict
                break
    if (not searched.check.feasible or searched.reversals) and polished is not result.x:
        polished = result.x
        searched = judge(grid, encoding, polished, settings)
    positions, verdict = polished, searched
    if (not searched.check.feasible or searched.reversals) and initial is not None:
        seeded = judge(grid, encoding, initial[0], settings)
        if seeded.check.feasible and not seeded.reversals:
            positions, verdict = initial[0], seeded
    return Attempt(encoding, result, positions, verdict, polished, searched)
