#!/usr/bin/env python3
"""An independent check of a planned path against a ROS map_server map.

    python tools/check_path.py MAP.yaml RESULT.json [--radius R] [--step S] [--json]

Written for pathplan but on purpose without any of its code: it imports numpy, scipy, PyYAML
and Pillow only, reads the map itself and rebuilds the curve from the result's control points,
so a bug in the planner's own feasibility code cannot hide here.

RESULT.json is a plan result as the API returns it (the ``result`` object of a job, or the
whole job). The curve is the result's Bezier pieces (``segments``, or ``control_points`` as
one curve), evaluated densely (``--step``, default a twentieth of a cell of arc length, by de
Casteljau's algorithm). The map is read as map_server reads it (trinary, scale or raw mode,
``negate``); a cell is blocked when its OccupancyGrid value is 50 or more or unknown, and the
outside of the map is blocked too. Checked:

* ``collision_free``: no dense sample in a blocked cell or off the map;
* ``clearance``: the exact distance from the samples to the nearest blocked cell's square (or
  the map's edge), looked for up to ``radius`` + 2 cells; it must be at least ``radius`` less
  ``--tolerance`` (default a twentieth of a cell, for the chords between the planner's samples);
* ``curvature_continuous``: at every joint of two pieces the position, the heading and the
  curvature agree (relative jumps below 1e-6), and no piece has a point of zero speed (a cusp);
  the jumps of d kappa / ds at the joints are reported too;
* ``path_on_curve``: every sample of the returned ``path`` lies within a hundredth of a cell of
  the rebuilt curve (the path the client drives is the curve that was checked).

Prints one JSON object; exit status 0 when all four hold, 1 when one fails, 2 on bad input.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from PIL import Image
from scipy.spatial import cKDTree

NEIGHBOURS = 32  # candidate squares per sample in the clearance search (then verified)


class BadInput(Exception):
    """A map or result this tool cannot read."""


# -- the map ------------------------------------------------------------------------------


def read_map(yaml_path: Path) -> tuple[np.ndarray, float, tuple[float, float]]:
    """Blocked cells (row 0 at the bottom), resolution and origin of a map_server map."""
    try:
        meta = yaml.safe_load(yaml_path.read_text())
        image = Image.open(yaml_path.parent / meta["image"])
        resolution = float(meta["resolution"])
        origin = (float(meta["origin"][0]), float(meta["origin"][1]))
        occupied, free = float(meta["occupied_thresh"]), float(meta["free_thresh"])
        negate = bool(meta["negate"])
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError) as exc:
        raise BadInput(f"cannot read the map {yaml_path}: {exc!r}") from exc
    mode = meta.get("mode", "trinary")
    has_alpha = "A" in image.getbands() or "transparency" in image.info
    if image.mode.startswith("I"):
        levels = np.asarray(image, dtype=float)[..., None] / 65535.0
    else:
        levels = np.asarray(image.convert("RGBA" if has_alpha else "RGB"), dtype=float) / 255.0
    colour = levels[..., :3].mean(axis=-1)
    alpha = levels[..., 3] if has_alpha else np.ones(colour.shape)
    shade = (3 * colour + alpha) / 4 if (mode == "trinary" and has_alpha) else colour
    occ = shade if negate else 1.0 - shade
    if mode == "raw":
        value = np.floor(colour * 255 + 0.5)
        value[value > 100] = -1
    elif mode == "scale":
        value = np.rint((occ - free) / (occupied - free) * 100)
        value[occ > occupied], value[occ < free], value[alpha < 1] = 100, 0, -1
    else:
        value = np.where(occ > occupied, 100, np.where(occ < free, 0, -1))
    blocked = (value >= 50) | (value < 0)
    return blocked[::-1].copy(), resolution, origin


# -- the curve ----------------------------------------------------------------------------


def bezier(points: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points of the Bezier curve with control points ``points`` at parameters ``t`` (de
    Casteljau)."""
    work = np.broadcast_to(points, (len(t), *points.shape)).copy()
    u = t[:, None, None]
    for size in range(len(points) - 1, 0, -1):
        work = (1 - u) * work[:, :size] + u * work[:, 1 : size + 1]
    return work[:, 0]


def derivative(points: np.ndarray) -> np.ndarray:
    """Control points of a Bezier curve's derivative."""
    return (len(points) - 1) * np.diff(points, axis=0)


