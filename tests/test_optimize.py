"""The optimisers: one parametrised test over the whole registry, and the improved PSO by hand."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from planner_core.optimize import (
    ALGORITHMS,
    IterationInfo,
    evolutionary_factor,
    fractional_coefficients,
    mean_distances,
    minimize,
)
from planner_core.optimize.benchmarks import sphere
from planner_core.optimize.swarm import Swarm

BOUNDS = np.tile([-100.0, 100.0], (5, 1))


@pytest.mark.parametrize("name", sorted(ALGORITHMS))
class TestEveryAlgorithm:
    def test_deterministic_for_a_seed(self, name: str) -> None:
        a = minimize(sphere, BOUNDS, algorithm=name, swarm_size=10, iterations=50, seed=3)
        b = minimize(sphere, BOUNDS, algorithm=name, swarm_size=10, iterations=50, seed=3)
        c = minimize(sphere, BOUNDS, algorithm=name, swarm_size=10, iterations=50, seed=4)
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.history, b.history)
        assert a.seed == 3 and not np.array_equal(a.x, c.x)

    def test_respects_bounds(self, name: str) -> None:
        seen: list[np.ndarray] = []

        def objective(x: np.ndarray) -> np.ndarray:
            seen.append(x.copy())
            return -x[..., 0]  # pushes every particle against the upper bound of x0

        bounds = np.array([[-1.0, 2.0], [3.0, 4.0]])
        result = minimize(objective, bounds, algorithm=name, swarm_size=8, iterations=40, seed=1)
        positions = np.concatenate(seen, axis=-2)
        assert positions[..., 0].min() >= -1 and positions[..., 0].max() <= 2
        assert positions[..., 1].min() >= 3 and positions[..., 1].max() <= 4
        assert result.x[0] == pytest.approx(2.0)

    def test_stops_on_callback(self, name: str) -> None:
        calls: list[IterationInfo] = []

        def callback(info: IterationInfo) -> bool:
            calls.append(info)
            return info.iteration >= 7

        result = minimize(sphere, BOUNDS, algorithm=name, iterations=100, seed=0, callback=callback)
        assert result.status == "stopped" and result.nit == 7 and not result.success
        assert result.history.shape == (8,) and len(calls) == 7
        assert np.all(np.diff(result.history) <= 0)

    def test_stops_on_time_budget(self, name: str) -> None:
        result = minimize(
            sphere, BOUNDS, algorithm=name, iterations=10**7, seed=0, time_budget_s=0.05
        )
        assert result.status == "time_budget_exhausted"
        assert 0 < result.nit < 10**7 and result.elapsed_s < 2.0

    def test_converges_on_5d_sphere(self, name: str) -> None:
        result = minimize(sphere, BOUNDS, algorithm=name, swarm_size=20, iterations=1500, seed=2)
        assert result.success and result.fun < 1e-6
        assert result.nfev == 20 * 1501

    def test_batched_repetition_equals_single_run(self, name: str) -> None:
        batched = minimize(
            sphere, BOUNDS, algorithm=name, swarm_size=6, iterations=120, seed=9, repetitions=4
        )
        children = np.random.SeedSequence(9).spawn(4)
        for r in (0, 3):
            single = minimize(
                sphere, BOUNDS, algorithm=name, swarm_size=6, iterations=120, seed=children[r]
            )
            np.testing.assert_array_equal(batched.x[r], single.x)
            np.testing.assert_array_equal(batched.history[r], single.history)

    def test_nan_objective_is_worse_than_anything(self, name: str) -> None:
        def objective(x: np.ndarray) -> np.ndarray:
            value = sphere(x)
            return np.where(x[..., 0] > 0, np.nan, value)

        result = minimize(objective, BOUNDS, algorithm=name, iterations=200, seed=5)
        assert np.isfinite(result.fun) and result.x[0] <= 0


def test_unknown_algorithm_and_option_are_rejected() -> None:
    with pytest.raises(ValueError, match="unknown algorithm"):
        minimize(sphere, BOUNDS, algorithm="nope")
    with pytest.raises(ValueError, match="unknown option"):
        minimize(sphere, BOUNDS, options={"inertia": 3})


def test_mean_distances_and_evolutionary_factor_by_hand() -> None:
    # Particles on a line at (0,0), (3,4), (6,8): pairwise distances 5, 10, 5.
    swarm = np.array([[[0.0, 0.0], [3.0, 4.0], [6.0, 8.0]]])
    np.testing.assert_allclose(mean_distances(swarm), [[7.5, 5.0, 7.5]])
    # Eq. 18 with the middle particle owning gbest: (5 - 5) / (7.5 - 5) = 0.
    assert evolutionary_factor(swarm, np.array([1]))[0] == 0.0
    assert evolutionary_factor(swarm, np.array([0]))[0] == 1.0
    collapsed = np.zeros((1, 3, 2))
    assert evolutionary_factor(collapsed, np.array([0]))[0] == 0.0


@pytest.mark.parametrize("scale", [1e-9, 1.0, 3e7])
def test_mean_distances_are_exact_whatever_the_summation_order(scale: float) -> None:
    """Eq. 19 against direct pairwise differences, and bit for bit the same when the
    dimensions come in another order (so the Gram matrix's sums run in another order)."""
    rng = np.random.default_rng(4)
    swarm = rng.standard_normal((7, 20, 20)) * scale + 5 * scale
    distances = mean_distances(swarm)
    pairwise = np.sqrt(((swarm[:, :, None] - swarm[:, None]) ** 2).sum(-1)).sum(-1) / 19
    np.testing.assert_allclose(distances, pairwise, rtol=1e-6)
    for _ in range(3):
        assert np.array_equal(mean_distances(swarm[..., rng.permutation(20)]), distances)


def test_fractional_coefficients_by_hand() -> None:
    exact = fractional_coefficients(np.array(0.5))
    np.testing.assert_allclose(exact, [0.5, 0.125, 0.0625, 0.0390625])
    shifted = fractional_coefficients(np.array(0.5), "shifted")
    np.testing.assert_allclose(shifted, [0.5, 0.25, 0.041666666666666664, 0.015625])


def _reference_improved_pso(
    position: np.ndarray, rand: np.ndarray, objective, kmax: int, clamp: float, lower, upper
) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Eqs. 13-19 written out particle by particle, independent of the library's loop."""
    swarm_size, dimension = position.shape
    x = position.copy()
    cost = [float(objective(p)) for p in x]
    pbest, pcost = x.copy(), list(cost)
    history = [
        np.zeros((swarm_size, dimension)) for _ in range(4)
    ]  # v^k, v^(k-1), v^(k-2), v^(k-3)
    alphas = []
    for k in range(kmax):
        owner = int(np.argmin(pcost))
        d = [
            sum(math.dist(x[i], x[j]) for j in range(swarm_size) if j != i) / (swarm_size - 1)
            for i in range(swarm_size)
        ]
        spread = max(d) - min(d)
        ef = 0.0 if spread == 0 else (d[owner] - min(d)) / spread
        alpha = 0.9 - 1 / (1 + math.exp(-ef)) * k / kmax  # Eq. 17
        alphas.append(alpha)
        c1 = (2.5 - 0.5) * (kmax - k) / kmax + 0.5  # Eq. 15
        c2 = (0.5 - 2.5) * (kmax - k) / kmax + 2.5  # Eq. 16
        a = [
            alpha,
            alpha * (1 - alpha) / 2,
            alpha * (1 - alpha) * (2 - alpha) / 6,
            alpha * (1 - alpha) * (2 - alpha) * (3 - alpha) / 24,
        ]
        gbest = pbest[owner].copy()
        new_v = np.zeros((swarm_size, dimension))
        for i in range(swarm_size):
            for dim in range(dimension):
                memory = sum(a[j] * history[j][i, dim] for j in range(4))
                v = (
                    memory
                    + c1 * rand[k, 0, i, dim] * (pbest[i, dim] - x[i, dim])
                    + c2 * rand[k, 1, i, dim] * (gbest[dim] - x[i, dim])
                )
                vmax = clamp * (upper[dim] - lower[dim])
                new_v[i, dim] = min(max(v, -vmax), vmax)
        history = [new_v, *history[:3]]
        x = np.clip(x + new_v, lower, upper)  # Eq. 14 and clipping
        for i in range(swarm_size):
            value = float(objective(x[i]))
            if value < pcost[i]:
                pcost[i], pbest[i] = value, x[i].copy()
    return x, pbest[int(np.argmin(pcost))], alphas


def test_improved_pso_two_iterations_against_hand_computation() -> None:
    start = np.array([[0.0, 0.0], [3.0, 4.0], [6.0, 8.0]])
    lower, upper = np.array([-10.0, -10.0]), np.array([10.0, 10.0])

    def shifted_sphere(p: np.ndarray) -> np.ndarray:
        return ((p - np.array([3.0, 3.5])) ** 2).sum(axis=-1)

    result = minimize(
        shifted_sphere,
        np.stack([lower, upper], axis=1),
        algorithm="improved_pso",
        swarm_size=3,
        iterations=2,
        seed=42,
        initial_positions=start,
    )
    # The run draws r1, r2 for both iterations from default_rng(42), in (k, plane, S, D) order.
    rand = np.random.default_rng(42).random((2, 2, 3, 2))
    _, best, alphas = _reference_improved_pso(start, rand, shifted_sphere, 2, 0.2, lower, upper)
    # By hand: at k=0 alpha = 0.9; at k=1 alpha = 0.9 - sigmoid(E_f) * 1/2.
    assert alphas[0] == 0.9
    np.testing.assert_allclose(result.x, best, rtol=1e-14)
    # Initial gbest is particle 1 at (3, 4), cost 0.25; it can only improve.
    assert result.history[0] == 0.25 and result.history[-1] <= 0.25


def test_time_varying_coefficients_reach_their_final_values() -> None:
    from planner_core.optimize.algorithms import linear_schedule

    assert linear_schedule(2.5, 0.5, 0, 100) == 2.5
    assert linear_schedule(2.5, 0.5, 100, 100) == 0.5
    assert linear_schedule(0.9, 0.4, 50, 100) == pytest.approx(0.65)


def _small_swarm(rule_name: str) -> tuple[Any, Swarm]:
    rng = np.random.default_rng(7)
    position = rng.uniform(-1, 1, (3, 4, 2))
    cost = sphere(position)
    best = np.argmin(cost, axis=-1)
    rows = np.arange(3)
    swarm = Swarm(
        position=position,
        velocity=np.zeros_like(position),
        pbest_position=position + 0.5,
        pbest_cost=cost,
        gbest_position=position[rows, best].copy(),
        gbest_cost=cost[rows, best],
        gbest_index=best,
    )
    rule = ALGORITHMS[rule_name].rule
    rule.initialise(swarm, ALGORITHMS[rule_name].options(), 10)
    return rule, swarm


@pytest.mark.parametrize("negative_zero", [False, True])
def test_mdpso_skips_zero_delayed_terms_exactly(negative_zero: bool) -> None:
    rule, swarm = _small_swarm("mdpso")
    rng = np.random.default_rng(3)
    out = rng.uniform(-1, 1, swarm.position.shape)
    if negative_zero:
        out[1, 2, 0] = -0.0  # repetition 1 has a zero intensity below
    scale = np.array([0.7, 0.0, 1.3])
    uniform, delays = rng.random(out.shape), rng.random(out.shape)
    everywhere = bool(np.signbit(out[out == 0]).any())
    delayed = rule.delayed_pbest(swarm, 0, delays, np.arange(3))
    expected = out + scale[:, None, None] * uniform * (delayed - swarm.position)
    rule.add_delayed(swarm, out, 0, scale, uniform, rule.delayed_pbest, delays, everywhere)
    np.testing.assert_array_equal(out.view(np.int64), expected.view(np.int64))
    if negative_zero:  # the signed-zero term turned it into +0.0, as the full formula does
        assert out[1, 2, 0] == 0.0 and not np.signbit(out[1, 2, 0])
