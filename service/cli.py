"""The ``pathplan`` command line.

``pathplan bench`` runs the Table II benchmark suite; ``pathplan plan`` plans one path on a
built-in map (optionally plotting it next to the cubic-segments method).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np

from planner_core.benchmarks import FUNCTIONS
from planner_core.optimize import ALGORITHMS
from planner_core.suite import PAPER_PROTOCOL, QUICK_PRESET, CellResult, run_cell, suite_cells

PRESETS = {"paper": PAPER_PROTOCOL, "quick": QUICK_PRESET}


def _parse_options(items: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``algorithm.option=value`` pairs (values parsed as JSON where possible)."""
    options: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        algorithm, dot, name = key.partition(".")
        if not sep or not dot:
            raise SystemExit(f"--option needs algorithm.name=value, got {item!r}")
        try:
            value: Any = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        options.setdefault(algorithm, {})[name] = value
    return options


def format_table(cells: Sequence[CellResult], algorithms: Sequence[str]) -> str:
    """A Table II-shaped text table: rows per function and statistic, columns per algorithm."""
    width = 12
    header = f"{'':16}{'':10}" + "".join(f"{a:>{width}}" for a in algorithms)
    lines = [header, "-" * len(header)]
    by_key = {(c.function, c.algorithm): c for c in cells}
    for function in dict.fromkeys(c.function for c in cells):
        for label, attribute in (("Optimum", "best"), ("Mean", "mean"), ("Std. Dev.", "std")):
            row = f"{FUNCTIONS[function].title if label == 'Optimum' else '':16}{label:10}"
            for algorithm in algorithms:
                cell = by_key.get((function, algorithm))
                row += f"{getattr(cell, attribute):>{width}.3g}" if cell else f"{'-':>{width}}"
            lines.append(row)
        row = f"{'':16}{'Rate':10}"
        for algorithm in algorithms:
            cell = by_key.get((function, algorithm))
            row += f"{cell.success_rate:>{width}.0%}" if cell else f"{'-':>{width}}"
        lines.append(row)
    return "\n".join(lines)


