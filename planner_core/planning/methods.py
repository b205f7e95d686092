"""The curve methods of a plan: which encoding each attempt uses, and how its swarm is seeded.

One object per method (``METHODS``), chosen by name; :func:`planner_core.planning.planner.plan` runs
the same attempt loop for all of them.

* ``bezier`` (the paper's method): one Bezier curve of ``control_points`` points, more at
  each restart (``degree_step``); half of the swarm is seeded along the grid route.
* ``cubic_segments`` (the paper's comparison [26]): ``waypoints`` way points, one more at
  each restart, seeded along the grid route.
* ``composite``: a clamped quintic B-spline whose control polygon follows the taut grid route.
  Every corner of the route gets five control points, ``V - 2h d_in, V - h d_in, V,
  V + h d_out, V + 2h d_out``, where ``h`` is as large as the corner's room allows: a uniform
  quintic B-spline cuts such a corner by ``28/60 h sin(theta / 2)`` (theta the turn), which is
  kept below the corner's clearance. Long legs get evenly spaced collinear points (so the
  curve is straight there). The seed is checked exactly and the corners it collides at are
  tightened (``h`` halved) until it is feasible; restarts tighten the corners where the
  optimised curve collided. The swarm moves each control point within its own box.

With a start or goal heading every method's encoding holds it by construction
(:mod:`planner_core.geometry.ends`); the seeds are projected onto it (the composite curve's first
leg is turned onto the heading, keeping its length). :meth:`CurveMethod.resume` builds the
encoding that continues a previous curve's remaining part (``docs/design.md``, "Poses and
replanning").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from planner_core.geometry.bezier import bernstein, evaluate
from planner_core.geometry.bspline import basis_matrix, clamped_knots, control_parameters
from planner_core.geometry.curves import (
    COMPOSITE_DEGREE,
    FREE_ENDS,
    BezierCurve,
    CompositeCurve,
    CubicSegments,
    Curve,
    Encoding,
)
from planner_core.geometry.ends import EndCondition
from planner_core.maps.collision import CurveCheck, check_pieces, point_clearances
from planner_core.maps.grid import GridMap
from planner_core.maps.route import Route, spread_along

__all__ = [
    "COMPOSITE_SAMPLES_CAP",
    "METHODS",
    "Attempt",
    "AttemptContext",
    "CurveMethod",
    "noisy_copies",
]

FloatArray = NDArray[np.float64]

CORNER_CUT = 28.0 / 60.0
CORNER_SAFETY = 0.8
SEED_REPAIRS = 8
LEG_SPACING_CELLS = 24
MIN_SPACING_CELLS = 0.5
MAX_SPACING_CELLS = 8.0
GRADING = 0.5
SHARP_TURN = math.radians(25.0)
BOX_CELLS = 4.0
COMPOSITE_SAMPLES_CAP = 2048
SAMPLE_SPACING_CELLS = 2.5
FLOOR_CELLS = 0.25
BLEND_CELLS = 10.0
MERGE_RATIO = 0.1
FIT_SAMPLES = 16
POLISH_ROUNDS = 3


@dataclass
class AttemptContext:
    """What every attempt of a plan shares: the planning grid, the route and the settings.

    ``ends`` are the start and goal conditions; ``route`` is None for the continuation of a
    previous curve (which needs none).
    """

    grid: GridMap
    start: FloatArray
    goal: FloatArray
    route: Route | None
    control_points: int
    waypoints: int
    degree_step: int
    max_control_points: int
    max_pieces: int
    bounds_margin: float | None
    warm_start: FloatArray | None
    tolerance: float
    ends: tuple[EndCondition, EndCondition] = FREE_ENDS
    tail_length: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def length(self) -> float:
        """The route's length, or the continued tail's (``tail_length``) without a route."""
        if self.route is None:
            return self.tail_length
        return float(np.linalg.norm(np.diff(self.route.polyline, axis=0), axis=1).sum())

    @property
    def floor(self) -> float:
        """The least distance along a heading to the second control point: a quarter cell."""
        return FLOOR_CELLS * self.grid.cell_size

    @property
    def path(self) -> Route:
        """The route (fresh plans have one)."""
        assert self.route is not None
        return self.route


class CurveMethod(Protocol):
    """What the attempt loop asks of a method."""

    name: str
    default_algorithm: str
    follows_route: bool
    """Whether the curve's size is taken from the grid route (not known before the search)."""

    def encoding(
        self, context: AttemptContext, attempt: int, previous: Attempt | None
    ) -> Encoding: ...

    def seeds(
        self,
        encoding: Encoding,
        context: AttemptContext,
        rng: np.random.Generator,
        swarm_size: int,
        grid_fraction: float,
        grid_noise: float,
    ) -> FloatArray | None: ...

    def search_samples(self, encoding: Encoding, context: AttemptContext) -> int: ...

    def polish(
        self, encoding: Encoding, positions: FloatArray, cost: Callable[[FloatArray], FloatArray]
    ) -> FloatArray: ...

    def curve(self, curve: Curve) -> Encoding:
        """The encoding of a curve of this method given as data (to evaluate it)."""
        ...

    def resume(self, context: AttemptContext, tail: Curve) -> tuple[Encoding, FloatArray]:
        """The encoding that continues ``tail`` (a previous curve's remaining part) from
        ``context.start`` under ``context.ends``, and the particle of ``tail`` itself."""
        ...


