"""An independent local smoothing of a returned curve: the issue's comparator.

L-BFGS-B over the inner control points of the result's own spline (the composite curve's
clamped quintic B-spline on its knots; a single Bezier curve is the clamped spline of degree
``n`` without inner knots), the first three and last three control points held (so position,
heading and curvature at both ends stay), minimising

    ``E / E_0 + 0.01 L / L_0 + 10 / L_0 integral max(0, 1 - (d - r) / c)^2 ds``

with ``E = integral kappa^2 ds`` (bending energy), ``L`` the length, ``d`` the distance to the
raw map's blocked cells (scipy's Euclidean distance transform, bilinear), ``r`` the robot radius
and ``c`` one cell: a small length term and a clearance barrier at the robot radius. Gauss-
Legendre quadrature (6 nodes per knot span), gradients by hand. It shares no code with the
planner's refinement (``planner_core/planning/refine.py``): what it finds left to take out of
a returned curve is measured, not assumed.

L-BFGS sometimes ends at a curve with a cusp (the barrier and the energy pull an inner control
point past its neighbours) or one that grazes an obstacle between its quadrature nodes, so a
smoothed curve is only a comparison when it passes ``tools/check_path.py`` at the robot radius
and has no cusp (:func:`verdict`). :func:`smooth_checked` tries the barrier 10, then 100 and
1000 (the barrier is soft, so a curve can end inside the radius); curves no barrier makes
acceptable are counted apart, never compared against.
"""

from __future__ import annotations

import functools
import importlib.util
import math
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np
from scipy import ndimage
from scipy.interpolate import BPoly, BSpline, PPoly
from scipy.optimize import minimize

CHECKER = Path(__file__).resolve().parents[1] / "tools" / "check_path.py"
CUSP_SPEED = 0.05  # a sample slower than this fraction of the median speed: a (near) cusp

NODES, WEIGHTS = np.polynomial.legendre.leggauss(6)


@dataclass
class Smoothed:
    control_points: np.ndarray
    knots: np.ndarray
    degree: int
    iterations: int

    def spline(self) -> BSpline:
        return BSpline(self.knots, self.control_points, self.degree)

    def pieces(self) -> np.ndarray:
        """The Bezier pieces of the spline, one per knot span ``(pieces, degree + 1, 2)``:
        scipy's Bernstein form of each span is its Bezier control polygon."""
        forms = [
            BPoly.from_power_basis(
                PPoly.from_spline(BSpline(self.knots, self.control_points[:, axis], self.degree))
            )
            for axis in (0, 1)
        ]
        spans = np.flatnonzero(np.diff(forms[0].x) > 0)
        return np.stack([form.c[:, spans].T for form in forms], axis=-1)


