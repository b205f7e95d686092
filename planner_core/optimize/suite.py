"""The benchmark suite: algorithms x functions, with Table II statistics and Figs. 5-8 curves.

Each (algorithm, function) cell runs all its repetitions as one batched swarm (in chunks when
the delayed PSOs' histories would exceed ``memory_limit_bytes``). A cell's random streams come
from ``SeedSequence(seed, spawn_key=(crc32(algorithm), crc32(function)))``, so a cell's result
does not depend on which other cells run, nor on the order or the process they run in.
"""

from __future__ import annotations

import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner_core.optimize import ALGORITHMS, IterationInfo, memory_per_repetition, minimize
from planner_core.optimize.benchmarks import FUNCTIONS

__all__ = [
    "PAPER_PROTOCOL",
    "QUICK_PRESET",
    "CellProgress",
    "CellResult",
    "CellSpec",
    "SuiteResult",
    "downsample_curve",
    "estimated_cost",
    "longest_first",
    "run_cell",
    "run_suite",
    "suite_cells",
]

PAPER_PROTOCOL: dict[str, int] = {
    "swarm_size": 20,
    "dimension": 20,
    "iterations": 20000,
    "repetitions": 50,
}
QUICK_PRESET: dict[str, int] = {
    "swarm_size": 20,
    "dimension": 10,
    "iterations": 500,
    "repetitions": 5,
}
MAX_CURVE_POINTS = 500


@dataclass(frozen=True)
class CellSpec:
    """One (algorithm, function) cell of the suite."""

    algorithm: str
    function: str
    swarm_size: int
    dimension: int
    iterations: int
    repetitions: int
    seed: int
    options: dict[str, Any] = field(default_factory=dict)
    memory_limit_bytes: int = 1 << 30


@dataclass(frozen=True)
class CellProgress:
    """Progress inside one cell, passed to a cell's progress callback."""

    algorithm: str
    function: str
    iteration: int
    iterations: int
    chunk: int
    chunks: int


@dataclass(frozen=True)
class CellResult:
    """Table II statistics of one cell, and its mean convergence curve (Figs. 5-8).

    ``best``, ``mean`` and ``std`` (population, ddof 0) are over the repetitions' final best
    costs; ``success_rate`` is the share of repetitions at or below Table I's threshold;
    ``curve`` is the mean best cost per iteration at the iterations in ``curve_iterations``
    (at most 500 points, always including the first and last iteration).
    """

    algorithm: str
    function: str
    best: float
    mean: float
    std: float
    success_rate: float
    threshold: float
    finals: list[float]
    curve_iterations: list[int]
    curve: list[float]
    elapsed_s: float
    repetitions: int
    iterations: int
    status: str = "succeeded"


@dataclass(frozen=True)
class SuiteResult:
    """All cells of a suite run, with the settings that produced them."""

    cells: list[CellResult]
    swarm_size: int
    dimension: int
    iterations: int
    repetitions: int
    seed: int
    elapsed_s: float
    status: str = "succeeded"

    def cell(self, algorithm: str, function: str) -> CellResult:
        """The cell for an (algorithm, function) pair."""
        for cell in self.cells:
            if cell.algorithm == algorithm and cell.function == function:
                return cell
        raise KeyError((algorithm, function))


def downsample_curve(
    curve: np.ndarray, points: int = MAX_CURVE_POINTS
) -> tuple[list[int], list[float]]:
    """Pick at most ``points`` evenly spread iterations (first and last included)."""
    count = curve.shape[-1]
    index = np.unique(np.linspace(0, count - 1, min(points, count)).round().astype(np.int64))
    return index.tolist(), curve[index].tolist()


def cell_seed(seed: int, algorithm: str, function: str) -> np.random.SeedSequence:
    """The seed sequence of one cell (independent of the other cells run)."""
    key = (zlib.crc32(algorithm.encode()), zlib.crc32(function.encode()))
    return np.random.SeedSequence(seed, spawn_key=key)


def suite_cells(
    algorithms: Sequence[str] | None = None,
    functions: Sequence[str] | None = None,
    *,
    swarm_size: int = PAPER_PROTOCOL["swarm_size"],
    dimension: int = PAPER_PROTOCOL["dimension"],
    iterations: int = PAPER_PROTOCOL["iterations"],
    repetitions: int = PAPER_PROTOCOL["repetitions"],
    seed: int = 0,
    options: dict[str, dict[str, Any]] | None = None,
    memory_limit_bytes: int = 1 << 30,
) -> list[CellSpec]:
    """The cells of a suite run, in (function, algorithm) order; names are validated."""
    algorithms = list(algorithms or ALGORITHMS)
    functions = list(functions or FUNCTIONS)
    for name in algorithms:
        if name not in ALGORITHMS:
            raise ValueError(f"unknown algorithm {name!r}; known: {sorted(ALGORITHMS)}")
    for name in functions:
        if name not in FUNCTIONS:
            raise ValueError(f"unknown function {name!r}; known: {sorted(FUNCTIONS)}")
    for name in options or {}:
        if name not in algorithms:
            raise ValueError(f"options given for {name!r}, which is not in the run")
        ALGORITHMS[name].options((options or {})[name])
    if dimension < 2:
        raise ValueError("dimension must be >= 2 (Rosenbrock needs two)")
    return [
        CellSpec(
            algorithm,
            function,
            swarm_size,
            dimension,
            iterations,
            repetitions,
            seed,
            dict((options or {}).get(algorithm, {})),
            memory_limit_bytes,
        )
        for function in functions
        for algorithm in algorithms
    ]


