"""Eq. 10's peaks lowered after the single curve's swarm (planner_core.planning.peaks)."""

from __future__ import annotations

import numpy as np
import pytest

from planner_core.geometry.smoothness import sign_changes
from planner_core.maps import BUILTIN_MAPS, GridMap
from planner_core.maps.clearance import point_clearances
from planner_core.optimize import OptimizeResult
from planner_core.planning import PlanSettings, plan
from planner_core.planning.cost import PathCost
from planner_core.planning.methods.bezier import MIN_WIDE_ITERATIONS, PEAK_SWARM_SHARE
from planner_core.planning.peaks import (
    PEAK_ITERATIONS,
    PEAK_SAMPLES,
    STRAIGHTEN_COST,
    _end_lobes,
    _Epigraph,
    lower_peaks,
    polish_starts,
)
from planner_core.planning.planner import first_encoding
from planner_core.planning.search import objective
from planner_core.planning.verdict import judge

CASES = BUILTIN_MAPS["paper_fig3"].cases
SWARM_ONLY = PlanSettings(method="bezier", refine_iterations=0, max_attempts=1)


def _swarm_curve(  # type: ignore[no-untyped-def]
    grid: GridMap, case: str, seed: int, grid_fraction: float = 0.5
):
    """The swarm's best 7-point curve (no polish) with its encoding and search cost."""
    start, goal = CASES[case]
    settings = PlanSettings(**{**SWARM_ONLY.__dict__, "seed": seed, "grid_fraction": grid_fraction})
    result = plan(grid, start, goal, settings)
    encoding = first_encoding(grid, start, goal, settings)
    assert encoding is not None
    cost = objective(encoding, PEAK_SAMPLES, settings, grid, settings.weights)
    return encoding, encoding.positions(result.control_points), cost, settings


@pytest.mark.parametrize(("case", "seed"), [("I", 1), ("I", 4), ("II", 2), ("II", 7)])
def test_lowered_peaks_lower_eq10_and_stay_feasible(
    paper_map: GridMap, case: str, seed: int
) -> None:
    """From the swarm's best, a lower J by Eq. 10 (at the result's 1001 samples, penalty by
    Definition 1), a curve the exact verdict still accepts, and no turn added."""
    encoding, swarm, cost, settings = _swarm_curve(paper_map, case, seed)
    lowered = lower_peaks(
        encoding,
        swarm,
        paper_map,
        settings.weights,
        settings.clearance_for(paper_map),
        "dt",
        None,
        cost,
        PEAK_ITERATIONS,
    )
    eq10 = PathCost(paper_map, encoding.sampled(1001), settings.weights, 0.0, "dt")
    before, after = eq10(encoding.control_points(np.stack([swarm, lowered])))
    assert after < before - 1.0
    assert judge(paper_map, encoding, lowered, settings).acceptable
    turns = []
    for particle in (swarm, lowered):
        profile = encoding.profile(encoding.control_points(particle), 1001)
        turns.append(sign_changes(profile.s, profile.curvature))
    assert turns[1] <= turns[0]


def test_a_curve_the_polish_cannot_improve_is_returned_as_it_is(paper_map: GridMap) -> None:
    """A cost that nothing lowers (every proposal scores higher) leaves the particle alone."""
    encoding, swarm, _, settings = _swarm_curve(paper_map, "I", 1)

    def stubborn(particles: np.ndarray) -> np.ndarray:
        return np.where(np.all(particles == swarm, axis=-1), 0.0, 1.0)

    lowered = lower_peaks(
        encoding, swarm, paper_map, settings.weights, 0.5, "dt", None, stubborn, PEAK_ITERATIONS
    )
    np.testing.assert_array_equal(lowered, swarm)


def test_the_half_planes_never_claim_more_clearance_than_a_convex_obstacle_gives() -> None:
    """Each constrained sample's clearance is its distance to the half-plane through its
    nearest obstacle point, facing it: beside one convex obstacle (a rectangle of cells, the
    map's edges far away), for curves moved up to two cells every way, never more than the
    exact distance."""
    blocked = np.zeros((30, 30), dtype=bool)
    blocked[12:17, 11:19] = True
    grid = GridMap(blocked, 10.0)
    start, goal = (75.0, 75.0), (225.0, 225.0)
    settings = PlanSettings(**{**SWARM_ONLY.__dict__, "seed": 1})
    result = plan(grid, start, goal, settings)
    encoding = first_encoding(grid, start, goal, settings)
    assert encoding is not None and result.feasible
    swarm = encoding.positions(result.control_points)
    epigraph = _Epigraph(encoding, grid, 0.5, "dt", np.array([1e4, 1e3]))
    epigraph.select(swarm)
    rows = epigraph.curve.matrix[: epigraph.curve.samples][epigraph.near]

    at_start = point_clearances(grid, rows @ result.control_points)
    assert epigraph.terms(swarm).clearance == pytest.approx(at_start, abs=1e-9)
    assert at_start.max() < 30.0  # the samples nearest the obstacle, not the edges
    rng = np.random.default_rng(0)
    for particle in swarm + rng.uniform(-20.0, 20.0, (200, swarm.size)):
        claimed = epigraph.terms(particle).clearance
        exact = point_clearances(grid, rows @ encoding.control_points(particle))
        assert np.all(claimed <= exact + 1e-9)


