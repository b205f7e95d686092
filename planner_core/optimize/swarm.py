"""The shared particle-swarm loop and the pure helpers every algorithm uses (Eqs. 11-19).

Every array carries a leading repetition axis: positions are ``(R, S, D)``. A single run is
``R = 1``. Repetition ``r`` draws from its own generator, seeded by
``SeedSequence(seed).spawn(R)[r]``, and nothing in the loop mixes repetitions, so repetition
``r`` of a batched run equals a single run seeded with that child sequence, bit for bit.

Random numbers are drawn in blocks of iterations (one call per repetition per block), which
yields exactly the same numbers as one draw per iteration.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner_core.optimize.result import IterationInfo, OptimizeResult, Status

__all__ = [
    "Scratch",
    "Swarm",
    "evolutionary_factor",
    "mean_distances",
    "resolve_seed",
    "run_swarm",
]

FloatArray = NDArray[np.float64]
Objective = Callable[[FloatArray], FloatArray]
Callback = Callable[[IterationInfo], bool | None]

RANDOM_BLOCK_NUMBERS = 1 << 16


class Scratch:
    """Named work arrays, allocated on first use and reused by every later iteration.

    A fresh temporary of a batched swarm (160 kB at R = 50, S = D = 20) made an add about 3x
    slower than one into a reused, cache-warm buffer (19.7 vs 6.8 us); ``out=`` buffers keep
    every value and every operation the same.
    """

    def __init__(self) -> None:
        self._arrays: dict[str, NDArray[Any]] = {}

    def get(self, name: str, shape: tuple[int, ...], dtype: type = np.float64) -> NDArray[Any]:
        """The array called ``name`` with this shape and dtype (its contents are stale)."""
        array = self._arrays.get(name)
        if array is None or array.shape != shape or array.dtype != dtype:
            array = self._arrays[name] = np.empty(shape, dtype)
        return array


@dataclass
class Swarm:
    """The state of R independent swarms of S particles in D dimensions.

    ``improved`` holds the flat indices ``r * S + i`` of the particles whose pbest changed in
    the last iteration.
    """

    position: FloatArray
    velocity: FloatArray
    pbest_position: FloatArray
    pbest_cost: FloatArray
    gbest_position: FloatArray
    gbest_cost: FloatArray
    gbest_index: NDArray[np.int64]
    improved: NDArray[np.intp] = field(default_factory=lambda: np.empty(0, np.intp))
    state: dict[str, Any] = field(default_factory=dict)
    scratch: Scratch = field(default_factory=Scratch)


def mean_distances(position: FloatArray, scratch: Scratch | None = None) -> FloatArray:
    """Eq. 19: mean Euclidean distance from each particle to the others, shape ``(R, S)``.

    The distances come from the Gram matrix of the positions centred on the swarm mean, one
    batched matrix product for all repetitions, computed exactly: the centred coordinates are
    rounded to integers of at most ``b`` bits in units of a power of two per repetition
    (``b = (51 - ceil(log2 D)) // 2``, 23 bits at D = 20, so within 2^-23 of the swarm's
    largest centred coordinate), so every product, sum and squared distance is an integer
    below 2^53. The BLAS kernel's summation order, which differs between CPUs, then cannot
    change the result: the same seed gives the same swarm on every machine. The mean sums
    the particles in order over a particle-major copy. With ``scratch`` the result and every
    temporary live in its buffers (the result is overwritten by the next call).
    """
    work = Scratch() if scratch is None else scratch
    batch, (count, dimension) = position.shape[:-2], position.shape[-2:]
    by_particle = work.get("distance_by_particle", (count, *batch, dimension))
    np.copyto(by_particle, np.moveaxis(position, -2, 0))
    mean = np.add.reduce(by_particle, axis=0, out=work.get("distance_mean", (*batch, dimension)))
    np.true_divide(mean, count, out=mean)
    centred = work.get("distance_centred", position.shape)
    np.subtract(position, mean[..., None, :], out=centred)
    magnitude = np.abs(centred, out=work.get("distance_abs", position.shape))
    largest = magnitude.reshape(*batch, count * dimension).max(axis=-1)
    bits = (51 - math.ceil(math.log2(dimension))) // 2
    shift = np.clip(bits - np.frexp(largest)[1], -1022, 1023)
    np.multiply(centred, np.ldexp(1.0, shift)[..., None, None], out=centred)
    np.rint(centred, out=centred)
    gram = work.get("distance_gram", (*batch, count, count))
    np.matmul(centred, np.swapaxes(centred, -1, -2), out=gram)
    norms = np.diagonal(gram, axis1=-2, axis2=-1)
    squared = work.get("distance_squared", gram.shape)
    np.add(norms[..., :, None], norms[..., None, :], out=squared)
    np.multiply(gram, 2.0, out=gram)
    np.subtract(squared, gram, out=squared)
    np.sqrt(squared, out=squared)
    distances = np.add.reduce(squared, axis=-1, out=work.get("distances", (*batch, count)))
    np.true_divide(distances, count - 1, out=distances)
    return np.multiply(distances, np.ldexp(1.0, -shift)[..., None], out=distances)


def evolutionary_factor(
    position: FloatArray, best_index: NDArray[np.int64], scratch: Scratch | None = None
) -> FloatArray:
    """Eq. 18: ``E_f = (d_gb - d_min) / (d_max - d_min)`` per repetition, in [0, 1].

    ``d_gb`` is the mean distance (Eq. 19) of the particle that owns the global best
    (``best_index``), at its current position; ``E_f = 0`` when all distances are equal.
    """
    distances = mean_distances(position, scratch)
    d_min = distances.min(axis=-1)
    d_max = distances.max(axis=-1)
    d_gb = distances[np.arange(distances.shape[0]), best_index]
    spread = d_max - d_min
    factor = np.zeros_like(spread)
    np.divide(d_gb - d_min, spread, out=factor, where=spread > 0)
    np.maximum(factor, 0.0, out=factor)
    return np.minimum(factor, 1.0, out=factor)


def resolve_seed(seed: int | np.random.SeedSequence | None) -> np.random.SeedSequence:
    """A SeedSequence for ``seed``; a fresh one (whose entropy can be echoed) for None."""
    if isinstance(seed, np.random.SeedSequence):
        return seed
    return np.random.SeedSequence(seed)


class _RandomBlocks:
    """Uniform numbers for each iteration, drawn per repetition in blocks of iterations."""

    def __init__(self, generators: list[np.random.Generator], shape: tuple[int, ...]) -> None:
        self.generators = generators
        self.shape = shape
        per_iteration = int(np.prod(shape)) if shape else 0
        self.block = max(1, RANDOM_BLOCK_NUMBERS // max(per_iteration, 1))
        self.buffer = np.empty((len(generators), self.block, *shape))
        self.used = self.block
        self.available = self.block

    def next(self, remaining: int) -> FloatArray:
        if self.used == self.available:
            self.available = min(self.block, remaining)
            for generator, out in zip(self.generators, self.buffer, strict=True):
                generator.random(out=out[: self.available])
            self.used = 0
        numbers = self.buffer[:, self.used]
        self.used += 1
        return numbers


def run_swarm(
    algorithm: Any,
    objective: Objective,
    lower: FloatArray,
    upper: FloatArray,
    *,
    swarm_size: int,
    iterations: int,
    generators: list[np.random.Generator],
    options: dict[str, Any],
    initial_positions: FloatArray | None,
    callback: Callback | None,
    time_budget_s: float | None,
) -> tuple[Swarm, FloatArray, int, Status, str, float]:
    """Run the shared PSO loop; returns the final swarm, the history and how it ended.

    Order per iteration (``docs/design.md``, "The optimisers"): the algorithm's velocity
    rule, velocity clamp ``|v| <= velocity_clamp * (upper - lower)``, position update
    (Eqs. 12/14), bound handling, evaluation, synchronous pbest/gbest update. Swarm arrays
    are updated in place; the bounds are expanded to full ``(R, S, D)`` arrays once, so that
    the clamps run over contiguous memory instead of broadcasting a ``(D,)`` row.
    """
    started = time.perf_counter()
    repetitions = len(generators)
    dimension = lower.size
    span = upper - lower
    position = _initial_positions(generators, lower, span, swarm_size, initial_positions)
    cost = _evaluate(objective, position)
    best_index = np.argmin(cost, axis=-1)
    rows = np.arange(repetitions)
    swarm = Swarm(
        position=position,
        velocity=np.zeros_like(position),
        pbest_position=position.copy(),
        pbest_cost=cost,
        gbest_position=position[rows, best_index].copy(),
        gbest_cost=cost[rows, best_index].copy(),
        gbest_index=best_index,
    )
    algorithm.initialise(swarm, options, iterations)
    clamp = options.get("velocity_clamp")
    vmax = None if clamp is None else float(clamp) * span
    shape = position.shape
    vmax_full = None if vmax is None else np.broadcast_to(vmax, shape).copy()
    vmin_full = None if vmax is None else np.broadcast_to(-vmax, shape).copy()
    lower_full = np.broadcast_to(lower, shape).copy()
    upper_full = np.broadcast_to(upper, shape).copy()
    reflect = options.get("bound_handling", "clip") == "reflect"
    random = _RandomBlocks(generators, (algorithm.random_planes, swarm_size, dimension))
    history = np.empty((repetitions, iterations + 1))
    history[:, 0] = swarm.gbest_cost
    flat_position = position.reshape(-1, dimension)
    flat_pbest = swarm.pbest_position.reshape(-1, dimension)
    flat_pbest_cost = swarm.pbest_cost.reshape(-1)
    better = np.empty(swarm.pbest_cost.shape, dtype=bool)
    status: Status = "succeeded"
    message = f"completed {iterations} iterations"
    done = 0
    for k in range(iterations):
        velocity = algorithm.velocity(swarm, options, k, iterations, random.next(iterations - k))
        if vmax_full is not None and vmin_full is not None:
            np.minimum(velocity, vmax_full, out=velocity)
            np.maximum(velocity, vmin_full, out=velocity)
        swarm.velocity = velocity
        position += velocity
        if reflect:
            over = position > upper
            under = position < lower
            position[over] = (2.0 * upper - position)[over]
            position[under] = (2.0 * lower - position)[under]
        np.maximum(position, lower_full, out=position)
        np.minimum(position, upper_full, out=position)
        cost = _evaluate(objective, position)
        np.less(cost, swarm.pbest_cost, out=better)
        improved = np.flatnonzero(better)
        flat_pbest_cost[improved] = cost.reshape(-1)[improved]
        flat_pbest[improved] = flat_position[improved]
        swarm.improved = improved
        swarm.gbest_index = np.argmin(swarm.pbest_cost, axis=-1)
        swarm.gbest_cost = swarm.pbest_cost[rows, swarm.gbest_index]
        swarm.gbest_position = swarm.pbest_position[rows, swarm.gbest_index]
        algorithm.record(swarm, k)
        done = k + 1
        history[:, done] = swarm.gbest_cost
        elapsed = time.perf_counter() - started
        if callback is not None and done < iterations:
            info = IterationInfo(done, iterations, swarm.gbest_cost, swarm.gbest_position, elapsed)
            if callback(info):
                status, message = "stopped", f"stopped by the callback after {done} iterations"
                break
        if time_budget_s is not None and elapsed >= time_budget_s and done < iterations:
            status = "time_budget_exhausted"
            message = f"time budget of {time_budget_s} s used up after {done} iterations"
            break
    return swarm, history[:, : done + 1], done, status, message, time.perf_counter() - started


def _initial_positions(
    generators: list[np.random.Generator],
    lower: FloatArray,
    span: FloatArray,
    swarm_size: int,
    initial: FloatArray | None,
) -> FloatArray:
    """Uniform positions in the bounds, after any given initial particles."""
    repetitions, dimension = len(generators), lower.size
    position = np.empty((repetitions, swarm_size, dimension))
    given = 0
    if initial is not None:
        seeds = np.broadcast_to(initial, (repetitions, *initial.shape[-2:]))
        given = seeds.shape[-2]
        position[:, :given] = np.clip(seeds, lower, lower + span)
    for generator, out in zip(generators, position, strict=True):
        if given < swarm_size:
            out[given:] = lower + span * generator.random((swarm_size - given, dimension))
    return position


def _evaluate(objective: Objective, position: FloatArray) -> FloatArray:
    cost = np.asarray(objective(position), dtype=np.float64)
    if cost.shape != position.shape[:-1]:
        raise ValueError(
            f"objective returned shape {cost.shape}, expected {position.shape[:-1]} "
            "(one cost per particle)"
        )
    return np.where(np.isnan(cost), np.inf, cost)


def make_result(
    swarm: Swarm,
    history: FloatArray,
    nit: int,
    status: Status,
    message: str,
    elapsed: float,
    *,
    single: bool,
    seed: int | None,
    algorithm: str,
    options: dict[str, Any],
) -> OptimizeResult:
    """Assemble the public result (dropping the repetition axis for a single run)."""
    repetitions, swarm_size = swarm.pbest_cost.shape
    x, fun = swarm.gbest_position.copy(), swarm.gbest_cost.copy()
    return OptimizeResult(
        x=x[0] if single else x,
        fun=float(fun[0]) if single else fun,
        history=history[0] if single else history,
        nit=nit,
        nfev=repetitions * swarm_size * (nit + 1),
        seed=seed,
        algorithm=algorithm,
        options=options,
        status=status,
        message=message,
        elapsed_s=elapsed,
        personal_bests=swarm.pbest_position[0].copy() if single else swarm.pbest_position.copy(),
        personal_best_costs=swarm.pbest_cost[0].copy() if single else swarm.pbest_cost.copy(),
    )
