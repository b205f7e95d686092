"""The smoothness refinement after the swarm: its energy's derivatives against finite
differences, and what a plan makes of it (never a curve the verdict rejects, seeded runs
reproduced exactly, a smoother curve of about the same length)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

from planner_core.geometry.curves import BezierCurve, CompositeCurve, CurveProfile, Encoding
from planner_core.geometry.ends import EndCondition
from planner_core.geometry.smoothness import smoothness
from planner_core.maps.grid import GridMap
from planner_core.planning import PlanResult, PlanSettings, plan
from planner_core.planning import refine as refine_module
from planner_core.planning import search as search_module
from planner_core.planning.methods.composite import REFINED_SWARM_SHARE
from planner_core.planning.refine import Refinement, SmoothnessEnergy
from planner_core.planning.search import keeps_shape

RADIUS = 0.2
# through a corridor, passing a wall's tooth within the robot's radius plus the margin
POLYGON = np.array(
    [
        [0.4, 1.0],
        [0.9, 1.1],
        [1.5, 1.3],
        [2.0, 1.2],
        [2.5, 1.12],
        [3.0, 1.15],
        [3.5, 1.0],
        [4.1, 0.9],
        [4.6, 0.8],
    ]
)
START, GOAL = (0.6, 0.6), (5.4, 0.6)
SETTINGS = PlanSettings(
    seed=1, method="composite", iterations=60, swarm_size=30, inflation_radius=RADIUS
)


def _corridor() -> GridMap:
    """5 m x 2 m at 0.1 m: walls above and below, a tooth up to y = 0.9 at x = 2.4..2.7."""
    occupancy = np.zeros((20, 50))
    occupancy[[0, -1]] = 1
    occupancy[:9, 24:27] = 1
    return GridMap.from_occupancy(occupancy, 0.1).inflate(RADIUS)


def _winding() -> GridMap:
    """6 m x 4 m at 0.1 m, walled, three walls from alternate sides: an S-shaped corridor."""
    occupancy = np.zeros((40, 60))
    occupancy[[0, -1]] = 1
    occupancy[:, [0, -1]] = 1
    occupancy[:28, 14:17] = 1
    occupancy[12:, 29:32] = 1
    occupancy[:28, 44:47] = 1
    return GridMap.from_occupancy(occupancy, 0.1)


def _encoding(kind: str) -> Encoding:
    inner = len(POLYGON) - 2
    bounds = np.zeros((2 * inner, 2))  # the energy does not read the search box
    if kind == "bezier":
        return BezierCurve(POLYGON[0], POLYGON[-1], inner, bounds)
    free = CompositeCurve.through(POLYGON, bounds)
    if kind == "composite":
        return free
    first = POLYGON[1] - POLYGON[0]
    ends = (EndCondition(math.atan2(first[1], first[0]) + 0.1, 0.8), EndCondition())
    return CompositeCurve(POLYGON[0], POLYGON[-1], inner, bounds, free.knots, ends)


def _energy(kind: str) -> tuple[SmoothnessEnergy, np.ndarray]:
    encoding = _encoding(kind)
    positions = encoding.positions(POLYGON)
    # a limit the curve passes at a few nodes, so the limit's residuals are checked too
    energy = SmoothnessEnergy(encoding, _corridor(), positions, RADIUS, curvature_limit=0.25)
    return energy, positions


def _curve_residuals(energy: SmoothnessEnergy, positions: np.ndarray) -> np.ndarray:
    """The rows of residuals other than the clearance barrier's, at ``positions``."""
    derivatives = energy.curvature_nodes.at(energy.encoding.control_points(positions))
    return np.asarray(energy._residuals(np.concatenate([d.T for d in derivatives[1:]])))


def _residuals(energy: SmoothnessEnergy, positions: np.ndarray) -> np.ndarray:
    """The residual vector ``r`` of ``E = |r|^2`` (the test checks it sums to ``energy``)."""
    geometric = _curve_residuals(energy, positions).reshape(-1)
    points = energy.encoding.control_points(positions)
    active, barrier, _ = energy._clearance(energy._measure(points))
    clearance = np.zeros(energy.clearance_nodes.t.size)  # a row per node, 0 where inactive
    clearance[active] = barrier
    return np.concatenate([geometric, clearance])