class RawDistance:
    """Distance (map units) from a point to the nearest blocked cell centre minus half a cell,
    bilinear between cell centres, with its gradient."""

    def __init__(self, blocked: np.ndarray, cell: float, origin: tuple[float, float]) -> None:
        padded = np.pad(blocked, 2, constant_values=True)
        self.values = (ndimage.distance_transform_edt(~padded) - 0.5) * cell
        self.cell, self.origin = cell, origin

    def __call__(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u = (points[:, 0] - self.origin[0]) / self.cell - 0.5 + 2
        v = (points[:, 1] - self.origin[1]) / self.cell - 0.5 + 2
        h, w = self.values.shape
        u, v = np.clip(u, 0, w - 1.0001), np.clip(v, 0, h - 1.0001)
        i, j = np.floor(v).astype(int), np.floor(u).astype(int)
        fu, fv = u - j, v - i
        a, b = self.values[i, j], self.values[i, j + 1]
        c, d = self.values[i + 1, j], self.values[i + 1, j + 1]
        low, high = a + fu * (b - a), c + fu * (d - c)
        value = low + fv * (high - low)
        grad = np.stack([((1 - fv) * (b - a) + fv * (d - c)), high - low], -1) / self.cell
        return value, grad


def smooth(
    control_points: np.ndarray,
    knots: np.ndarray,
    degree: int,
    distance: RawDistance,
    radius: float,
    cell: float,
    iterations: int = 500,
    barrier: float = 10.0,
) -> Smoothed:
    """The comparator's local smoothing (module docstring; ``barrier`` is its 10)."""
    points = np.asarray(control_points, dtype=float)
    spans = np.unique(knots)
    left, right = spans[:-1], spans[1:]
    t = (0.5 * (left + right))[:, None] + (0.5 * (right - left))[:, None] * NODES
    quad = ((0.5 * (right - left))[:, None] * WEIGHTS).reshape(-1)
    t = t.reshape(-1)
    basis = [
        BSpline.design_matrix(t, knots, degree).toarray() if k == 0 else None for k in range(3)
    ]
    eye = np.eye(len(points))
    basis[1] = BSpline(knots, eye, degree).derivative(1)(t)
    basis[2] = BSpline(knots, eye, degree).derivative(2)(t)
    free = np.arange(3, len(points) - 3)

    def parts(q: np.ndarray):
        p, a, b = (m @ q for m in basis)
        speed = np.hypot(a[:, 0], a[:, 1])
        cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        return p, a, b, speed, cross

    _, _, _, v0, x0 = parts(points)
    energy0 = max(float(quad @ (x0**2 / v0**5)), 1e-12)
    length0 = float(quad @ v0)

    def objective(flat: np.ndarray):
        q = points.copy()
        q[free] = flat.reshape(-1, 2)
        p, a, b, v, x = parts(q)
        energy = quad @ (x**2 / v**5)
        dist, grad = distance(p)
        gap = np.maximum(1.0 - (dist - radius) / cell, 0.0)
        value = (
            energy / energy0
            + 0.01 * (quad @ v) / length0
            + barrier / length0 * (quad @ (gap**2 * v))
        )
        # gradients w.r.t. a, b, p (per sample)
        dv = quad * (-5 * x**2 / v**6 / energy0 + 0.01 / length0 + barrier / length0 * gap**2)
        dx = quad * 2 * x / v**5 / energy0
        ga = dv[:, None] * a / v[:, None] + dx[:, None] * np.stack([b[:, 1], -b[:, 0]], -1)
        gb = dx[:, None] * np.stack([-a[:, 1], a[:, 0]], -1)
        gp = (quad * barrier / length0 * v * 2 * gap * (-1.0 / cell))[:, None] * grad
        g = basis[0].T @ gp + basis[1].T @ ga + basis[2].T @ gb
        return float(value), g[free].reshape(-1)

    if free.size == 0:
        return Smoothed(points, np.asarray(knots), degree, 0)
    found = minimize(
        objective,
        points[free].reshape(-1),
        jac=True,
        method="L-BFGS-B",
        options={"maxiter": iterations},
    )
    result = points.copy()
    result[free] = found.x.reshape(-1, 2)
    return Smoothed(result, np.asarray(knots), degree, int(found.nit))


def profile(smoothed: Smoothed, samples: int) -> dict[str, np.ndarray]:
    """Position, arc length, curvature, d kappa / ds and speed of a smoothed curve."""
    spline = smoothed.spline()
    t = np.linspace(0.0, 1.0, samples)
    p, a, b, c = (spline(t, nu=k) for k in range(4))
    v = np.hypot(a[:, 0], a[:, 1])
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):  # a cusp's zero speed: has_cusp
        kappa = cross / v**3
        dk_dt = (a[:, 0] * c[:, 1] - a[:, 1] * c[:, 0]) * v**2 - 3 * (a * b).sum(1) * cross
        dk_dt /= v**5
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    return {
        "x": p[:, 0],
        "y": p[:, 1],
        "s": s,
        "curvature": kappa,
        "dkds": np.divide(dk_dt, v, out=np.full_like(v, np.nan), where=v > 0),
        "speed": v,
        "tangent": a,
    }


def has_cusp(prof: dict[str, np.ndarray]) -> bool:
    """A point where the curve (nearly) stops: its tangent reverses between two neighbouring
    samples, or its speed drops below ``CUSP_SPEED`` of the median. L-BFGS ends at such
    near-cusps (speed 1.5 % of the median on a tb3_sandbox pair) where the curvature kinks,
    ``|d kappa / ds|`` a thousand times the planner's; the check's zero-speed test misses
    them."""
    a = prof["tangent"]
    reverses = bool(((a[1:] * a[:-1]).sum(axis=1) < 0).any())
    return reverses or bool(prof["speed"].min() < CUSP_SPEED * np.median(prof["speed"]))


@functools.cache
def _checker() -> ModuleType:
    spec = importlib.util.spec_from_file_location("check_path", CHECKER)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def check_result(yaml: Path, result: dict, radius: float) -> dict:
    """``tools/check_path.py``'s verdict on a plan-result JSON object (in process: the tool
    shares no code with the planner, so running it here keeps it independent)."""
    return _checker().check(yaml, result, radius, None, None)


def verdict(smoothed: Smoothed, yaml: Path, radius: float, samples: int) -> tuple[str, dict]:
    """``"ok"``, ``"cusp"`` or ``"check failed"`` for a smoothed curve, and its profile."""
    prof = profile(smoothed, samples)
    if has_cusp(prof):
        return "cusp", prof
    body = {
        "feasible": True,
        "method": "smoothed",
        "segments": smoothed.pieces().tolist(),
        "path": {"x": prof["x"].tolist(), "y": prof["y"].tolist()},
    }
    return ("ok" if check_result(yaml, body, radius)["ok"] else "check failed"), prof


BARRIERS = (10.0, 100.0, 1000.0)


def smooth_checked(
    control_points: np.ndarray,
    knots: np.ndarray,
    degree: int,
    distance: RawDistance,
    radius: float,
    yaml: Path,
    samples: int,
) -> tuple[str, dict[str, np.ndarray], float]:
    """The first of the ``BARRIERS`` whose smoothing :func:`verdict` accepts: ``"ok"``, its
    profile and barrier; else the last rejection's reason."""
    status, prof = "check failed", {}
    for barrier in BARRIERS:
        found = smooth(
            control_points, knots, degree, distance, radius, distance.cell, barrier=barrier
        )
        status, prof = verdict(found, yaml, radius, samples)
        if status == "ok":
            return status, prof, barrier
    return status, prof, math.nan
