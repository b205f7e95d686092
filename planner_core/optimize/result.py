"""The result object every optimiser run returns (in the manner of scipy's OptimizeResult)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

__all__ = ["IterationInfo", "OptimizeResult", "Status"]

Status = Literal["succeeded", "stopped", "time_budget_exhausted"]


@dataclass(frozen=True)
class IterationInfo:
    """What a callback sees after every iteration.

    Attributes:
        iteration: iterations done so far (1-based).
        iterations: the planned number of iterations.
        best_cost: best cost so far, shape ``(R,)`` (one value per repetition).
        best_position: best position so far, shape ``(R, D)``.
        elapsed_s: seconds since the run started.
    """

    iteration: int
    iterations: int
    best_cost: NDArray[np.float64]
    best_position: NDArray[np.float64]
    elapsed_s: float


@dataclass(frozen=True)
class OptimizeResult:
    """Outcome of :func:`planner_core.optimize.minimize`.

    For a single run (``repetitions=None``) ``x`` has shape ``(D,)``, ``fun`` is a float and
    ``history`` has shape ``(nit + 1,)``; for a batched run they gain a leading repetition axis
    ``R``.

    Attributes:
        x: best position found.
        fun: its cost.
        history: best cost after 0, 1, ..., nit iterations.
        nit: iterations run.
        nfev: objective evaluations (particles scored, over all repetitions).
        seed: the seed the run's random streams came from (echo it to reproduce the run).
        algorithm: registry name of the algorithm.
        options: the algorithm options used (defaults filled in).
        status: ``"succeeded"`` (all iterations ran), ``"stopped"`` (a callback asked), or
            ``"time_budget_exhausted"``.
        message: a human-readable account of the status.
        elapsed_s: wall time of the run.
        personal_bests: every particle's best position, shape ``(S, D)`` (``(R, S, D)``
            batched); None where no swarm ran.
        personal_best_costs: their costs, shape ``(S,)`` (``(R, S)``).
    """

    x: NDArray[np.float64]
    fun: Any
    history: NDArray[np.float64]
    nit: int
    nfev: int
    seed: int | None
    algorithm: str
    options: dict[str, Any] = field(default_factory=dict)
    status: Status = "succeeded"
    message: str = ""
    elapsed_s: float = 0.0
    personal_bests: NDArray[np.float64] | None = None
    personal_best_costs: NDArray[np.float64] | None = None

    @property
    def success(self) -> bool:
        """True when every planned iteration ran."""
        return self.status == "succeeded"