@dataclass(frozen=True)
class Attempt:
    """The outcome of one attempt, as the next attempt's encoding may use it."""

    encoding: Encoding
    positions: FloatArray
    check: CurveCheck


def _map_bounds(context: AttemptContext, inner: int) -> FloatArray:
    """The map's extent plus ``bounds_margin`` (a quarter of its larger side by default)."""
    x_min, x_max, y_min, y_max = context.grid.extent
    margin = context.bounds_margin
    if margin is None:
        margin = 0.25 * max(x_max - x_min, y_max - y_min)
    lower = np.tile([x_min - margin, y_min - margin], inner)
    upper = np.tile([x_max + margin, y_max + margin], inner)
    return np.stack([lower, upper], axis=1)


def _fit_inner_points(
    target: FloatArray, t: FloatArray, start: FloatArray, goal: FloatArray, count: int
) -> FloatArray:
    """Least-squares inner control points (``count`` of them) of a Bezier curve through
    ``target`` (``target[i]`` wanted at ``t[i]``; the ends fixed)."""
    basis = bernstein(count + 1, t)
    rhs = target - np.outer(basis[:, 0], start) - np.outer(basis[:, -1], goal)
    inner, *_ = np.linalg.lstsq(basis[:, 1:-1], rhs, rcond=None)
    return np.asarray(inner, dtype=np.float64)


def _polyline_samples(polyline: FloatArray, count: int = 200) -> tuple[FloatArray, FloatArray]:
    """``count`` points evenly spaced by arc length along a polyline, with their fractions."""
    t = np.linspace(0.0, 1.0, count)
    legs = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    cumulative = np.concatenate([[0.0], np.cumsum(legs)]) / max(legs.sum(), 1e-300)
    points = np.stack(
        [np.interp(t, cumulative, polyline[:, 0]), np.interp(t, cumulative, polyline[:, 1])],
        axis=-1,
    )
    return points, t


