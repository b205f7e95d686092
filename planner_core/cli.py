"""The ``pathplan`` command line: ``pathplan plan`` on any map, ``pathplan bench`` for Table II.

``pathplan plan`` builds a plan request, the same JSON as ``POST /v1/plans`` takes, from
``--request``, ``--map``, ``--start``/``--goal``, ``--seed`` and ``--set group.field=value``
(the API's names), checks it with the API's own model and limits, plans, prints the verdict
and the cost, and writes the API's ``PlanResult`` JSON (``--out``), its ROS ``nav_msgs/Path``
(``--nav-path``) and a figure (``--plot``).
Exit status: 0 feasible, 1 infeasible (or no free path at all), 2 bad input.

It needs neither FastAPI nor uvicorn; ``--plot`` needs matplotlib.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from planner_core.contract import (
    PlanRequest,
    PlanResult,
    PreparedPlan,
    RequestError,
    prepare_plan,
)
from planner_core.maps import BUILTIN_MAPS, MapError, map_object
from planner_core.optimize import ALGORITHMS
from planner_core.optimize.benchmarks import FUNCTIONS
from planner_core.optimize.suite import (
    PAPER_PROTOCOL,
    QUICK_PRESET,
    CellResult,
    longest_first,
    run_cell,
    suite_cells,
)
from planner_core.planning import NoPathError, PlanningError, plan
from planner_core.planning import PlanResult as PlannedPath

PRESETS = {"paper": PAPER_PROTOCOL, "quick": QUICK_PRESET}
FEASIBLE, INFEASIBLE, BAD_INPUT = 0, 1, 2
MAX_SPANS = 5


class InputError(Exception):
    """Bad input: the problem's title and detail, and each offending field as the API names it."""

    def __init__(self, title: str, detail: str, fields: Sequence[tuple[str, str]] = ()) -> None:
        super().__init__(detail)
        self.title, self.detail, self.fields = title, detail, list(fields)


# -- pathplan plan: the request -----------------------------------------------------------


def _point(text: str) -> dict[str, float]:
    """``x,y`` or ``x,y,heading`` (radians) as the request's pose object."""
    parts = text.split(",")
    try:
        values = [float(part) for part in parts]
    except ValueError:
        values = []
    if len(values) not in (2, 3):
        raise argparse.ArgumentTypeError(
            f"expected x,y or x,y,heading (map units, radians), got {text!r}"
        )
    return dict(zip(("x", "y", "heading"), values, strict=False))


def _setting(text: str) -> tuple[list[str], Any]:
    """``group.field=value``: the dotted path and the value (JSON where it parses, else text)."""
    key, sep, raw = text.partition("=")
    path = key.strip().split(".")
    if not sep or not all(path):
        raise argparse.ArgumentTypeError(f"expected group.field=value, got {text!r}")
    try:
        value: Any = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    return path, value


def set_path(request: dict[str, Any], path: Sequence[str], value: Any) -> None:
    """Set ``request[path[0]][path[1]]... = value``, making the groups on the way."""
    node = request
    for depth, name in enumerate(path[:-1]):
        child = node.setdefault(name, {})
        if not isinstance(child, dict):
            field = "body." + ".".join(path[: depth + 1])
            raise InputError("Invalid request", f"{field} is not a group", [(field, "not a group")])
        node = child
    node[path[-1]] = value


def _read_request(path: str) -> dict[str, Any]:
    try:
        value = json.loads(Path(path).read_text())
    except OSError as exc:
        raise InputError("Cannot read the request", f"{path}: {exc.strerror}") from exc
    except json.JSONDecodeError as exc:
        raise InputError("Invalid JSON", f"{path} is not valid JSON: {exc}") from exc
    if not isinstance(value, dict):
        raise InputError("Invalid request", f"{path} must hold a JSON object", [("body", "")])
    return value


