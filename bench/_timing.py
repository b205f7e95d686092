"""Shared helpers for the bench scripts: medians of repeated timings."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def median_seconds(
    function: Callable[[], object],
    repeats: int,
    warmup: int = 1,
    clock: Callable[[], float] = time.perf_counter,
) -> float:
    """Median time of ``function()`` over ``repeats`` runs after ``warmup`` runs.

    ``clock`` is wall time by default; ``time.process_time`` counts only this process's CPU
    time, which other jobs on a shared machine disturb far less.
    """
    for _ in range(warmup):
        function()
    times = []
    for _ in range(repeats):
        started = clock()
        function()
        times.append(clock() - started)
    return statistics.median(times)
