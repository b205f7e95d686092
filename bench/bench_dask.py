"""A benchmark-suite job on a Dask LocalCluster with 1 and then 2 workers, timed in one run.

The suite's (algorithm, function) cells are separate tasks (as the service submits them), so
more workers should finish sooner. Default: the paper's protocol (24 cells, S = 20, D = 20,
50 repetitions) with 2000 iterations instead of 20000 to keep the run short.
Run: python bench/bench_dask.py [--iterations 20000]   (needs: pip install 'pathplan[dask]')
"""

from __future__ import annotations

import argparse
import time

from distributed import Client, LocalCluster

from planner_core.optimize.suite import run_cell, suite_cells


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--iterations", type=int, default=2000)
    parser.add_argument("--repetitions", type=int, default=50)
    args = parser.parse_args()
    specs = suite_cells(iterations=args.iterations, repetitions=args.repetitions, seed=0)
    times: dict[int, float] = {}
    finals: dict[int, list[list[float]]] = {}
    for workers in (1, 2):
        with (
            LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
            ) as cluster,
            Client(cluster) as client,
        ):
            client.run(lambda: __import__("planner_core.optimize.suite"))
            started = time.perf_counter()
            results = client.gather(client.map(run_cell, specs, pure=False))
            times[workers] = time.perf_counter() - started
            finals[workers] = [cell.finals for cell in results]
        print(f"{workers} worker(s): {len(specs)} cells in {times[workers]:.1f} s")
    assert finals[1] == finals[2], "results must not depend on the number of workers"
    print(f"speed-up with 2 workers: {times[1] / times[2]:.2f}x (same results bit for bit)")


if __name__ == "__main__":
    main()