def _central(
    function: Callable[[np.ndarray], float | np.ndarray], positions: np.ndarray, step: float
) -> np.ndarray:
    """Central differences of ``function`` (scalar or vector) in every coordinate."""
    columns = []
    for i in range(positions.size):
        shift = np.zeros_like(positions)
        shift[i] = step
        ahead, behind = function(positions + shift), function(positions - shift)
        columns.append((np.asarray(ahead) - np.asarray(behind)) / (2 * step))
    return np.stack(columns, axis=-1)


KINDS = ["composite", "composite_with_start_pose", "bezier"]


@pytest.mark.parametrize("kind", KINDS)
def test_the_gradient_is_half_the_energys_finite_difference_gradient(kind: str) -> None:
    """``E = |r|^2`` and ``g = J^T r``: the gradient of ``E`` is ``2 g``."""
    energy, positions = _energy(kind)
    value, _, gradient = energy.evaluate(positions)
    assert value == pytest.approx(energy.energy(positions), rel=1e-12)
    assert np.count_nonzero(energy.room < energy.margin) >= 3  # the barrier is active
    assert np.count_nonzero(_curve_residuals(energy, positions)[5]) >= 1  # the limit's row too
    if kind == "composite_with_start_pose":
        assert energy.encoding.layout.scalar_rows.size == 2  # a and b of the start
    numeric = _central(energy.energy, positions, 1e-6)
    scale = np.abs(numeric).max()
    np.testing.assert_allclose(2.0 * gradient, numeric, rtol=0, atol=1e-6 * scale)


