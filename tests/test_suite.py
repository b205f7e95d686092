"""The benchmark functions (Table I) and the suite runner (Table II statistics)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from planner_core.optimize.benchmarks import FUNCTIONS
from planner_core.optimize.suite import (
    downsample_curve,
    estimated_cost,
    longest_first,
    run_cell,
    run_suite,
    suite_cells,
)


def test_functions_at_their_optima_and_elsewhere() -> None:
    d = 20
    assert FUNCTIONS["sphere"].function(np.zeros(d)) == 0
    assert FUNCTIONS["rosenbrock"].function(np.ones(d)) == 0
    # The float64 floor of Penalized I at x = -1 is the 2.35e-32 all algorithms reach in Table II.
    assert FUNCTIONS["penalized_1"].function(-np.ones(d)) == pytest.approx(2.3558e-32, rel=1e-4)
    assert FUNCTIONS["schwefel_2_21"].function(np.array([1.0, -7.0, 3.0])) == 7.0
    assert FUNCTIONS["rosenbrock"].function(np.zeros(2)) == 1.0
    x = np.full(3, 12.0)  # u = 100 * (12 - 10)^4 = 1600 per coordinate
    y = 1 + 13 / 4
    body = (
        10 * np.sin(np.pi * y) ** 2
        + 2 * (y - 1) ** 2 * (1 + 10 * np.sin(np.pi * y) ** 2)
        + (y - 1) ** 2
    )
    assert FUNCTIONS["penalized_1"].function(x) == pytest.approx(np.pi / 3 * body + 4800)
    table = {f.name: (f.lower, f.upper, f.threshold) for f in FUNCTIONS.values()}
    assert table["rosenbrock"] == (-30, 30, 100) and table["penalized_1"] == (-50, 50, 0.01)


def test_functions_are_batched() -> None:
    x = np.random.default_rng(0).uniform(-5, 5, (3, 4, 6))
    for f in FUNCTIONS.values():
        batched = f.function(x)
        assert batched.shape == (3, 4)
        assert batched[1, 2] == pytest.approx(f.function(x[1, 2]))


def test_suite_statistics_and_curves() -> None:
    result = run_suite(
        ["pso_ldiw", "improved_pso"],
        ["sphere", "rosenbrock"],
        dimension=5,
        iterations=200,
        repetitions=6,
        seed=1,
    )
    assert len(result.cells) == 4 and result.status == "succeeded"
    cell = result.cell("improved_pso", "sphere")
    finals = np.array(cell.finals)
    assert cell.best == finals.min() and cell.mean == pytest.approx(finals.mean())
    assert cell.std == pytest.approx(finals.std())
    assert cell.success_rate == np.mean(finals <= 0.01)
    assert cell.curve_iterations[0] == 0 and cell.curve_iterations[-1] == 200
    assert cell.curve[-1] == pytest.approx(finals.mean())


def test_cell_results_do_not_depend_on_chunking_or_the_other_cells() -> None:
    spec = suite_cells(["mdpso"], ["sphere"], dimension=4, iterations=60, repetitions=5, seed=2)[0]
    whole = run_cell(spec)
    chunked = run_cell(replace(spec, memory_limit_bytes=1))
    assert whole.finals == chunked.finals
    alone = run_suite(["mdpso"], ["sphere"], dimension=4, iterations=60, repetitions=5, seed=2)
    assert alone.cells[0].finals == whole.finals


def test_suite_progress_can_stop_it() -> None:
    seen = []

    def progress(done: int, total: int, info) -> bool:  # type: ignore[no-untyped-def]
        seen.append((done, total, info.iteration))
        return done == 1 and info.iteration == 10

    result = run_suite(
        ["fopso"],
        ["sphere", "rosenbrock"],
        dimension=3,
        iterations=50,
        repetitions=2,
        progress=progress,
    )
    assert result.status == "stopped" and len(result.cells) == 2
    assert result.cells[1].iterations == 10 and seen[0][:2] == (0, 2)


def test_downsample_keeps_ends_and_limit() -> None:
    iterations, values = downsample_curve(np.arange(20001.0))
    assert len(iterations) <= 500 and iterations[0] == 0 and iterations[-1] == 20000
    assert values == [float(i) for i in iterations]


def test_unknown_names_are_rejected() -> None:
    with pytest.raises(ValueError):
        suite_cells(["nope"])
    with pytest.raises(ValueError):
        suite_cells(functions=["ackley"])
    with pytest.raises(ValueError):
        suite_cells(["fopso"], options={"fopso": {"bad": 1}})


def test_a_delayed_cell_of_the_paper_protocol_runs_in_one_chunk() -> None:
    from planner_core.optimize import memory_per_repetition

    spec = suite_cells(["mdpso"], ["sphere"])[0]
    per_repetition = memory_per_repetition("mdpso", 20, 20, 20000)
    assert spec.repetitions * per_repetition <= spec.memory_limit_bytes


def test_cells_start_longest_first() -> None:
    cells = suite_cells(iterations=100, repetitions=4, dimension=6)
    order = longest_first(cells)
    assert sorted(order, key=lambda c: (c.algorithm, c.function)) == sorted(
        cells, key=lambda c: (c.algorithm, c.function)
    )
    costs = [estimated_cost(c) for c in order]
    assert costs == sorted(costs, reverse=True)
    assert (order[0].algorithm, order[0].function) == ("mdpso", "penalized_1")
    doubled = replace(cells[0], iterations=200)
    assert estimated_cost(doubled) == 2 * estimated_cost(cells[0])
