"""Curve encodings: how a particle's position becomes a path, one object per curve family.

Every encoding maps a particle (the free "inner" points, 2 coordinates each) to ``K`` control
points ``[start, inner..., goal]``, and the path is linear in those: ``basis(t, order) @ Q``
gives the position (order 0) or a derivative with respect to the global parameter
``t in [0, 1]``, and ``piece_matrix() @ Q`` gives the Bezier control points of each of its
pieces (for the exact verdict and the result). The cost (:mod:`planner_core.planning.cost`) only
sees a :class:`SampledCurve`, so all encodings share one cost, one swarm loop and one verdict.

* :class:`BezierCurve` is the paper's method: one Bezier curve of degree ``K - 1`` (Eqs. 1-5).
* :class:`CubicSegments` is the paper's comparison method [26]: cubic corner pieces through
  way points (G1 joints, see :mod:`planner_core.geometry.segments`).
* :class:`CompositeCurve` is a clamped quintic B-spline (:mod:`planner_core.geometry.bspline`): a
  chain of degree-5 Bezier pieces with C4 joints, so position, tangent, curvature and
  ``d kappa / ds`` are continuous by construction.

An encoding owns an :class:`~planner_core.geometry.ends.EndLayout`: with a start or goal heading
(and curvature) the particle holds a scalar along the heading instead of the second (and third)
control point's coordinates, so the conditions hold by construction for every particle. A
:class:`Curve` is a curve as plain data (method, control points, knots): what a plan returns
and what a replan continues from (:meth:`Encoding.tail`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import BSpline, PPoly

from planner_core.geometry.bezier import BezierBasis, bernstein, curvature, curvature_derivative
from planner_core.geometry.bspline import (
    basis_matrix,
    bezier_piece_matrix,
    clamped_knots,
    control_parameters,
)
from planner_core.geometry.ends import EndCondition, EndLayout
from planner_core.geometry.sampled import SampledCurve
from planner_core.geometry.segments import segment_control_points

__all__ = [
    "ENCODINGS",
    "FREE_ENDS",
    "BezierCurve",
    "CompositeCurve",
    "CubicSegments",
    "Curve",
    "CurveProfile",
    "Encoding",
    "SampledCurve",
    "bezier_basis",
    "joint_jumps",
]

FloatArray = NDArray[np.float64]

_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(8)
COMPOSITE_DEGREE = 5
FREE_ENDS = (EndCondition(), EndCondition())
NEAREST_SAMPLES = 2048
NEAREST_REFINE = 3


@dataclass(frozen=True)
class Curve:
    """A curve as data: its method, control points ``[start, ..., goal]`` and, for the
    composite curve, its clamped knot vector (``K + 6`` knots)."""

    method: str
    control_points: tuple[tuple[float, float], ...]
    knots: tuple[float, ...] | None = None

    @classmethod
    def of(cls, method: str, control_points: ArrayLike, knots: ArrayLike | None = None) -> Curve:
        points = np.asarray(control_points, dtype=np.float64)
        pairs = tuple((float(x), float(y)) for x, y in points)
        return cls(method, pairs, None if knots is None else tuple(np.asarray(knots).tolist()))

    @property
    def points(self) -> FloatArray:
        return np.asarray(self.control_points, dtype=np.float64).reshape(-1, 2)

    def encoding(self) -> Encoding:
        """The curve's encoding, to evaluate it; ValueError for a curve that is not one of
        its method's (an unknown method, too few or non-finite points, bad knots)."""
        family = ENCODINGS.get(self.method)
        if family is None:
            raise ValueError(f"method must be one of {sorted(ENCODINGS)}, got {self.method!r}")
        points = self.points
        if len(points) < family.fewest or not np.all(np.isfinite(points)):
            raise ValueError(
                f"needs at least {family.fewest} finite control points for {self.method}, "
                f"got {len(points)}"
            )
        return family.of_curve(self)


@dataclass(frozen=True)
class CurveProfile:
    """A curve sampled for the result: positions and the profiles along ``t``."""

    t: FloatArray
    points: FloatArray
    s: FloatArray
    heading: FloatArray
    curvature: FloatArray
    curvature_derivative: FloatArray
    curvature_derivative_ds: FloatArray