def request_json(args: argparse.Namespace) -> dict[str, Any]:
    """The plan request the options describe: ``--request``, then each option over it."""
    request = _read_request(args.request) if args.request else {}
    if args.map is not None:
        try:
            request["map"] = map_object(args.map)
        except MapError as exc:
            field = f"--map {exc.field}" if exc.field != "map" else "--map"
            raise InputError("Invalid map", str(exc), [(field, str(exc))]) from exc
    if args.case is not None:
        spec = request.get("map", {"builtin": "paper_fig3"})
        builtin = BUILTIN_MAPS.get(spec.get("builtin", "")) if isinstance(spec, dict) else None
        if builtin is None or args.case not in builtin.cases:
            raise InputError("Invalid case", f"--case {args.case} needs a built-in map with it")
        name = builtin.name
        start, goal = builtin.cases[args.case]
        request["map"] = {"builtin": name}
        request["start"] = {"x": start[0], "y": start[1]}
        request["goal"] = {"x": goal[0], "y": goal[1]}
        if builtin.robot_radius > 0 and "inflation_radius" not in request.get("search", {}):
            set_path(request, ["search", "inflation_radius"], builtin.robot_radius)
    if args.start is not None:
        request["start"] = args.start
    if args.goal is not None:
        request["goal"] = args.goal
    if args.seed is not None:
        set_path(request, ["optimizer", "seed"], args.seed)
    if args.paper:
        set_path(request, ["search", "paper_method"], True)
    for path, value in args.set:
        set_path(request, path, value)
    return request


def validate(request: dict[str, Any]) -> tuple[PlanRequest, PreparedPlan]:
    """The request checked as the API checks it: the model, then the limits, map and endpoints."""
    try:
        model = PlanRequest.model_validate(request)
    except ValidationError as exc:
        fields = [
            ("body." + ".".join(str(part) for part in e["loc"]) if e["loc"] else "body", e["msg"])
            for e in exc.errors()
        ]
        detail = f"{fields[0][0]}: {fields[0][1]}"
        if len(fields) > 1:
            detail += f" (and {len(fields) - 1} more)"
        raise InputError("Invalid request", detail, fields) from exc
    try:
        return model, prepare_plan(model)
    except RequestError as exc:
        title = "Invalid map" if exc.field.startswith("body.map") else "Invalid request"
        if exc.limit:
            title = "Request too large" if exc.too_large else "Request over a limit"
        detail = f"{exc} ({exc.limit})" if exc.limit else str(exc)
        raise InputError(title, detail, [(exc.field, str(exc))]) from exc


# -- pathplan plan: planning and reporting ------------------------------------------------


@dataclass(frozen=True)
class Planned:
    """One plan of the command: its label, request and outcome."""

    label: str
    request: PlanRequest
    result: PlannedPath

    def response(self) -> dict[str, Any]:
        """The API's ``PlanResult`` JSON of the outcome."""
        body: dict[str, Any] = PlanResult.from_plan(
            self.result, self.request.kinematics
        ).model_dump(mode="json")
        return body


def _label(result: PlannedPath) -> str:
    points = len(result.control_points)
    if result.method == "cubic_segments":
        size = f"{points - 2} way points"
    elif result.segments is not None:
        size = f"{points} control points, {len(result.segments)} pieces"
    else:
        size = f"{points} control points"
    return f"{result.method} + {result.algorithm} ({size})"


def collision_spans(
    violations: Sequence[tuple[float, float, int]],
) -> list[tuple[float, float, list[int]]]:
    """The violations (t ranges, one per cell) joined into contiguous spans of t."""
    spans: list[tuple[float, float, list[int]]] = []
    for t_start, t_end, cell in sorted(violations):
        if spans and t_start <= spans[-1][1] + 1e-9:
            first, last, cells = spans[-1]
            spans[-1] = (first, max(last, t_end), [*cells, cell])
        else:
            spans.append((t_start, t_end, [cell]))
    return spans


def _integral_terms(cost: dict[str, float]) -> str:
    """The integral smoothness terms of J where they count (the composite curve's)."""
    bending, variation = cost["weighted_bending"], cost["weighted_curvature_variation"]
    if not (bending or variation):
        return ""
    return f" + bending {bending:.6g} + curvature variation {variation:.6g}"