def _warm_target(
    curve: FloatArray, start: FloatArray, goal: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Samples of a warm-start curve with its ends moved to the new start and goal."""
    t = np.linspace(0.0, 1.0, 200)
    target = evaluate(curve, t)
    target = target + (1 - t)[:, None] * (start - curve[0]) + t[:, None] * (goal - curve[-1])
    return target, t


def noisy_copies(
    centre: FloatArray, count: int, scale: FloatArray | float, rng: np.random.Generator
) -> FloatArray:
    """``count`` particles around ``centre``: the first exactly at it, the rest with noise."""
    noise = rng.normal(0.0, 1.0, (count, centre.size)) * scale
    noise[0] = 0.0
    return centre[None, :] + noise


class _WayPointMethod:
    """Shared seeding of the two methods whose particles are free points in the map."""

    default_algorithm = "improved_pso"
    follows_route = False
    encoding_type: type[BezierCurve] | type[CubicSegments]

    def _encoding(
        self, context: AttemptContext, inner: int, reference: FloatArray | None = None
    ) -> Encoding:
        """The method's curve of ``inner`` free points between the context's ends."""
        return self.encoding_type(
            context.start,
            context.goal,
            inner,
            _map_bounds(context, inner),
            context.ends,
            floor=context.floor,
            reference=reference,
        )

    def curve(self, curve: Curve) -> Encoding:
        points = curve.points
        return self.encoding_type(points[0], points[-1], len(points) - 2, _no_bounds(points))

    def polish(
        self, encoding: Encoding, positions: FloatArray, cost: Callable[[FloatArray], FloatArray]
    ) -> FloatArray:
        """Nothing to polish: the swarm's best is the attempt's curve."""
        return positions

    def _inner_guess(self, encoding: Encoding, target: FloatArray, t: FloatArray) -> FloatArray:
        raise NotImplementedError

    def seeds(
        self,
        encoding: Encoding,
        context: AttemptContext,
        rng: np.random.Generator,
        swarm_size: int,
        grid_fraction: float,
        grid_noise: float,
    ) -> FloatArray | None:
        """Warm-start particles (a quarter of the swarm), then grid-route particles."""
        seeds: list[FloatArray] = []
        size = context.grid.cell_size
        if context.warm_start is not None:
            target, t = _warm_target(context.warm_start, encoding.start, encoding.goal)
            guess = self._particle(encoding, target, t)
            seeds.append(noisy_copies(guess, max(1, swarm_size // 4), 0.25 * size, rng))
        count = min(swarm_size - sum(len(s) for s in seeds), round(grid_fraction * swarm_size))
        if count > 0:
            target, t = _polyline_samples(context.path.polyline)
            guess = self._particle(encoding, target, t)
            seeds.append(noisy_copies(guess, count, grid_noise * size, rng))
        if not seeds:
            return None
        return np.clip(np.concatenate(seeds), encoding.bounds[:, 0], encoding.bounds[:, 1])

    def _particle(self, encoding: Encoding, target: FloatArray, t: FloatArray) -> FloatArray:
        """The particle of the inner points fitted to ``target``, projected onto the ends."""
        inner = self._inner_guess(encoding, target, t)
        return encoding.positions(np.vstack([encoding.start, inner, encoding.goal]))

    def search_samples(self, encoding: Encoding, context: AttemptContext) -> int:
        return 256


class BezierMethod(_WayPointMethod):
    """The paper's single high-degree Bezier curve, with more control points at each restart."""

    name = "bezier"
    encoding_type = BezierCurve

    def encoding(self, context: AttemptContext, attempt: int, previous: Attempt | None) -> Encoding:
        points = context.control_points + attempt * context.degree_step
        return self._encoding(context, min(points, context.max_control_points) - 2)

    def _inner_guess(self, encoding: Encoding, target: FloatArray, t: FloatArray) -> FloatArray:
        return _fit_inner_points(target, t, encoding.start, encoding.goal, encoding.inner)

    def resume(self, context: AttemptContext, tail: Curve) -> tuple[Encoding, FloatArray]:
        """The tail is a Bezier curve of the same degree: its ends moved to the new ones."""
        points = _moved(tail.points, context)
        encoding = self._encoding(context, len(points) - 2, reference=points)
        return encoding, encoding.positions(points)


class SegmentsMethod(_WayPointMethod):
    """The paper's comparison method: cubic segments through way points, one more each restart."""

    name = "cubic_segments"
    default_algorithm = "mdpso"
    encoding_type = CubicSegments

    def encoding(self, context: AttemptContext, attempt: int, previous: Attempt | None) -> Encoding:
        return self._encoding(context, context.waypoints + attempt)

    def _inner_guess(self, encoding: Encoding, target: FloatArray, t: FloatArray) -> FloatArray:
        return spread_along(target, encoding.inner)

    def resume(self, context: AttemptContext, tail: Curve) -> tuple[Encoding, FloatArray]:
        """The tail's way points, respread along its polyline when fewer remain than the
        end conditions fix."""
        points = _moved(tail.points, context)
        needed = sum(condition.heading is not None for condition in context.ends)
        if len(points) - 2 < max(needed, 1):
            inner = spread_along(points, max(needed, 1))
            points = np.vstack([points[0], inner, points[-1]])
        encoding = self._encoding(context, len(points) - 2, reference=points)
        return encoding, encoding.positions(points)


class CompositeEncoding(CompositeCurve):
    """A composite curve that remembers the route corners its control polygon was graded by.

    ``sizes[i]`` is the control-point spacing ``h`` at route vertex ``i`` (ends included);
    ``anchor[j]`` is the arc length along the route of control point ``j``. With end
    headings the first (last) leg is turned onto the heading keeping its length before the
    knots are taken from the polygon; ``polygon`` is then the seed that meets the ends.
    """

    def __init__(
        self,
        polygon: FloatArray,
        bounds: FloatArray,
        sizes: FloatArray,
        anchor: FloatArray,
        ends: tuple[EndCondition, EndCondition] = FREE_ENDS,
        floor: float = 0.0,
    ) -> None:
        aimed = _aimed(polygon, ends, floor)
        knots = clamped_knots(control_parameters(aimed), COMPOSITE_DEGREE)
        super().__init__(
            aimed[0],
            aimed[-1],
            len(aimed) - 2,
            bounds,
            knots,
            ends,
            floor=floor,
            reference=aimed,
        )
        self.polygon = self.control_points(self.positions(aimed))
        self.sizes = sizes
        self.anchor = anchor


def _aimed(
    polygon: FloatArray, ends: tuple[EndCondition, EndCondition], floor: float
) -> FloatArray:
    """The polygon with its first and last legs turned onto the end headings.

    A leg keeps its length where the heading agrees with it and shrinks towards ``floor``
    as the heading turns away (to half at 90 degrees), so a heading against the route gives
    a seed that turns soon rather than one that runs ahead and folds back.
    """
    aimed = polygon.copy()
    for condition, end, inner in ((ends[0], 0, 1), (ends[1], -1, -2)):
        if condition.heading is None:
            continue
        sign = 1.0 if end == 0 else -1.0
        direction = sign * np.array([math.cos(condition.heading), math.sin(condition.heading)])
        leg = aimed[inner] - aimed[end]
        length = float(np.linalg.norm(leg))
        agreement = float(leg @ direction) / max(length, 1e-300)
        aimed[inner] = aimed[end] + max(floor, 0.5 * (1.0 + agreement) * length) * direction
    return aimed


class CompositeMethod:
    """A clamped quintic B-spline along the taut route (see the module docstring)."""

    name = "composite"
    default_algorithm = "improved_pso"
    follows_route = True

    def encoding(self, context: AttemptContext, attempt: int, previous: Attempt | None) -> Encoding:
        if previous is not None and isinstance(previous.encoding, CompositeEncoding):
            sizes = previous.encoding.sizes
            if not previous.check.feasible:
                sizes = _tighten(previous.encoding, previous.check.violations, context)
        else:
            sizes = _corner_sizes(context)
        encoding = _composite(context, sizes)
        for _ in range(SEED_REPAIRS):
            check = _check(encoding, encoding.polygon, context)
            if check.feasible:
                break
            tighter = _tighten(encoding, check.violations, context)
            if np.array_equal(tighter, encoding.sizes):
                break
            encoding = _composite(context, tighter)
        return encoding

    def seeds(
        self,
        encoding: Encoding,
        context: AttemptContext,
        rng: np.random.Generator,
        swarm_size: int,
        grid_fraction: float,
        grid_noise: float,
    ) -> FloatArray | None:
        """The seed polygon exactly, and noisy copies of it (``grid_fraction`` of the swarm)."""
        assert isinstance(encoding, CompositeEncoding)
        centre = encoding.positions(encoding.polygon)
        count = max(1, round(grid_fraction * swarm_size))
        spread = 0.25 * (encoding.bounds[:, 1] - encoding.bounds[:, 0]) * grid_noise
        particles = noisy_copies(centre, count, spread, rng)
        return np.clip(particles, encoding.bounds[:, 0], encoding.bounds[:, 1])

    def polish(
        self, encoding: Encoding, positions: FloatArray, cost: Callable[[FloatArray], FloatArray]
    ) -> FloatArray:
        """Take out the wiggles the swarm left where they cost it nothing.

        Eq. 10 counts only the largest curvature and curvature derivative, so the swarm's best
        may carry wiggles elsewhere (on straight legs, between corners) that do not raise J.
        Each inner point is tried at its seed position and at the mean of its neighbours, all
        in one batched cost call; the moves that do not raise J are made together, first at
        the even points and then at the odd ones (neighbours interact), a batch kept only if
        the whole batch does not raise J.
        """
        assert isinstance(encoding, CompositeEncoding)
        seed = encoding.polygon[1:-1]
        current = positions.copy()
        count = len(seed)
        index = np.arange(count)
        for _ in range(POLISH_ROUNDS):
            # Moves are made on the control points; ``project`` takes them back onto the
            # end conditions (a point they fix stays on its heading line, ahead of its end).
            base = float(cost(current[None])[0])
            full = encoding.control_points(current)
            points = full[1:-1]
            options = np.stack([seed, 0.5 * (full[:-2] + full[2:])])  # seed, neighbours' mean
            trials = np.repeat(full[None, None], 2, axis=0).repeat(count, axis=1)
            trials[:, index, index + 1] = options
            scores = cost(encoding.project(trials).reshape(2 * count, -1)).reshape(2, count)
            choice = np.argmin(scores, axis=0)
            gain = scores[choice, index] <= base
            target = options[choice, index]
            gain &= np.any(points != target, axis=1)
            if not gain.any():
                break
            for parity in (0, 1):
                chosen = gain & (index % 2 == parity)
                if not chosen.any():
                    continue
                candidate = full.copy()
                candidate[1:-1][chosen] = target[chosen]
                score = float(cost(encoding.project(candidate)[None])[0])
                if score <= base:
                    full, points, base = candidate, candidate[1:-1], score
            current = encoding.project(full)
        return current

    def search_samples(self, encoding: Encoding, context: AttemptContext) -> int:
        """About one sample per ``SAMPLE_SPACING_CELLS`` of the route (of the tail for a
        continuation), at least 4 per piece."""
        length = context.length
        per_length = math.ceil(length / (SAMPLE_SPACING_CELLS * context.grid.cell_size))
        pieces = encoding.count - 5
        return int(min(COMPOSITE_SAMPLES_CAP, max(4 * pieces, per_length, 64)))

    def curve(self, curve: Curve) -> Encoding:
        points = curve.points
        if curve.knots is None:
            raise ValueError("a composite curve needs its knots")
        return CompositeCurve(
            points[0], points[-1], len(points) - 2, _no_bounds(points), curve.knots
        )

    def resume(self, context: AttemptContext, tail: Curve) -> tuple[Encoding, FloatArray]:
        """The tail is a clamped quintic spline on its own knots: its ends moved to the new
        ones, every inner point in a box of its clearance (as a fresh seed's)."""
        points = _moved(tail.points, context)
        knots = np.asarray(tail.knots)
        points, knots = _without_short_first_span(points, knots)
        size = context.grid.cell_size
        room = point_clearances(context.grid, points[1:-1])
        half_box = np.repeat(np.clip(room, size, BOX_CELLS * size), 2)
        centre = points[1:-1].reshape(-1)
        encoding = CompositeCurve(
            context.start,
            context.goal,
            len(points) - 2,
            np.stack([centre - half_box, centre + half_box], axis=1),
            knots,
            context.ends,
            floor=context.floor,
            reference=points,
        )
        return encoding, encoding.positions(points)


def _without_short_first_span(
    points: FloatArray, knots: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """A spline whose first knot span is shorter than ``MERGE_RATIO`` of the next, refitted
    without the knot between them (the ``p - 1`` control points the removal changes, by
    least squares at ``FIT_SAMPLES`` parameters each; the others kept).

    A continuation's first span shrinks to nothing as the robot nears the next knot; the
    end conditions pin the curvature at ``t = 0``, and inside a sliver of a span the curve
    would leave that curvature almost at once, a jump in all but name. The refit moves the
    path by a small fraction of the merged span (``docs/design.md``, "Poses and
    replanning").
    """
    p = COMPOSITE_DEGREE
    inner = knots[p + 1 : -(p + 1)]
    if inner.size == 0:
        return points, knots
    spans = np.diff(np.concatenate([[0.0], inner, [1.0]]))
    if spans[0] >= MERGE_RATIO * spans[1]:
        return points, knots
    merged = np.concatenate([knots[: p + 1], inner[1:], knots[-(p + 1) :]])
    # Removing the first inner knot replaces control points 1..p by p - 1 new ones; the
    # others keep their places (Tiller's knot removal), so only those are fitted, on the
    # stretch where their basis functions live.
    kept = np.vstack([points[:1], np.zeros((p - 1, 2)), points[p + 1 :]])
    t = np.linspace(0.0, float(merged[2 * p]), FIT_SAMPLES * p)
    target = basis_matrix(knots, p, t) @ points
    basis = basis_matrix(merged, p, t)
    free = np.arange(1, p)
    fixed = np.setdiff1d(np.arange(len(kept)), free)
    rhs = target - basis[:, fixed] @ kept[fixed]
    inside, *_ = np.linalg.lstsq(basis[:, free], rhs, rcond=None)
    kept[free] = inside
    return kept, merged


def _no_bounds(points: FloatArray) -> FloatArray:
    """A zero box for an encoding that only evaluates a given curve."""
    return np.zeros((2 * (len(points) - 2), 2))


def _moved(points: FloatArray, context: AttemptContext) -> FloatArray:
    """A curve's control points with its ends moved to the plan's start and goal.

    Each end's offset is spread over the control points within ``BLEND_CELLS`` cells of it
    along the control polygon, with a raised-cosine falloff, so a robot a little off its
    path gets a gentle correction instead of a bend inside the first, possibly very short,
    knot span; with the robot on the path the offset, and the change, is nothing.
    """
    moved = np.array(points, dtype=np.float64)
    legs = np.linalg.norm(np.diff(moved, axis=0), axis=1)
    along = np.concatenate([[0.0], np.cumsum(legs)])
    reach = min(BLEND_CELLS * context.grid.cell_size, 0.5 * float(along[-1]))
    for offset, distance in (
        (context.start - moved[0], along),
        (context.goal - moved[-1], along[-1] - along),
    ):
        weight = 0.5 * (1.0 + np.cos(np.pi * np.minimum(distance / max(reach, 1e-300), 1.0)))
        moved += weight[:, None] * offset
    moved[0], moved[-1] = context.start, context.goal
    return moved


def _check(encoding: Encoding, control_points: FloatArray, context: AttemptContext) -> CurveCheck:
    return check_pieces(
        context.grid, encoding.pieces(control_points), encoding.breaks, context.tolerance
    )


def _route_arc(context: AttemptContext) -> FloatArray:
    """Arc length along the route polyline at each of its vertices."""
    legs = np.linalg.norm(np.diff(context.path.polyline, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(legs)])


def _corner_sizes(context: AttemptContext) -> FloatArray:
    """The spacing ``h`` at every route vertex: as wide as its room and its turn allow."""
    vertices = context.path.polyline
    size = context.grid.cell_size
    sizes = np.full(len(vertices), MAX_SPACING_CELLS * size)
    if len(vertices) < 3:
        return sizes
    legs = np.diff(vertices, axis=0)
    directions = legs / np.maximum(np.linalg.norm(legs, axis=1), 1e-300)[:, None]
    cosine = np.clip((directions[:-1] * directions[1:]).sum(axis=1), -1.0, 1.0)
    sine = np.maximum(np.sin(0.5 * np.arccos(cosine)), 1e-3)
    room = point_clearances(context.grid, vertices[1:-1])
    fit = CORNER_SAFETY * room / (CORNER_CUT * sine)
    sizes[1:-1] = np.clip(fit, MIN_SPACING_CELLS * size, MAX_SPACING_CELLS * size)
    return sizes


def _tighten(
    encoding: CompositeEncoding,
    violations: list[tuple[float, float, int]],
    context: AttemptContext,
) -> FloatArray:
    """Halve ``h`` at the route vertices near the control points of the colliding pieces."""
    sizes = encoding.sizes.copy()
    floor = MIN_SPACING_CELLS * context.grid.cell_size
    arc = _route_arc(context)
    knots = encoding.knots
    for t_start, t_end, _ in violations:
        first = int(
            np.clip(np.searchsorted(knots, t_start, side="right") - 1, 5, encoding.count - 1)
        )
        last = int(np.clip(np.searchsorted(knots, t_end, side="right") - 1, 5, encoding.count - 1))
        lo = encoding.anchor[max(first - 5, 0)]
        hi = encoding.anchor[min(last, encoding.count - 1)]
        near = (arc >= lo - sizes) & (arc <= hi + sizes)
        sizes[near] = np.maximum(0.5 * sizes[near], floor)
    return sizes


def _composite(context: AttemptContext, sizes: FloatArray) -> CompositeEncoding:
    """The control polygon graded by the vertex spacings, capped at ``max_pieces`` pieces.

    Control points are placed along the route at arc lengths ``s_0 = 0 < s_1 < ... = L``
    with the step at ``s`` equal to ``min_i(h_i + GRADING |s - s_i|)`` (at most
    ``LEG_SPACING_CELLS`` cells), and every vertex that turns by more than ``SHARP_TURN``
    is a control point itself; too many pieces widen every step.
    """
    vertices = context.path.polyline
    size = context.grid.cell_size
    arc = _route_arc(context)
    length = float(arc[-1])
    legs = np.diff(vertices, axis=0)
    directions = legs / np.maximum(np.linalg.norm(legs, axis=1), 1e-300)[:, None]
    cosine = np.clip((directions[:-1] * directions[1:]).sum(axis=1), -1.0, 1.0)
    sharp = arc[1:-1][np.arccos(cosine) > SHARP_TURN]
    stretch = 1.0
    while True:
        longest = LEG_SPACING_CELLS * size * stretch
        stations = [0.0]
        while stations[-1] < length:
            here = stations[-1]
            step = min(longest, float(np.min(stretch * sizes + GRADING * np.abs(arc - here))))
            target = here + step
            upcoming = sharp[(sharp > here + 1e-9) & (sharp < target + 0.5 * step)]
            if upcoming.size:
                target = float(upcoming[0])
            if length - target < 0.4 * step:
                target = length
            stations.append(min(target, length))
        if len(stations) - 5 <= context.max_pieces or stretch > 64:
            break
        stretch *= 1.5
    anchor = np.array(stations)
    if anchor.size < 6:
        anchor = np.linspace(0.0, length, 6)
    polygon = np.stack(
        [np.interp(anchor, arc, vertices[:, 0]), np.interp(anchor, arc, vertices[:, 1])], axis=-1
    )
    polygon[0], polygon[-1] = context.start, context.goal
    room = point_clearances(context.grid, polygon[1:-1])
    half_box = np.repeat(np.clip(room, size, BOX_CELLS * size), 2)
    centre = polygon[1:-1].reshape(-1)
    bounds = np.stack([centre - half_box, centre + half_box], axis=1)
    return CompositeEncoding(polygon, bounds, sizes, anchor, context.ends, context.floor)


METHODS: dict[str, CurveMethod] = {
    method.name: method for method in (BezierMethod(), SegmentsMethod(), CompositeMethod())
}