def bezier_basis(degree: int, t: ArrayLike, order: int) -> FloatArray:
    """``(len(t), degree + 1)``: the ``order``-th derivative rows of a Bezier curve (Eqs. 3-4)."""
    values = np.asarray(t, dtype=np.float64).reshape(-1)
    if order > degree:
        return np.zeros((values.size, degree + 1))
    difference = np.diff(np.eye(degree + 1), n=order, axis=0)
    return math.perm(degree, order) * bernstein(degree - order, values) @ difference


def _trapezoid(count: int, span: float = 1.0) -> FloatArray:
    step = span / (count - 1)
    weights = np.full(count, step)
    weights[[0, -1]] = 0.5 * step
    return weights


class Encoding:
    """A curve family over ``K`` control points; the inner ``K - 2`` are the particle.

    Subclasses give the basis in the global parameter, the Bezier pieces, their parameter
    breaks and the curvature factors of their ends (:mod:`planner_core.geometry.ends`). ``bounds``
    passed in is the box of every inner point, ``(2 (K - 2), 2)``; :attr:`bounds` is the
    optimiser's box for the particle, the same without end conditions, otherwise reduced
    by the layout (``floor``: the least ``a`` along a heading; ``reference``: a polygon the
    box is centred on, see :meth:`~planner_core.geometry.ends.EndLayout.bounds`).
    """

    method: str = ""
    fewest: int = 3
    """The fewest control points of a curve of this family."""
    knots: FloatArray | None = None
    """The knot vector (the composite curve's; None for the others)."""

    def __init__(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        inner: int,
        bounds: ArrayLike,
        ends: tuple[EndCondition, EndCondition] = FREE_ENDS,
        *,
        floor: float = 0.0,
        reference: FloatArray | None = None,
    ) -> None:
        self.start = np.asarray(start, dtype=np.float64)
        self.goal = np.asarray(goal, dtype=np.float64)
        self.inner = int(inner)
        self.ends = ends
        self.layout = EndLayout(self.count, ends[0], ends[1], self.curvature_factors())
        self.point_bounds = np.asarray(bounds, dtype=np.float64)
        self.bounds = self.point_bounds
        if self.layout.constrained:
            if reference is not None:
                reference = self.control_points(self.positions(reference))
            self.bounds = self.layout.bounds(self.point_bounds, floor, reference)
        self._sampled: dict[int, SampledCurve] = {}

    @classmethod
    def of_curve(cls, curve: Curve) -> Encoding:
        """The encoding that evaluates ``curve`` (its ends fixed, no search box)."""
        points = curve.points
        return cls(points[0], points[-1], len(points) - 2, _no_bounds(points))

    @property
    def dimension(self) -> int:
        """Free parameters of the particle."""
        return self.layout.dimension

    @property
    def count(self) -> int:
        """``K``, the control points including the fixed start and goal."""
        return self.inner + 2

    def curvature_factors(self) -> tuple[float | None, float | None]:
        """``f`` of ``kappa = f cross(Q1 - Q0, Q2 - Q1) / |Q1 - Q0|^3`` at the start and
        the goal (None: the curve is straight there; :mod:`planner_core.geometry.ends`)."""
        raise NotImplementedError

    def reach(self) -> tuple[float, float]:
        """Parameters ``(r0, r1)``: the end conditions hold the curve on ``t < r0`` (start)
        and ``t > r1`` (goal), where the control points they fix carry most weight."""
        raise NotImplementedError

    def control_points(self, positions: ArrayLike) -> FloatArray:
        """``(..., K, 2)`` control points of particles ``(..., dimension)``."""
        return self.layout.control_points(positions, self.start, self.goal)

    def positions(self, control_points: ArrayLike) -> FloatArray:
        """The particle of given control points (the inverse of :meth:`control_points`;
        control points that miss the end conditions are projected onto them)."""
        return self.layout.positions(control_points)

    def project(self, control_points: ArrayLike) -> FloatArray:
        """The particle of control points moved freely (a polish): :meth:`positions` with the
        end conditions' scalars kept in their bounds, so a point moved behind its end along
        the heading cannot turn the heading round (``a > 0``)."""
        particle = self.layout.positions(control_points)
        if not self.layout.constrained:
            return particle
        rows = self.layout.scalar_rows
        particle[..., rows] = np.clip(
            particle[..., rows], self.bounds[rows, 0], self.bounds[rows, 1]
        )
        return particle

    def basis(self, t: ArrayLike, order: int) -> FloatArray:
        """``(len(t), K)``: ``basis(t, k) @ Q`` is ``d^k P / dt^k`` at ``t``."""
        raise NotImplementedError

    def piece_matrix(self) -> FloatArray:
        """``(P, n + 1, K)``: ``piece_matrix() @ Q`` are the Bezier pieces' control points."""
        raise NotImplementedError

    @property
    def breaks(self) -> FloatArray:
        """``(P + 1,)`` global parameters where the pieces start and end."""
        raise NotImplementedError

    def sample_parameters(self, samples: int) -> tuple[FloatArray, FloatArray]:
        """``samples`` parameters for the cost and their quadrature weights (uniform in t)."""
        return np.linspace(0.0, 1.0, samples), _trapezoid(samples)

    def sampled(self, samples: int) -> SampledCurve:
        """The :class:`SampledCurve` at ``samples`` parameters (built once per count)."""
        curve = self._sampled.get(samples)
        if curve is None:
            t, weights = self.sample_parameters(samples)
            matrix = np.vstack([self.basis(t, order) for order in range(4)])
            curve = self._sampled[samples] = SampledCurve(t, np.ascontiguousarray(matrix), weights)
        return curve

    def pieces(self, control_points: ArrayLike) -> FloatArray:
        """``(P, n + 1, 2)`` Bezier pieces of one curve."""
        return np.asarray(self.piece_matrix() @ np.asarray(control_points, dtype=np.float64))

    def segments(self, control_points: ArrayLike) -> FloatArray | None:
        """The pieces a result reports (its ``segments``; None for a single Bezier curve)."""
        return self.pieces(control_points)

    def profile_samples(self, samples: int) -> int:
        """The ``samples`` argument of :meth:`profile` for about ``samples`` in all."""
        return samples

    def evaluate(self, control_points: FloatArray, t: ArrayLike, order: int) -> FloatArray:
        """``d^order P / dt^order`` of one curve at ``t``: ``(len(t), 2)``."""
        return np.asarray(self.basis(t, order) @ control_points)

    def derivatives(self, control_points: FloatArray, samples: int) -> tuple[FloatArray, ...]:
        """Parameters, position and three derivatives of one curve at ``samples`` parameters."""
        curve = self.sampled(samples)
        stacked = (curve.matrix @ control_points).reshape(4, curve.samples, 2)
        return (curve.t, *stacked)

    def profile(self, control_points: ArrayLike, samples: int) -> CurveProfile:
        """The curve at ``samples`` parameters with its arc length, heading and curvatures."""
        points = np.asarray(control_points, dtype=np.float64)
        t, position, first, second, third = self.derivatives(points, samples)
        speed = np.hypot(first[:, 0], first[:, 1])
        kappa_dt = curvature_derivative(first, second, third)
        with np.errstate(divide="ignore", invalid="ignore"):
            kappa_ds = kappa_dt / speed
        return CurveProfile(
            t=t,
            points=position,
            s=self.arc_length(points, t),
            heading=np.arctan2(first[:, 1], first[:, 0]),
            curvature=curvature(first, second),
            curvature_derivative=kappa_dt,
            curvature_derivative_ds=kappa_ds,
        )

    def arc_length(self, control_points: FloatArray, t: FloatArray) -> FloatArray:
        """``s(t)`` at sorted ``t`` starting at 0: 8-point Gauss-Legendre on every interval."""
        left, right = t[:-1], t[1:]
        half = 0.5 * (right - left)
        nodes = (0.5 * (left + right))[:, None] + half[:, None] * _GAUSS_NODES[None, :]
        velocity = self.evaluate(control_points, nodes.reshape(-1), 1)
        speed = np.hypot(velocity[:, 0], velocity[:, 1]).reshape(nodes.shape)
        pieces = (speed * _GAUSS_WEIGHTS).sum(axis=1) * half
        return np.concatenate([[0.0], np.cumsum(pieces)])

    def nearest(self, control_points: FloatArray, point: ArrayLike) -> float:
        """The parameter of the curve's point nearest ``point`` (``NEAREST_SAMPLES`` uniform
        samples, then ``NEAREST_REFINE`` rounds of 33 samples around the best)."""
        target = np.asarray(point, dtype=np.float64)
        t = np.linspace(0.0, 1.0, NEAREST_SAMPLES)
        step = t[1]
        best = 0.0
        for _ in range(NEAREST_REFINE + 1):
            offsets = self.evaluate(control_points, t, 0) - target
            best = float(t[int(np.argmin(np.einsum("ij,ij->i", offsets, offsets)))])
            t = np.clip(np.linspace(best - step, best + step, 33), 0.0, 1.0)
            step /= 16.0
        return best

    def tail(self, control_points: FloatArray, t: float) -> Curve:
        """The part of the curve from ``t`` to its end, as a curve of the same family."""
        raise NotImplementedError