def _smoothness_line(result: PlannedPath) -> str:
    """The returned path's smoothness figures (:mod:`planner_core.geometry.smoothness`)."""
    smooth = result.smoothness
    return (
        f"  smoothness: bending energy {smooth.bending_energy:.4g}, total variation of k "
        f"{smooth.curvature_variation:.4g}, sign changes {smooth.sign_changes}, "
        f"max |k| {smooth.max_curvature:.4g}, max |dk/ds| {smooth.max_curvature_derivative:.4g}"
    )


def report(planned: Planned) -> str:
    """The verdict and the cost breakdown of one plan, as printed."""
    result, cost = planned.result, planned.result.cost
    verdict = "feasible" if result.feasible else "INFEASIBLE"
    lines = [
        f"{planned.label}: {verdict} ({result.status}) seed {result.seed}, "
        f"{result.elapsed_s * 1e3:.0f} ms",
        f"  {result.message}",
        f"  J {cost['total']:.6g} = length {cost['weighted_length']:.6g}"
        f" + curvature {cost['weighted_curvature']:.6g}"
        f" + curvature derivative {cost['weighted_curvature_derivative']:.6g}"
        f"{_integral_terms(cost)} + penalty {cost['penalty']:.6g}",
        f"  length {cost['length']:.6g}, max |k| {cost['max_curvature']:.6g}, "
        f"max |dk/dt| {cost['max_curvature_derivative']:.6g}, "
        f"min clearance {result.min_clearance:.3g}",
        _smoothness_line(result),
    ]
    spans = collision_spans(result.violations)
    for t_start, t_end, cells in spans[:MAX_SPANS]:
        blocked = sorted({c for c in cells if c >= 0})
        where = [f"blocked cell{'s' * (len(blocked) > 1)} {', '.join(map(str, blocked[:4]))}"]
        where[0] += " ..." * (len(blocked) > 4)
        where = where * bool(blocked) + ["the map edge"] * (min(cells) < 0)
        lines.append(f"  collides for t in [{t_start:.4f}, {t_end:.4f}]: {' and '.join(where)}")
    if len(spans) > MAX_SPANS:
        lines.append(f"  ... and {len(spans) - MAX_SPANS} more collisions")
    if result.joint_curvature_jumps is not None:
        jumps = np.round(result.joint_curvature_jumps, 4).tolist()
        lines.append(f"  curvature jumps at the joints: {jumps}")
    return "\n".join(lines)


def _write_json(path: str, body: dict[str, Any]) -> None:
    Path(path).write_text(json.dumps(body, indent=1, allow_nan=False) + "\n")


def plan_command(args: argparse.Namespace) -> int:
    """Plan the request (and the comparison), print, write ``--out`` and ``--plot``."""
    if args.plot and importlib.util.find_spec("matplotlib") is None:
        raise InputError("Cannot plot", "--plot needs matplotlib: pip install 'pathplan[plot]'")
    request = request_json(args)
    requests = [request]
    if args.compare is not None:
        other = json.loads(json.dumps(request))
        set_path(other, ["curve", "method"], args.compare)
        requests.append(other)
    checked = [validate(r) for r in requests]
    planned: list[Planned] = []
    for model, prepared in checked:
        try:
            result = plan(prepared.grid, prepared.start, prepared.goal, prepared.settings)
        except (NoPathError, PlanningError) as exc:
            print(f"no path: {exc}")
            return INFEASIBLE
        planned.append(Planned(_label(result), model, result))
        print(report(planned[-1]))
    if args.out:
        _write_json(args.out, planned[0].response())
        print(f"result: {args.out}")
    if args.nav_path:
        _write_json(args.nav_path, planned[0].response()["nav_msgs_path"])
        print(f"nav_msgs/Path: {args.nav_path}")
    if args.compare_out and len(planned) > 1:
        _write_json(args.compare_out, planned[1].response())
        print(f"comparison result: {args.compare_out}")
    if args.plot:
        from planner_core.plots import plot_plans

        grid = checked[0][1].grid
        start, goal = checked[0][1].start, checked[0][1].goal
        title = f"{grid.name or Path(args.map or 'map').name}: {start} -> {goal}"
        plot_plans(grid, [p.result for p in planned], [p.label for p in planned], args.plot, title)
        print(f"plot: {args.plot}")
    return FEASIBLE if all(p.result.feasible for p in planned) else INFEASIBLE


