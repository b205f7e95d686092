"""Bit-for-bit equivalence with the optimiser as it was before the speed-ups.

``data/optimize_golden.json`` was recorded with commit 93b0790 (the last one before the suite
was made faster); the cells and runs of the three algorithms that use the evolutionary factor
(improved PSO, SDPSO, MDPSO) were recorded again when Eq. 19's Gram matrix was made exact,
because before that their rounding followed the CPU's BLAS kernel. For every (algorithm,
function) cell of the paper's shape (S = D = 20) at 150 iterations and 3 repetitions, seed 0:
the exact final values and a SHA-256 of the mean curve; and for every algorithm on a 6-D
Sphere the hashes of ``x`` and ``history`` with reflecting bounds, without a velocity clamp,
with given initial particles, and the improved PSO with shifted coefficients. Any change to
the floating-point operations, their order or the random numbers drawn shows up here.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planner_core.optimize import ALGORITHMS, minimize
from planner_core.optimize.benchmarks import sphere
from planner_core.optimize.suite import run_cell, suite_cells

GOLDEN = json.loads((Path(__file__).parent / "data" / "optimize_golden.json").read_text())
BOUNDS = np.tile([-100.0, 100.0], (6, 1))
START = np.random.default_rng(5).uniform(-100, 100, (3, 6))
VARIANTS: dict[str, dict[str, Any]] = {
    "reflect": {"options": {"bound_handling": "reflect"}, "repetitions": 2},
    "unclamped": {"options": {"velocity_clamp": None}, "repetitions": 2},
    "single_seeded": {"initial_positions": START},
}


def digest(values: Any) -> str:
    return hashlib.sha256(np.ascontiguousarray(values, dtype=np.float64).tobytes()).hexdigest()


@pytest.mark.parametrize(
    "spec",
    suite_cells(iterations=150, repetitions=3, seed=0),
    ids=lambda s: f"{s.algorithm}/{s.function}",
)
def test_cell_equals_the_recorded_one(spec: Any) -> None:
    golden = GOLDEN["cells"][f"{spec.algorithm}/{spec.function}"]
    cell = run_cell(spec)
    assert cell.finals == golden["finals"]
    assert digest(cell.curve) == golden["curve"]


@pytest.mark.parametrize("name", sorted(ALGORITHMS))
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_run_equals_the_recorded_one(name: str, variant: str) -> None:
    golden = GOLDEN["variants"][f"{name}/{variant}"]
    result = minimize(
        sphere, BOUNDS, algorithm=name, swarm_size=8, iterations=120, seed=11, **VARIANTS[variant]
    )
    assert np.atleast_1d(result.fun).tolist() == golden["fun"]
    assert digest(result.x) == golden["x"] and digest(result.history) == golden["history"]


def test_shifted_improved_pso_equals_the_recorded_one() -> None:
    golden = GOLDEN["variants"]["improved_pso/shifted"]
    result = minimize(
        sphere,
        BOUNDS,
        algorithm="improved_pso",
        swarm_size=8,
        iterations=120,
        seed=11,
        options={"fractional_coefficients": "shifted"},
        repetitions=2,
    )
    assert result.fun.tolist() == golden["fun"]
    assert digest(result.x) == golden["x"] and digest(result.history) == golden["history"]