class BezierCurve(Encoding):
    """One Bezier curve of degree ``K - 1`` through fixed start and goal (paper Eqs. 1-5)."""

    method = "bezier"

    @property
    def degree(self) -> int:
        return self.count - 1

    def curvature_factors(self) -> tuple[float | None, float | None]:
        factor = (self.degree - 1) / self.degree
        return factor, factor

    def reach(self) -> tuple[float, float]:
        start, goal = self.layout.fixed_start, self.layout.fixed_goal
        return min(0.5, (start + 1) / self.degree), max(0.5, 1 - (goal + 1) / self.degree)

    def basis(self, t: ArrayLike, order: int) -> FloatArray:
        return bezier_basis(self.degree, t, order)

    def tail(self, control_points: FloatArray, t: float) -> Curve:
        """De Casteljau's subdivision: the right part's control points (exact)."""
        level = np.asarray(control_points, dtype=np.float64)
        right = [level[-1]]
        while len(level) > 1:
            level = (1.0 - t) * level[:-1] + t * level[1:]
            right.append(level[-1])
        return Curve.of(self.method, right[::-1])

    def sampled(self, samples: int) -> SampledCurve:
        curve = self._sampled.get(samples)
        if curve is None:
            basis = BezierBasis.get(self.degree, samples)
            curve = self._sampled[samples] = SampledCurve(
                basis.t, basis.matrix, _trapezoid(samples)
            )
        return curve

    def piece_matrix(self) -> FloatArray:
        return np.eye(self.count)[None]

    def segments(self, control_points: ArrayLike) -> FloatArray | None:
        return None

    @property
    def breaks(self) -> FloatArray:
        return np.array([0.0, 1.0])