# -- pathplan bench -----------------------------------------------------------------------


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
        futures = {pool.submit(run_cell, spec): spec for spec in longest_first(specs)}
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
            from planner_core.plots import plot_curves

            plot_curves(results, Path(args.plot))
            print(f"convergence curves: {args.plot}")
        except ImportError:
            print("matplotlib is not installed: no plot (pip install 'pathplan[plot]')")
    return 0


# -- the parser ---------------------------------------------------------------------------

PLAN_EPILOG = """\
examples:
  pathplan plan --case I --seed 1 --compare --plot case-I.png
  pathplan plan --map tb3_sandbox --case nav2 --seed 1 --out result.json
  pathplan plan --map planner_core/maps/data/tb3_sandbox.yaml --start=-2,-0.5 --goal 1.5,1 \\
      --set search.inflation_radius=0.22 --out result.json
  pathplan plan --request examples/req.json --set curve.control_points=9
  pathplan plan --map tb3_sandbox --start=-1.6,-0.55,1.57 --goal=1.6,0.55,0 \\
      --set search.inflation_radius=0.22 --nav-path path.json

negative coordinates need the = form: --start=-2,-0.5
exit status: 0 feasible, 1 infeasible, 2 bad input
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pathplan", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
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
    p = commands.add_parser(
        "plan",
        help="plan a path on any map",
        description="Plan one path; the request is the JSON of POST /v1/plans.",
        epilog=PLAN_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--request", metavar="REQ.json", help="a whole plan request (API JSON)")
    p.add_argument(
        "--map",
        help=f"a built-in map name ({', '.join(BUILTIN_MAPS)}), a map_server .yaml (with its "
        "image), or a .json file holding a request's map object (OccupancyGrid, Costmap, ...)",
    )
    p.add_argument(
        "--case",
        choices=sorted({case for builtin in BUILTIN_MAPS.values() for case in builtin.cases}),
        help="a built-in map's reference start/goal (I and II on paper_fig3, nav2 on the ROS "
        "maps), planned with the map's robot radius unless search.inflation_radius is set",
    )
    p.add_argument(
        "--start", type=_point, metavar="X,Y[,H]", help="start, map units (heading H, radians)"
    )
    p.add_argument(
        "--goal", type=_point, metavar="X,Y[,H]", help="goal, map units (heading H, radians)"
    )
    p.add_argument("--seed", type=int, help="optimizer.seed (default: drawn, and printed)")
    p.add_argument("--paper", action="store_true", help="search.paper_method=true")
    p.add_argument(
        "--set",
        type=_setting,
        action="append",
        default=[],
        metavar="GROUP.FIELD=VALUE",
        help="any request field by its API name, e.g. curve.control_points=9 "
        "search.inflation_radius=0.22 optimizer.options='{\"alpha\": 0.6}' (repeatable)",
    )
    p.add_argument(
        "--compare",
        nargs="?",
        const="cubic_segments",
        metavar="METHOD",
        help="also plan the same request with this curve.method (default cubic_segments)",
    )
    p.add_argument("--out", metavar="RESULT.json", help="write the API's PlanResult JSON")
    p.add_argument("--compare-out", metavar="RESULT.json", help="the comparison's PlanResult")
    p.add_argument(
        "--nav-path",
        metavar="PATH.json",
        help="write the path as a ROS nav_msgs/Path (frame and spacing: --set ros.frame_id=, "
        "--set ros.path_resolution=)",
    )
    p.add_argument("--plot", metavar="PATH", help="write a PNG/SVG of the path and its curvature")
    p.set_defaults(handler=plan_command)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pathplan`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.handler(args))
    except InputError as exc:
        sys.stderr.write(f"pathplan: {exc.title}: {exc.detail}\n")
        for name, reason in exc.fields:
            sys.stderr.write(f"  {name}: {reason}\n")
        return BAD_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
