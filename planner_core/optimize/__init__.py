"""Particle swarm optimisers behind one scipy-style function, :func:`minimize`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from planner_core.optimize.algorithms import (
    ALGORITHMS,
    COMMON_DEFAULTS,
    AlgorithmSpec,
    fractional_coefficients,
)
from planner_core.optimize.result import IterationInfo, OptimizeResult
from planner_core.optimize.swarm import (
    RANDOM_BLOCK_NUMBERS,
    Callback,
    Objective,
    evolutionary_factor,
    make_result,
    mean_distances,
    resolve_seed,
    run_swarm,
)

__all__ = [
    "ALGORITHMS",
    "COMMON_DEFAULTS",
    "AlgorithmSpec",
    "IterationInfo",
    "OptimizeResult",
    "evolutionary_factor",
    "fractional_coefficients",
    "mean_distances",
    "memory_per_repetition",
    "minimize",
]


def memory_per_repetition(algorithm: str, swarm_size: int, dimension: int, iterations: int) -> int:
    """Approximate bytes one repetition of ``algorithm`` keeps (delayed PSOs keep histories).

    Counts the swarm's arrays and its block of random numbers. The delayed PSOs also store a
    row index per particle and iteration, and a log of the pbest positions that changed; the
    log is budgeted at a quarter of a pbest copy per iteration (the paper's functions change
    2-23 % of the pbests per iteration; it is at most one copy per iteration).
    """
    base = (24 * swarm_size * dimension + RANDOM_BLOCK_NUMBERS) * 8
    if algorithm in ("sdpso", "mdpso"):
        base += (iterations + 1) * ((swarm_size + 1) * 8 + swarm_size * dimension * 2)
    return base


def minimize(
    objective: Objective,
    bounds: ArrayLike,
    *,
    algorithm: str = "improved_pso",
    swarm_size: int = 20,
    iterations: int = 1000,
    seed: int
    | np.random.SeedSequence
    | np.random.Generator
    | Sequence[np.random.SeedSequence]
    | None = None,
    options: dict[str, Any] | None = None,
    callback: Callback | None = None,
    time_budget_s: float | None = None,
    repetitions: int | None = None,
    initial_positions: ArrayLike | None = None,
) -> OptimizeResult:
    """Minimise ``objective`` over a box with a particle swarm.

    Parameters
    ----------
    objective
        Scores a whole swarm at once: an array ``(..., S, D)`` of positions to ``(..., S)``.
    bounds
        ``(D, 2)`` array of ``[lower, upper]`` per dimension (or a ``(lower, upper)`` pair of
        length-D arrays).
    algorithm
        A name in :data:`ALGORITHMS`.
    swarm_size, iterations
        S and the number of iterations kmax.
    seed
        Seeds every random stream of the run; the result echoes it. An int or SeedSequence
        (None draws fresh entropy), a Generator used as the single run's only stream, or a
        list of R SeedSequences, one per repetition (the suite uses this to run a cell's
        repetitions in chunks).
    options
        Algorithm options overriding the registry defaults.
    callback
        Called after each iteration with an :class:`IterationInfo`; returning True stops
        the run (status ``"stopped"``).
    time_budget_s
        Stop with the best so far once this many seconds have passed.
    repetitions
        Run R independent repetitions at once, arrays ``(R, S, D)``; repetition r uses
        ``SeedSequence(seed).spawn(R)[r]`` and equals a single run with that seed exactly.
    initial_positions
        ``(k, D)`` (or ``(R, k, D)``) positions for the first k particles; the rest are
        drawn uniformly in the bounds.

    Returns
    -------
    OptimizeResult
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algorithm!r}; known: {sorted(ALGORITHMS)}")
    spec = ALGORITHMS[algorithm]
    lower, upper = _bounds(bounds)
    if swarm_size < 2:
        raise ValueError(f"swarm_size must be >= 2, got {swarm_size}")
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    if repetitions is not None and repetitions < 1:
        raise ValueError(f"repetitions must be >= 1, got {repetitions}")
    merged = spec.options(options)
    echoed: int | None
    if isinstance(seed, Sequence):
        if repetitions != len(seed):
            raise ValueError("a list of seeds needs repetitions equal to its length")
        generators = [np.random.default_rng(s) for s in seed]
        echoed = None
    elif isinstance(seed, np.random.Generator):
        generators = [seed] if repetitions is None else list(seed.spawn(repetitions))
        echoed = None
    else:
        sequence = resolve_seed(seed)
        echoed = int(sequence.entropy) if isinstance(sequence.entropy, int) else None
        if repetitions is None:
            generators = [np.random.default_rng(sequence)]
        else:
            generators = [np.random.default_rng(child) for child in sequence.spawn(repetitions)]
    initial = None
    if initial_positions is not None:
        initial = np.asarray(initial_positions, dtype=np.float64)
        if initial.shape[-1] != lower.size or initial.shape[-2] > swarm_size:
            raise ValueError(
                f"initial_positions must have shape (k <= {swarm_size}, {lower.size}), "
                f"got {initial.shape}"
            )
    swarm, history, nit, status, message, elapsed = run_swarm(
        spec.rule,
        objective,
        lower,
        upper,
        swarm_size=swarm_size,
        iterations=iterations,
        generators=generators,
        options=merged,
        initial_positions=initial,
        callback=callback,
        time_budget_s=time_budget_s,
    )
    return make_result(
        swarm,
        history,
        nit,
        status,
        message,
        elapsed,
        single=repetitions is None,
        seed=echoed,
        algorithm=algorithm,
        options=merged,
    )


def _bounds(bounds: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    array = np.asarray(bounds, dtype=np.float64)
    if array.ndim == 2 and array.shape[1] == 2:
        lower, upper = array[:, 0], array[:, 1]
    elif array.ndim == 2 and array.shape[0] == 2:
        lower, upper = array[0], array[1]
    else:
        raise ValueError(f"bounds must be (D, 2) or (2, D), got shape {array.shape}")
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
        raise ValueError("bounds must be finite")
    if np.any(upper <= lower):
        raise ValueError("every upper bound must exceed its lower bound")
    return lower.copy(), upper.copy()