class CubicSegments(Encoding):
    """Cubic corner pieces through way points (the paper's [26]); each an equal share of t.

    The control points are the polyline's vertices ``[start, W_1 .. W_m, goal]``; the
    ``m + 2`` cubic pieces of :func:`~planner_core.geometry.segments.segment_control_points` are a
    linear map of them. Piece ``j`` covers ``t in [j / P, (j + 1) / P]``, so derivatives in
    ``t`` are ``P^k`` times those in the piece's own parameter. The cost samples every piece
    at ``samples`` points of its own, as the paper scores each segment.
    """

    method = "cubic_segments"
    fewest = 2

    @cached_property
    def _pieces(self) -> FloatArray:
        unit = np.eye(self.count)[:, :, None] * np.ones(2)
        pieces = segment_control_points(unit[:, :1], unit[:, -1:], unit[:, 1:-1])
        return np.ascontiguousarray(np.moveaxis(pieces[..., 0], 0, -1))

    def piece_matrix(self) -> FloatArray:
        return self._pieces

    @property
    def piece_count(self) -> int:
        return self.count

    def curvature_factors(self) -> tuple[float | None, float | None]:
        return None, None  # the end legs are straight

    def reach(self) -> tuple[float, float]:
        return 2.0 / self.piece_count, 1.0 - 2.0 / self.piece_count

    def tail(self, control_points: FloatArray, t: float) -> Curve:
        """Way points after ``t``: the point at ``t``, the corner in progress while its
        first half remains, the later way points, the goal (not exact: the pieces are
        rebuilt from the midpoints of the new legs)."""
        points = np.asarray(control_points, dtype=np.float64)
        piece = min(int(t * self.piece_count), self.piece_count - 1)
        local = t * self.piece_count - piece
        here = self.evaluate(points, [t], 0)
        first = piece if 1 <= piece <= self.inner and local <= 0.5 else piece + 1
        return Curve.of(self.method, np.concatenate([here, points[min(first, self.count - 1) :]]))

    @property
    def breaks(self) -> FloatArray:
        return np.linspace(0.0, 1.0, self.piece_count + 1)

    def basis(self, t: ArrayLike, order: int) -> FloatArray:
        count = self.piece_count
        values = np.asarray(t, dtype=np.float64).reshape(-1)
        piece = np.minimum(np.floor(values * count), count - 1).astype(np.int64)
        local = values * count - piece
        cubic = bezier_basis(3, local, order)
        return np.asarray(np.einsum("mi,mik->mk", cubic, self._pieces[piece])) * count**order

    def profile_samples(self, samples: int) -> int:
        """Samples per piece (every piece is sampled on its own)."""
        return max(2, math.ceil(samples / self.piece_count))

    def sample_parameters(self, samples: int) -> tuple[FloatArray, FloatArray]:
        count = self.piece_count
        local = np.linspace(0.0, 1.0, samples)
        t = (np.arange(count)[:, None] + local[None, :]) / count
        weights = np.tile(_trapezoid(samples, 1.0 / count), count)
        return t.reshape(-1), weights

    def sampled(self, samples: int) -> SampledCurve:
        curve = self._sampled.get(samples)
        if curve is None:
            count = self.piece_count
            t, weights = self.sample_parameters(samples)
            basis = BezierBasis.get(3, samples).matrix.reshape(4, samples, 4)
            scale = (count ** np.arange(4.0))[:, None, None, None]
            rows = scale * np.einsum("omi,pik->opmk", basis, self._pieces)
            matrix = rows.reshape(4 * count * samples, self.count)
            curve = self._sampled[samples] = SampledCurve(t, matrix, weights)
        return curve


