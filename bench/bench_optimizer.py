"""Per-iteration cost of the optimisers against pyswarms' GlobalBestPSO, measured in one run.

Sphere, S = 20, D = 20. Reports microseconds per iteration for a single run (pyswarms and
ours), and per repetition-iteration for 50 batched repetitions.
Run: python bench/bench_optimizer.py [--cpu]   (needs: pip install pyswarms)
``--cpu`` times CPU time instead of wall time (for a machine shared with other jobs).
"""

from __future__ import annotations

import argparse
import functools
import logging
import time

import numpy as np
from _timing import median_seconds as timed_median

from planner_core.optimize import ALGORITHMS, minimize
from planner_core.optimize.benchmarks import sphere

ITERATIONS = 2000
BOUNDS = np.tile([-100.0, 100.0], (20, 1))


def pyswarms_run() -> None:
    import pyswarms as ps

    optimizer = ps.single.GlobalBestPSO(
        n_particles=20,
        dimensions=20,
        options={"c1": 2.0, "c2": 2.0, "w": 0.7},
        bounds=(BOUNDS[:, 0], BOUNDS[:, 1]),
    )
    optimizer.optimize(sphere, iters=ITERATIONS, verbose=False)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cpu", action="store_true", help="time CPU time, not wall time")
    cpu = parser.parse_args().cpu
    median_seconds = functools.partial(
        timed_median, clock=time.process_time if cpu else time.perf_counter
    )
    logging.disable(logging.INFO)
    baseline = median_seconds(pyswarms_run, 5) / ITERATIONS
    print(f"pyswarms GlobalBestPSO: {baseline * 1e6:.1f} us/iteration (baseline)")
    for name in ALGORITHMS:
        single = (
            median_seconds(
                lambda name=name: minimize(
                    sphere, BOUNDS, algorithm=name, swarm_size=20, iterations=ITERATIONS, seed=1
                ),
                5,
            )
            / ITERATIONS
        )
        batched = median_seconds(
            lambda name=name: minimize(
                sphere,
                BOUNDS,
                algorithm=name,
                swarm_size=20,
                iterations=ITERATIONS,
                seed=1,
                repetitions=50,
            ),
            3,
        ) / (ITERATIONS * 50)
        print(
            f"{name:13s} single {single * 1e6:6.1f} us/iteration "
            f"({single / baseline:4.2f}x pyswarms); batched x50 {batched * 1e6:5.1f} "
            f"us/repetition-iteration ({batched / baseline:4.2f}x)"
        )
    print(f"medians of repeated runs ({'CPU' if cpu else 'wall'} time)")


if __name__ == "__main__":
    main()