# CPU seconds of one cell at S = D = 20, 600 iterations and 50 repetitions on the project's
# 2-vCPU machine, split into the algorithm's share and the function's (a cell costs about the
# sum): enough to start the longest cells first, so that a pool of workers ends together.
_ALGORITHM_COST = {
    "mdpso": 0.91,
    "sdpso": 0.80,
    "improved_pso": 0.76,
    "fopso": 0.34,
    "pso_tvac": 0.32,
    "pso_ldiw": 0.30,
}
_FUNCTION_COST = {"sphere": 0.0, "schwefel_2_21": 0.05, "rosenbrock": 0.08, "penalized_1": 0.5}


def estimated_cost(spec: CellSpec) -> float:
    """A cell's expected CPU seconds (from ``_ALGORITHM_COST`` and ``_FUNCTION_COST``)."""
    unit = _ALGORITHM_COST.get(spec.algorithm, 1.0) + _FUNCTION_COST.get(spec.function, 0.5)
    size = spec.swarm_size * spec.dimension / 400 * spec.iterations / 600 * spec.repetitions / 50
    return unit * size


def longest_first(cells: Sequence[CellSpec]) -> list[CellSpec]:
    """The cells in the order a pool should start them: the longest first (a greedy schedule
    whose last cell to finish is a short one)."""
    return sorted(cells, key=estimated_cost, reverse=True)


def run_cell(
    spec: CellSpec, progress: Callable[[CellProgress], bool | None] | None = None
) -> CellResult:
    """Run one cell; ``progress`` is called every iteration and may return True to stop."""
    started = time.perf_counter()
    bench = FUNCTIONS[spec.function]
    bounds = np.tile([bench.lower, bench.upper], (spec.dimension, 1))
    per_repetition = memory_per_repetition(
        spec.algorithm, spec.swarm_size, spec.dimension, spec.iterations
    )
    chunk = max(1, min(spec.repetitions, spec.memory_limit_bytes // per_repetition))
    children = cell_seed(spec.seed, spec.algorithm, spec.function).spawn(spec.repetitions)
    chunks = [children[i : i + chunk] for i in range(0, spec.repetitions, chunk)]
    finals: list[np.ndarray] = []
    curves: list[np.ndarray] = []
    status = "succeeded"
    for number, seeds in enumerate(chunks):

        def report(info: IterationInfo, number: int = number) -> bool | None:
            assert progress is not None
            return progress(
                CellProgress(
                    spec.algorithm,
                    spec.function,
                    info.iteration,
                    info.iterations,
                    number,
                    len(chunks),
                )
            )

        result = minimize(
            bench.function,
            bounds,
            algorithm=spec.algorithm,
            swarm_size=spec.swarm_size,
            iterations=spec.iterations,
            seed=seeds,
            options=spec.options,
            callback=None if progress is None else report,
            repetitions=len(seeds),
        )
        finals.append(np.atleast_1d(result.fun))
        curves.append(np.atleast_2d(result.history))
        if result.status != "succeeded":
            status = result.status
            break
    final = np.concatenate(finals)
    shortest = min(c.shape[-1] for c in curves)
    mean_curve = np.concatenate([c[:, :shortest] for c in curves]).mean(axis=0)
    iterations, curve = downsample_curve(mean_curve)
    return CellResult(
        algorithm=spec.algorithm,
        function=spec.function,
        best=float(final.min()),
        mean=float(final.mean()),
        std=float(final.std()),
        success_rate=float(np.mean(final <= bench.threshold)),
        threshold=bench.threshold,
        finals=final.tolist(),
        curve_iterations=iterations,
        curve=curve,
        elapsed_s=time.perf_counter() - started,
        repetitions=int(final.size),
        iterations=shortest - 1,
        status=status,
    )


def run_suite(
    algorithms: Sequence[str] | None = None,
    functions: Sequence[str] | None = None,
    *,
    swarm_size: int = PAPER_PROTOCOL["swarm_size"],
    dimension: int = PAPER_PROTOCOL["dimension"],
    iterations: int = PAPER_PROTOCOL["iterations"],
    repetitions: int = PAPER_PROTOCOL["repetitions"],
    seed: int = 0,
    options: dict[str, dict[str, Any]] | None = None,
    progress: Callable[[int, int, CellProgress], bool | None] | None = None,
    memory_limit_bytes: int = 1 << 30,
) -> SuiteResult:
    """Run the suite in this process, one cell after another.

    ``progress(done_cells, total_cells, cell_progress)`` is called every iteration and may
    return True to stop (the suite then reports the cells done so far, status ``"stopped"``).
    The defaults are the paper's protocol (S = 20, D = 20, 20000 iterations, 50 repetitions).
    """
    started = time.perf_counter()
    cells = suite_cells(
        algorithms,
        functions,
        swarm_size=swarm_size,
        dimension=dimension,
        iterations=iterations,
        repetitions=repetitions,
        seed=seed,
        options=options,
        memory_limit_bytes=memory_limit_bytes,
    )
    results: list[CellResult] = []
    status = "succeeded"
    for index, spec in enumerate(cells):

        def report(info: CellProgress, index: int = index) -> bool | None:
            return None if progress is None else progress(index, len(cells), info)

        cell = run_cell(spec, report)
        results.append(cell)
        if cell.status != "succeeded":
            status = cell.status
            break
    return SuiteResult(
        results,
        swarm_size,
        dimension,
        iterations,
        repetitions,
        seed,
        time.perf_counter() - started,
        status,
    )