class CompositeCurve(Encoding):
    """A clamped quintic B-spline (C4): a chain of degree-5 Bezier pieces, one per knot span.

    ``knots`` are fixed for the encoding (from its seed control polygon, de Boor's averaging),
    so the particle moves only the inner control points.
    """

    method = "composite"
    fewest = COMPOSITE_DEGREE + 1
    knots: FloatArray

    def __init__(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        inner: int,
        bounds: ArrayLike,
        knots: ArrayLike,
        ends: tuple[EndCondition, EndCondition] = FREE_ENDS,
        *,
        floor: float = 0.0,
        reference: FloatArray | None = None,
    ) -> None:
        self.knots = np.asarray(knots, dtype=np.float64)
        self._last_polynomials: tuple[bytes, PPoly] | None = None
        if not _clamped(self.knots, int(inner) + 2):
            p, count = COMPOSITE_DEGREE, int(inner) + 2
            raise ValueError(
                f"a composite curve of {count} control points needs its clamped knot vector "
                f"of {count + p + 1} knots ({p + 1} zeros, increasing inner knots, {p + 1} ones)"
            )
        super().__init__(start, goal, inner, bounds, ends, floor=floor, reference=reference)

    @classmethod
    def of_curve(cls, curve: Curve) -> Encoding:
        points = curve.points
        knots = [] if curve.knots is None else curve.knots
        return cls(points[0], points[-1], len(points) - 2, _no_bounds(points), knots)

    @classmethod
    def through(cls, polygon: FloatArray, bounds: FloatArray) -> CompositeCurve:
        """The encoding whose knots follow a control polygon ``(K, 2)`` (ends fixed)."""
        knots = clamped_knots(control_parameters(polygon), COMPOSITE_DEGREE)
        return cls(polygon[0], polygon[-1], len(polygon) - 2, bounds, knots)

    def curvature_factors(self) -> tuple[float | None, float | None]:
        p, u, last = COMPOSITE_DEGREE, self.knots, self.count - 1
        ratio = (p - 1) / p
        return ratio * u[p + 1] / u[p + 2], ratio * (1 - u[last]) / (1 - u[last - 1])

    def reach(self) -> tuple[float, float]:
        p, u, last = COMPOSITE_DEGREE, self.knots, self.count - 1
        start, goal = self.layout.fixed_start, self.layout.fixed_goal
        return float(u[start + p + 1]), float(u[last - goal])

    def basis(self, t: ArrayLike, order: int) -> FloatArray:
        return basis_matrix(self.knots, COMPOSITE_DEGREE, t, order)

    def tail(self, control_points: FloatArray, t: float) -> Curve:
        """Boehm's knot insertion of ``t`` up to multiplicity ``p``: the spline on
        ``[t, 1]`` as a clamped spline of its own, knots rescaled to [0, 1] (exact)."""
        p = COMPOSITE_DEGREE
        knots = self.knots.copy()
        points = np.asarray(control_points, dtype=np.float64)
        close = np.abs(knots - t) <= 1e-12
        if close.any():
            t = float(knots[close][0])
        if t >= 1.0:
            raise ValueError("the curve has no part after t = 1")
        for _ in range(p - int(close.sum()) if t > 0.0 else 0):
            span = int(np.searchsorted(knots, t, side="right")) - 1
            index = np.arange(span - p + 1, span + 1)
            alpha = ((t - knots[index]) / (knots[index + p] - knots[index]))[:, None]
            blended = (1.0 - alpha) * points[index - 1] + alpha * points[index]
            points = np.concatenate([points[: span - p + 1], blended, points[span:]])
            knots = np.insert(knots, span + 1, t)
        first = int(np.searchsorted(knots, t, side="left"))
        kept = points[max(first - 1, 0) :]
        rest = knots[knots > t]
        tail_knots = np.concatenate([np.full(p + 1, t), rest])
        return Curve.of(self.method, kept, (tail_knots - t) / (1.0 - t))

    def evaluate(self, control_points: FloatArray, t: ArrayLike, order: int) -> FloatArray:
        polynomial = self._polynomials(control_points)
        return np.asarray(polynomial(np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0), nu=order))

    def derivatives(self, control_points: FloatArray, samples: int) -> tuple[FloatArray, ...]:
        t = np.linspace(0.0, 1.0, samples)
        polynomial = self._polynomials(control_points)
        return (t, *(np.asarray(polynomial(t, nu=order)) for order in range(4)))

    def _polynomials(self, control_points: FloatArray) -> PPoly:
        """The curve as one polynomial per knot span (scipy's ``PPoly``, its coefficients from
        the spline's derivatives at the knots): evaluating it costs a quarter of de Boor's
        algorithm at the same points, to rounding (1e-13 relative in the third derivative).
        The last curve's is kept (a verdict evaluates one curve several times)."""
        points = np.asarray(control_points, dtype=np.float64)
        key = points.tobytes()
        if self._last_polynomials is not None and self._last_polynomials[0] == key:
            return self._last_polynomials[1]
        x, y = (
            PPoly.from_spline(BSpline(self.knots, points[:, axis], COMPOSITE_DEGREE))
            for axis in (0, 1)
        )
        polynomials = PPoly.construct_fast(np.stack([x.c, y.c], axis=-1), x.x)
        self._last_polynomials = (key, polynomials)
        return polynomials

    @cached_property
    def _pieces(self) -> FloatArray:
        return bezier_piece_matrix(self.knots, COMPOSITE_DEGREE)

    def piece_matrix(self) -> FloatArray:
        return self._pieces

    @property
    def breaks(self) -> FloatArray:
        return np.unique(self.knots)