def curvature_terms(points: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """Speed, heading, curvature and d curvature / ds of a Bezier curve at ``t``."""
    first = derivative(points)
    second = derivative(first) if len(first) > 1 else np.zeros((1, 2))
    third = derivative(second) if len(second) > 1 else np.zeros((1, 2))
    v, a, j = (bezier(p, t) for p in (first, second, third))
    speed = np.hypot(v[:, 0], v[:, 1])
    cross_va = v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0]
    cross_vj = v[:, 0] * j[:, 1] - v[:, 1] * j[:, 0]
    dot_va = (v * a).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = cross_va / speed**3
        dkappa_dt = cross_vj / speed**3 - 3 * cross_va * dot_va / speed**5
        dkappa_ds = dkappa_dt / speed
    return speed, np.arctan2(v[:, 1], v[:, 0]), kappa, dkappa_ds


def pieces_of(result: dict[str, Any]) -> list[np.ndarray]:
    segments = result.get("segments") or [result["control_points"]]
    pieces = [np.asarray(piece, dtype=float) for piece in segments]
    if any(p.ndim != 2 or p.shape[1] != 2 or len(p) < 2 for p in pieces):
        raise BadInput("control points must be lists of [x, y] pairs, two or more")
    return pieces


def dense_samples(pieces: list[np.ndarray], step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points along every piece at most ``step`` apart, and each piece's speeds there: evenly
    spaced in the parameter, as many as the largest speed (a bound from the derivative's
    control polygon) needs."""
    points, speeds = [], []
    for piece in pieces:
        top_speed = float(np.hypot(*derivative(piece).T).max())
        t = np.linspace(0.0, 1.0, max(16, math.ceil(top_speed / step)) + 1)
        points.append(bezier(piece, t))
        speeds.append(curvature_terms(piece, t)[0])
    return np.vstack(points), np.concatenate(speeds)


def polyline_distance(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance from each point to a dense polyline: to the legs at its three nearest vertices
    (three, so that a joint's point twice, a leg of length zero, hides no leg)."""
    _, nearest = cKDTree(polyline).query(points, k=min(3, len(polyline)))
    best = np.full(len(points), np.inf)
    for vertex in np.asarray(nearest).reshape(len(points), -1).T:
        for first in (np.maximum(vertex - 1, 0), np.minimum(vertex, len(polyline) - 2)):
            a, leg = polyline[first], polyline[first + 1] - polyline[first]
            length = np.maximum((leg * leg).sum(axis=1), 1e-300)
            along = np.clip(((points - a) * leg).sum(axis=1) / length, 0.0, 1.0)
            best = np.minimum(best, np.hypot(*(points - a - along[:, None] * leg).T))
    return best


def joints(pieces: list[np.ndarray]) -> dict[str, float]:
    """The largest jump of position, heading, curvature and d curvature / ds between pieces."""
    jumps = {"position": 0.0, "heading": 0.0, "curvature": 0.0, "curvature_derivative_ds": 0.0}
    for left, right in itertools.pairwise(pieces):
        end = [term[0] for term in curvature_terms(left, np.array([1.0]))]
        begin = [term[0] for term in curvature_terms(right, np.array([0.0]))]
        turn = abs((begin[1] - end[1] + math.pi) % (2 * math.pi) - math.pi)
        for name, jump in (
            ("position", float(np.hypot(*(left[-1] - right[0])))),
            ("heading", float(turn)),
            ("curvature", float(abs(begin[2] - end[2]))),
            ("curvature_derivative_ds", float(abs(begin[3] - end[3]))),
        ):
            jumps[name] = max(jumps[name], jump)
    return jumps


# -- clearance ------------------------------------------------------------------------------


def square_distance(points: np.ndarray, centres: np.ndarray, half: float) -> np.ndarray:
    """Distance from each point to each of its candidate squares (``centres`` (m, k, 2))."""
    gap = np.maximum(np.abs(points[:, None, :] - centres) - half, 0.0)
    return np.hypot(gap[..., 0], gap[..., 1])


def clearance(
    points: np.ndarray, blocked: np.ndarray, size: float, origin: tuple[float, float], reach: float
) -> float:
    """Smallest exact distance from the points to a blocked square or the map's edge, up to
    ``reach``: the nearest squares by centre are candidates, and a point whose candidates do
    not provably include its nearest square is searched again with all squares in reach."""
    height, width = blocked.shape
    x0, y0 = origin
    edge = np.minimum.reduce(
        [points[:, 0] - x0, x0 + width * size - points[:, 0], points[:, 1] - y0]
        + [y0 + height * size - points[:, 1]]
    )
    best = np.minimum(np.maximum(edge, 0.0), reach)
    padded = np.pad(blocked, 1, constant_values=False)
    inner = padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:]
    rows, cols = np.nonzero(blocked & ~inner)  # only squares on an obstacle's boundary
    if rows.size == 0:
        return float(best.min())
    centres = np.column_stack([x0 + (cols + 0.5) * size, y0 + (rows + 0.5) * size])
    tree = cKDTree(centres)
    half, spread = size / 2, size * math.sqrt(2) / 2
    k = min(NEIGHBOURS, len(centres))
    distance, index = tree.query(points, k=k, distance_upper_bound=reach + spread)
    distance, index = distance.reshape(len(points), k), index.reshape(len(points), k)
    found = index < len(centres)
    exact = np.where(
        found, square_distance(points, centres[np.where(found, index, 0)], half), reach
    )
    nearest = exact.min(axis=1)
    unsure = found[:, -1] & (distance[:, -1] <= nearest + spread)
    for where in np.flatnonzero(unsure):  # rare: more than k squares about as near
        ball = tree.query_ball_point(points[where], nearest[where] + spread)
        nearest[where] = square_distance(points[where : where + 1], centres[ball][None], half).min()
    return float(np.minimum(best, nearest).min())