def test_paper_mode_leaves_the_swarm_curve_alone(paper_map: GridMap) -> None:
    """Paper mode (refine_iterations 0) runs the full swarm and no polish: its curve is the
    swarm's best as it was."""
    start, goal = CASES["I"]
    settings = PlanSettings.paper(seed=2, iterations=30)
    result = plan(paper_map, start, goal, settings)
    assert result.iterations == 30
    assert result.cost["total"] == pytest.approx(result.history[-1], rel=1e-9)


@pytest.mark.parametrize("seed", [9, 14])
def test_a_wiggle_off_the_start_is_straightened(paper_map: GridMap, seed: int) -> None:
    """Swarm curves of case I (seeded mostly at random) that turn right for a moment before
    the route's left and right turns: the polish finds that end lobe, takes it out (the
    route needs one change of turning direction, the curve then has one, at 1001 samples)
    for at most ``STRAIGHTEN_COST`` more J by Eq. 10, and the exact verdict still accepts it."""
    encoding, swarm, cost, settings = _swarm_curve(paper_map, "I", seed, grid_fraction=0.05)
    lobe, sign = _end_lobes(encoding.sampled(PEAK_SAMPLES), encoding, swarm)
    assert lobe.size and np.all(sign == sign[0])
    lowered = lower_peaks(
        encoding, swarm, paper_map, settings.weights, 0.5, "dt", None, cost, PEAK_ITERATIONS
    )
    turns = []
    for particle in (swarm, lowered):
        profile = encoding.profile(encoding.control_points(particle), 1001)
        turns.append(sign_changes(profile.s, profile.curvature))
    assert turns == [2, 1]
    eq10 = PathCost(paper_map, encoding.sampled(1001), settings.weights, 0.0, "dt")
    before, after = eq10(encoding.control_points(np.stack([swarm, lowered])))
    assert after <= (1.0 + STRAIGHTEN_COST) * before
    assert judge(paper_map, encoding, lowered, settings).acceptable
    assert _end_lobes(encoding.sampled(PEAK_SAMPLES), encoding, lowered)[0].size == 0


def test_the_polish_starts_from_the_best_and_the_best_particle_elsewhere() -> None:
    """The swarm's best first, then the best personal best farther than the spacing from it
    in some coordinate (the nearer ones, better or not, skipped); the best alone when every
    particle is near it or the run kept no particles."""
    best = np.array([0.0, 0.0])
    bests = np.array([[0.5, -0.5], [3.0, 0.0], [0.0, 0.9], [-2.0, 5.0]])
    result = OptimizeResult(
        x=best,
        fun=1.0,
        history=np.array([1.0]),
        nit=1,
        nfev=4,
        seed=None,
        algorithm="improved_pso",
        personal_bests=bests,
        personal_best_costs=np.array([1.0, 3.0, 1.5, 2.0]),
    )
    np.testing.assert_array_equal(polish_starts(best, result, 1.0), [best, [-2.0, 5.0]])
    np.testing.assert_array_equal(polish_starts(best, result, 10.0), [best])
    alone = OptimizeResult(
        x=best, fun=1.0, history=np.array([1.0]), nit=1, nfev=1, seed=None, algorithm="improved_pso"
    )
    np.testing.assert_array_equal(polish_starts(best, alone, 1.0), [best])


def test_the_default_single_curve_runs_a_wider_shorter_swarm(paper_map: GridMap) -> None:
    """Where the peaks are lowered the single curve's swarm runs ``PEAK_SWARM_SHARE`` of the
    iterations (with twice the particles), twice that share where so few iterations would
    be left that it is not widened, and the same request and seed give the same curve."""
    start, goal = CASES["I"]
    runs = {}
    for iterations in (100, 50):
        settings = PlanSettings(method="bezier", seed=4, max_attempts=1, iterations=iterations)
        runs[iterations] = plan(paper_map, start, goal, settings)
    assert round(PEAK_SWARM_SHARE * 50) < MIN_WIDE_ITERATIONS <= round(PEAK_SWARM_SHARE * 100)
    assert runs[100].attempts[0].iterations == round(PEAK_SWARM_SHARE * 100)
    assert runs[50].attempts[0].iterations == round(2 * PEAK_SWARM_SHARE * 50)
    again = plan(paper_map, start, goal, PlanSettings(method="bezier", seed=4, max_attempts=1))
    np.testing.assert_array_equal(runs[100].control_points, again.control_points)