ENCODINGS: dict[str, type[Encoding]] = {
    family.method: family for family in (BezierCurve, CubicSegments, CompositeCurve)
}


def _no_bounds(points: FloatArray) -> FloatArray:
    """A zero box for an encoding that only evaluates a given curve."""
    return np.zeros((2 * (len(points) - 2), 2))


def _clamped(knots: FloatArray, count: int) -> bool:
    """Whether ``knots`` clamp a degree-5 spline of ``count`` control points: ``p + 1`` zeros,
    strictly increasing inner knots, ``p + 1`` ones, all finite."""
    p = COMPOSITE_DEGREE
    return (
        knots.size == count + p + 1
        and bool(np.all(np.isfinite(knots)))
        and bool(np.all(np.diff(knots) >= 0))
        and bool(np.all(knots[: p + 1] == 0.0))
        and bool(np.all(knots[-(p + 1) :] == 1.0))
        and bool(np.all(np.diff(knots[p:-p]) > 0))
    )


def joint_jumps(pieces: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """``|kappa|`` and ``|d kappa / ds|`` jumps at the ``P - 1`` joints of Bezier pieces."""
    points = np.asarray(pieces, dtype=np.float64)
    degree = points.shape[-2] - 1
    ends = np.array([0.0, 1.0])
    first, second, third = (bezier_basis(degree, ends, order) @ points for order in (1, 2, 3))
    kappa = curvature(first, second)
    speed = np.hypot(first[..., 0], first[..., 1])
    kappa_ds = curvature_derivative(first, second, third) / speed
    return np.abs(kappa[:-1, 1] - kappa[1:, 0]), np.abs(kappa_ds[:-1, 1] - kappa_ds[1:, 0])