def plot_curves(cells: Sequence[CellResult], path: Path) -> None:
    """Figs. 5-8 layout: log10 mean best fitness vs iteration, a panel per function."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    functions = list(dict.fromkeys(c.function for c in cells))
    columns = min(2, len(functions))
    rows = (len(functions) + columns - 1) // columns
    figure, axes = plt.subplots(rows, columns, figsize=(6 * columns, 4 * rows), squeeze=False)
    styles = ["-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1))]
    for axis, function in zip(axes.flat, functions, strict=False):
        for index, cell in enumerate(c for c in cells if c.function == function):
            curve = np.log10(np.maximum(np.asarray(cell.curve), 1e-300))
            axis.plot(
                cell.curve_iterations,
                curve,
                linestyle=styles[index % len(styles)],
                label=ALGORITHMS[cell.algorithm].title.split(" (")[0],
            )
        axis.set_title(f"Mean fitness of function {FUNCTIONS[function].title}")
        axis.set_xlabel("iteration")
        axis.set_ylabel("log10(mean fitness)")
        axis.legend(fontsize=8)
    for axis in list(axes.flat)[len(functions) :]:
        axis.set_visible(False)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def bench(args: argparse.Namespace) -> int:
    """Run the suite, print the table, write JSON (and a PNG when matplotlib is present)."""
    preset = dict(PRESETS[args.preset])
    for key in ("swarm_size", "dimension", "iterations", "repetitions"):
        if getattr(args, key) is not None:
            preset[key] = getattr(args, key)
    algorithms = args.algorithms or list(ALGORITHMS)
    specs = suite_cells(
        algorithms, args.functions, seed=args.seed, options=_parse_options(args.option), **preset
    )
    total_iterations = sum(s.iterations * s.repetitions for s in specs)
    started = time.perf_counter()
    results: list[CellResult] = []
    done_iterations = 0

    def show(extra: str = "") -> None:
        share = done_iterations / total_iterations
        bar = "#" * int(30 * share)
        elapsed = time.perf_counter() - started
        sys.stderr.write(
            f"\r[{bar:<30}] {share:6.1%} {len(results)}/{len(specs)} cells {elapsed:7.1f}s {extra}"
        )
        sys.stderr.flush()

    show()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = {pool.submit(run_cell, spec): spec for spec in specs}
        for future in as_completed(futures):
            spec = futures[future]
            results.append(future.result())
            done_iterations += spec.iterations * spec.repetitions
            show(f"{spec.algorithm}/{spec.function}")
    sys.stderr.write("\n")
    order = {(s.function, s.algorithm): i for i, s in enumerate(specs)}
    results.sort(key=lambda c: order[(c.function, c.algorithm)])
    wall = time.perf_counter() - started
    print(format_table(results, algorithms))
    print(f"\n{len(results)} cells, {preset} seed={args.seed}, jobs={args.jobs}")
    print(f"wall time {wall:.1f} s")
    payload = {
        "settings": {
            **preset,
            "seed": args.seed,
            "algorithms": algorithms,
            "options": _parse_options(args.option),
        },
        "wall_time_s": wall,
        "cells": [asdict(c) for c in results],
    }
    if args.json:
        Path(args.json).write_text(json.dumps(payload, indent=1))
        print(f"results: {args.json}")
    if args.plot:
        try:
            plot_curves(results, Path(args.plot))
            print(f"convergence curves: {args.plot}")
        except ImportError:
            print("matplotlib is not installed: no plot (pip install 'pathplan[plot]')")
    return 0


def plan_command(args: argparse.Namespace) -> int:
    """Plan one of a built-in map's cases and print a summary (and a plot)."""
    from planner_core.grid_map import BUILTIN_MAPS
    from planner_core.planner import PlanSettings, plan

    builtin = BUILTIN_MAPS[args.map]
    start, goal = builtin.cases[args.case]
    settings = PlanSettings.paper(seed=args.seed) if args.paper else PlanSettings(seed=args.seed)
    results = [plan(builtin.grid, start, goal, settings)]
    labels = ["Bezier + improved PSO" + (" (paper method)" if args.paper else "")]
    if args.compare:
        results.append(plan(builtin.grid, start, goal, replace(settings, method="cubic_segments")))
        labels.append("cubic segments + MDPSO")
    for label, result in zip(labels, results, strict=True):
        cost = result.cost
        print(
            f"{label}: {result.status}, J {cost['total']:.1f}, length {cost['length']:.1f}, "
            f"max|k| {cost['max_curvature']:.4f}, "
            f"max|dk/dt| {cost['max_curvature_derivative']:.4f}, "
            f"clearance {result.min_clearance:.2f}, {result.elapsed_s * 1e3:.0f} ms, "
            f"seed {result.seed}"
        )
        if result.joint_curvature_jumps is not None:
            print(f"  curvature jumps at the joints: {np.round(result.joint_curvature_jumps, 4)}")
    if args.plot:
        from service.plots import plot_plans

        title = f"{args.map} case {args.case}: {start} -> {goal}, seed {args.seed}"
        plot_plans(builtin.grid, results, labels, args.plot, title)
        print(f"plot: {args.plot}")
    return 0 if all(r.feasible for r in results) else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pathplan", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    b = commands.add_parser("bench", help="run the Table II benchmark suite")
    b.add_argument("--preset", choices=sorted(PRESETS), default="paper")
    b.add_argument("--algorithms", nargs="+", choices=sorted(ALGORITHMS))
    b.add_argument("--functions", nargs="+", choices=sorted(FUNCTIONS))
    b.add_argument("--swarm-size", dest="swarm_size", type=int)
    b.add_argument("--dimension", type=int)
    b.add_argument("--iterations", type=int)
    b.add_argument("--repetitions", type=int)
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--option", action="append", default=[], help="algorithm.name=value")
    b.add_argument("--jobs", type=int, default=2, help="worker processes (cells run in parallel)")
    b.add_argument("--json", default="bench-results.json", help="write results here ('' to skip)")
    b.add_argument("--plot", default="bench-curves.png", help="write Figs. 5-8 here ('' to skip)")
    b.set_defaults(handler=bench)
    p = commands.add_parser("plan", help="plan a built-in map's case")
    p.add_argument("--map", default="paper_fig3", choices=["paper_fig3"])
    p.add_argument("--case", default="I", choices=["I", "II"])
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--paper", action="store_true", help="the paper's exact method")
    p.add_argument("--compare", action="store_true", help="also plan with cubic segments")
    p.add_argument("--plot", default="", help="write a PNG/SVG of the path and its curvature")
    p.set_defaults(handler=plan_command)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pathplan`` console script."""
    args = build_parser().parse_args(argv)
    return int(args.handler(args))


if __name__ == "__main__":
    raise SystemExit(main())