@pytest.mark.parametrize("kind", KINDS)
def test_the_gauss_newton_matrix_is_jt_j_of_the_residuals(kind: str) -> None:
    energy, positions = _energy(kind)
    value, normal, gradient = energy.evaluate(positions)
    residuals = _residuals(energy, positions)
    assert residuals @ residuals == pytest.approx(value, rel=1e-12)
    jacobian = _central(lambda p: _residuals(energy, p), positions, 1e-6)
    scale = np.abs(normal).max()
    np.testing.assert_allclose(normal, jacobian.T @ jacobian, rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(gradient, jacobian.T @ residuals, rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(normal, normal.T, rtol=0, atol=1e-12 * scale)
    assert np.linalg.eigvalsh(normal).min() >= -1e-9 * scale  # positive semi-definite


@pytest.mark.parametrize("kind", KINDS)
def test_a_trial_is_measured_unless_a_bound_of_its_energy_already_reaches_the_bar(
    kind: str,
) -> None:
    """``energy(x, above)`` is ``E(x)`` exactly where ``E(x) < above``; elsewhere a value
    between ``above`` and ``E(x)`` (a lower bound, so a trial is rejected alike)."""
    energy, positions = _energy(kind)
    energy.evaluate(positions)  # the nodes within the lookout, and their nearest obstacles
    assert energy.watched.size >= 3
    rng = np.random.default_rng(5)
    by_barrier = 0
    for scale in (0.02, 0.05, 0.1, 0.2):
        for _ in range(5):
            trial = positions + rng.normal(0.0, scale, positions.shape)
            exact = energy.energy(trial)
            smooth = float(np.sum(_curve_residuals(energy, trial) ** 2))
            for above in (0.5 * exact, 0.999 * exact, exact, 1.001 * exact, 2.0 * exact):
                value = energy.energy(trial, above)
                if value < above:
                    assert value == exact
                else:
                    assert above <= value <= exact * (1.0 + 1e-12)
                    # cut short by the barrier's bound (not the other terms alone)
                    by_barrier += smooth < value < exact
    assert by_barrier >= 5


@pytest.fixture(scope="module")
def winding() -> GridMap:
    return _winding()


@pytest.fixture(scope="module")
def unrefined(winding: GridMap) -> PlanResult:
    """The refined plan's swarm alone: without the refinement the composite swarm runs all
    the iterations, so it is given the share it runs before one."""
    iterations = round(REFINED_SWARM_SHARE * SETTINGS.iterations)
    return plan(winding, START, GOAL, replace(SETTINGS, refine_iterations=0, iterations=iterations))


@pytest.fixture(scope="module")
def refined(winding: GridMap) -> PlanResult:
    return plan(winding, START, GOAL, SETTINGS)


def _disc_clearance(grid: GridMap, points: np.ndarray) -> float:
    """The least distance from ``points`` to a blocked square of ``grid``, by brute force."""
    rows, cols = np.nonzero(grid.blocked)
    low = np.stack([cols, rows], axis=-1) * grid.cell_size + np.asarray(grid.origin)
    least = math.inf
    for chunk in np.array_split(points, max(1, len(points) // 2000)):
        gap = np.maximum(np.maximum(low - chunk[:, None], chunk[:, None] - low - grid.cell_size), 0)
        least = min(least, float(np.sqrt((gap * gap).sum(axis=-1)).min()))
    return least


def test_a_refined_curve_the_verdict_rejects_is_not_returned(
    winding: GridMap, unrefined: PlanResult, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A refinement whose curve runs through a wall: the plan keeps the swarm's curve, the
    same result as without refinement."""
    wall = np.array([3.05, 2.5])  # inside the middle wall
    calls: list[int] = []

    def through_the_wall(
        encoding: Encoding, positions: np.ndarray, *args: object, **kwargs: object
    ) -> Refinement:
        calls.append(positions.size)
        return Refinement(np.tile(wall, positions.size // 2), 1.0, 0.0, 1)

    monkeypatch.setattr(search_module, "refine", through_the_wall)
    result = plan(winding, START, GOAL, SETTINGS)
    assert calls  # the refinement ran
    assert result.feasible and result.status == "succeeded"
    np.testing.assert_array_equal(result.control_points, unrefined.control_points)
    assert result.cost == unrefined.cost


def test_the_composite_swarm_runs_a_share_of_the_iterations_where_the_refinement_follows(
    winding: GridMap, refined: PlanResult
) -> None:
    assert refined.method == "composite"
    assert refined.attempts[0].iterations == round(REFINED_SWARM_SHARE * SETTINGS.iterations) == 42
    settings = replace(SETTINGS, refine_iterations=0, iterations=8)
    assert plan(winding, START, GOAL, settings).attempts[0].iterations == 8


def test_the_same_request_and_seed_give_the_same_refined_curve(
    winding: GridMap, refined: PlanResult, unrefined: PlanResult
) -> None:
    again = plan(winding, START, GOAL, SETTINGS)
    np.testing.assert_array_equal(again.control_points, refined.control_points)
    assert again.cost == refined.cost
    assert not np.array_equal(refined.control_points, unrefined.control_points)  # refined


def test_the_refinement_lowers_the_bending_energy_and_keeps_the_curve_feasible(
    winding: GridMap, refined: PlanResult, unrefined: PlanResult
) -> None:
    assert unrefined.feasible and refined.feasible
    before, after = unrefined.smoothness, refined.smoothness
    assert after.bending_energy < 0.95 * before.bending_energy
    assert refined.s[-1] == pytest.approx(unrefined.s[-1], rel=0.05)
    encoding = refined.curve.encoding()
    dense = encoding.evaluate(refined.control_points, np.linspace(0.0, 1.0, 20001), 0)
    assert _disc_clearance(winding, dense) >= RADIUS  # the robot's disc, checked densely


def _profile(length: float, peak: float) -> CurveProfile:
    """A straight profile of ``length`` whose |dkappa/ds| peaks at ``peak`` mid-way."""
    t = np.linspace(0.0, 1.0, 101)
    bump = peak * np.exp(-(((t - 0.5) / 0.05) ** 2))
    zeros = np.zeros_like(t)
    points = np.stack([t * length, zeros], axis=-1)
    return CurveProfile(t, points, t * length, zeros, zeros, bump, bump)


def test_a_refined_curve_much_longer_or_with_a_spike_is_not_kept() -> None:
    swarm = _profile(10.0, 1.0)
    assert keeps_shape(_profile(10.5, 1.5), swarm)  # a little longer, a little steeper
    assert not keeps_shape(_profile(11.5, 0.5), swarm)  # 15 % longer
    assert not keeps_shape(_profile(9.5, 3.0), swarm)  # a spike of three times the peak


@pytest.mark.parametrize("factor", [1.0, 10.0])
def test_the_soft_peak_weighs_as_much_on_a_long_gentle_curve_as_on_a_tight_one(
    factor: float,
) -> None:
    """On the swarm's curve the soft peak is ``PEAK`` times the bending term, whatever the
    curve's scale (with ``P l^3`` it was 100 times weaker on the curve ten times as big)."""
    occupancy = np.zeros((int(40 * factor), int(70 * factor)))
    grid = GridMap.from_occupancy(occupancy, 0.1)
    polygon = POLYGON * factor
    encoding = CompositeCurve.through(polygon, np.zeros((2 * (len(polygon) - 2), 2)))
    energy = SmoothnessEnergy(encoding, grid, encoding.positions(polygon), RADIUS)
    rows = _curve_residuals(energy, encoding.positions(polygon))
    bending, peak = float(rows[0] @ rows[0]), float(rows[2] @ rows[2])
    assert peak == pytest.approx(refine_module.PEAK * bending, rel=1e-9)


def test_the_refinement_does_not_stop_while_the_smoothness_still_falls(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """On a long curve the gauge's floor ``G (L / L_0)^2`` is most of ``E`` once the
    smoothness terms have fallen: measured against the whole ``E`` the refinement stopped
    with the smoothness terms still falling by some per cent a step."""
    polygon = POLYGON * 10.0 + np.array([[0.0, 0.0], *([[0.0, 0.3]] * 7), [0.0, 0.0]])
    grid = GridMap.from_occupancy(np.zeros((400, 700)), 0.1)
    encoding = CompositeCurve.through(polygon, np.zeros((2 * (len(polygon) - 2), 2)))
    positions = encoding.positions(polygon)

    def smoothness(result: Refinement) -> float:
        energy = SmoothnessEnergy(encoding, grid, positions, RADIUS)
        total, _, _ = energy.evaluate(result.positions)
        return total - energy.gauge_share

    default = refine_module.refine(encoding, positions, grid, RADIUS, iterations=1000)
    assert default.iterations < 1000  # it stops by the tolerance
    monkeypatch.setattr(refine_module, "FIRST_TOLERANCE", 1e-9)
    monkeypatch.setattr(refine_module, "TOLERANCE", 1e-9)
    converged = refine_module.refine(encoding, positions, grid, RADIUS, iterations=1000)
    # (the smoothest curve between free ends is straight: both come to it, to rounding)
    assert smoothness(default) <= 1.05 * smoothness(converged) + 1e-12


def _peak_and_variation(encoding: Encoding, positions: np.ndarray) -> tuple[float, float]:
    """Max |kappa| and the total variation of kappa of a particle's curve, densely."""
    profile = encoding.profile(encoding.control_points(positions), 8001)
    figures = smoothness(profile.s, profile.curvature, profile.curvature_derivative_ds)
    return figures.max_curvature, figures.curvature_variation


def test_a_second_stage_weighed_against_the_first_ones_curve_smooths_it_further(
    winding: GridMap, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The first stage stops early; the second, with the terms weighed again against its
    curve (the gauge no longer most of ``E``), lowers the peak curvature and its variation
    further (here 1.39 to 1.33 1/m and 8.2 to 8.0, in 14 steps in all)."""
    calls: list[tuple[Encoding, Refinement]] = []
    real = refine_module.refine

    def recorded(encoding: Encoding, *args: object, **kwargs: object) -> Refinement:
        result = real(encoding, *args, **kwargs)  # type: ignore[arg-type]
        calls.append((encoding, result))
        return result

    monkeypatch.setattr(search_module, "refine", recorded)
    plan(winding, START, GOAL, SETTINGS)
    encoding, result = calls[0]
    assert result.first_stage is not None and result.iterations <= SETTINGS.refine_iterations
    first_peak, first_variation = _peak_and_variation(encoding, result.first_stage)
    peak, variation = _peak_and_variation(encoding, result.positions)
    assert peak < 0.98 * first_peak and variation < 0.98 * first_variation


def test_where_the_second_stage_curve_is_not_kept_the_first_stage_curve_is(
    winding: GridMap, refined: PlanResult, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A second stage whose curve runs through a wall: the plan judges the first stage's
    curve next (here the real refinement's), not the swarm's."""
    wall = np.array([3.05, 2.5])  # inside the middle wall
    real = refine_module.refine

    def second_through_the_wall(
        encoding: Encoding, positions: np.ndarray, *args: object, **kwargs: object
    ) -> Refinement:
        done = real(encoding, positions, *args, **kwargs)  # type: ignore[arg-type]
        return Refinement(np.tile(wall, positions.size // 2), 1.0, 0.0, 1, done.positions)

    monkeypatch.setattr(search_module, "refine", second_through_the_wall)
    result = plan(winding, START, GOAL, SETTINGS)
    assert result.feasible
    np.testing.assert_array_equal(result.control_points, refined.control_points)