# -- the check ------------------------------------------------------------------------------


def check(
    yaml_path: Path,
    result: dict[str, Any],
    radius: float,
    step: float | None,
    tolerance: float | None,
) -> dict[str, Any]:
    blocked, size, origin = read_map(yaml_path)
    pieces = pieces_of(result)
    points, speeds = dense_samples(pieces, step or size / 20)
    height, width = blocked.shape
    col = np.floor((points[:, 0] - origin[0]) / size).astype(int)
    row = np.floor((points[:, 1] - origin[1]) / size).astype(int)
    inside = (col >= 0) & (col < width) & (row >= 0) & (row < height)
    hits = ~inside
    hits[inside] = blocked[row[inside], col[inside]]
    clear = 0.0 if hits.any() else clearance(points, blocked, size, origin, radius + 2 * size)
    jumps = joints(pieces)
    kappa = np.concatenate([curvature_terms(p, np.linspace(0, 1, 257))[2] for p in pieces])
    scale = max(1.0, float(np.nanmax(np.abs(kappa)))) if np.isfinite(kappa).all() else math.inf
    length_scale = max(float(np.ptp(points, axis=0).max()), size)
    continuous = (
        bool(speeds.min() > 0)
        and math.isfinite(scale)
        and jumps["position"] <= 1e-9 * length_scale
        and jumps["heading"] <= 1e-6
        and jumps["curvature"] <= 1e-6 * scale
    )
    path = np.column_stack([result["path"]["x"], result["path"]["y"]]).astype(float)
    deviation = float(polyline_distance(path, points).max())
    allowed = size / 20 if tolerance is None else tolerance
    verdict = {
        "claims_feasible": result.get("feasible"),
        "method": result.get("method"),
        "pieces": len(pieces),
        "samples": len(points),
        "samples_in_blocked_or_outside": int(hits.sum()),
        "collision_free": not bool(hits.any()),
        "clearance": round(clear, 6),
        "radius": radius,
        "clearance_ok": bool(clear >= radius - allowed),
        "max_curvature": float(np.nanmax(np.abs(kappa))),
        "joint_jumps": jumps,
        "curvature_continuous": continuous,
        "path_deviation": deviation,
        "path_on_curve": bool(deviation <= size / 100),
        "length": float(np.hypot(*np.diff(points, axis=0).T).sum()),
    }
    keys = ("collision_free", "clearance_ok", "curvature_continuous", "path_on_curve")
    verdict["ok"] = all(verdict[k] for k in keys)
    return verdict


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("map_yaml", type=Path, help="the map_server YAML (its image beside it)")
    parser.add_argument("result_json", type=Path, help="a plan result (or a whole job) as JSON")
    parser.add_argument("--radius", type=float, default=0.0, help="robot radius, map units")
    parser.add_argument("--step", type=float, help="sample spacing (default cell / 20)")
    parser.add_argument("--tolerance", type=float, help="clearance slack (default cell / 20)")
    args = parser.parse_args(argv)
    try:
        document = json.loads(args.result_json.read_text())
        result = document.get("result") or document
        verdict = check(args.map_yaml, result, args.radius, args.step, args.tolerance)
    except (OSError, ValueError, KeyError, TypeError, BadInput) as exc:
        print(json.dumps({"error": f"{type(exc).__name__}: {exc}"}))
        return 2
    print(json.dumps(verdict))
    return 0 if verdict["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
