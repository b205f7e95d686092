"""The composite curve's control polygon, laid along the taut grid route.

Every corner of the route gets five control points, ``V - 2h d_in, V - h d_in, V,
V + h d_out, V + 2h d_out``, where ``h`` is as large as the corner's room allows: a uniform
quintic B-spline cuts such a corner by ``28/60 h sin(theta / 2)`` (theta the turn), which is
kept below the corner's clearance. Long legs get evenly spaced collinear points (so the curve
is straight there). With end headings the first (last) leg is turned onto the heading. The
swarm moves each control point within its own box.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from planner_core.geometry.bspline import clamped_knots, control_parameters
from planner_core.geometry.curves import COMPOSITE_DEGREE, FREE_ENDS, CompositeCurve, Encoding
from planner_core.geometry.ends import EndCondition
from planner_core.geometry.polyline import arc_lengths, points_along, turn_cosines
from planner_core.maps.clearance import point_clearances
from planner_core.maps.curve_check import CurveCheck, check_curve
from planner_core.planning.methods.base import AttemptContext

__all__ = [
    "BOX_CELLS",
    "CompositeEncoding",
    "check_polygon",
    "control_polygon",
    "corner_sizes",
    "tighten",
]

FloatArray = NDArray[np.float64]

CORNER_CUT = 28.0 / 60.0
CORNER_SAFETY = 0.8
LEG_SPACING_CELLS = 24
MIN_SPACING_CELLS = 0.5
MAX_SPACING_CELLS = 8.0
GRADING = 0.5
SHARP_TURN = math.radians(25.0)
BOX_CELLS = 4.0


class CompositeEncoding(CompositeCurve):
    """A composite curve that remembers the route corners its control polygon was graded by.

    ``sizes[i]`` is the control-point spacing ``h`` at route vertex ``i`` (ends included);
    ``anchor[j]`` is the arc length along the route of control point ``j``; ``max_pieces``
    the cap it was laid out under and ``stretched`` whether that cap widened its steps. With
    end headings the first (last) leg is turned onto the heading keeping its length before
    the knots are taken from the polygon; ``polygon`` is then the seed that meets the ends.
    """

    def __init__(
        self,
        polygon: FloatArray,
        bounds: FloatArray,
        sizes: FloatArray,
        anchor: FloatArray,
        ends: tuple[EndCondition, EndCondition] = FREE_ENDS,
        floor: float = 0.0,
        *,
        max_pieces: int,
        stretched: bool,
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
        self.max_pieces = max_pieces
        self.stretched = stretched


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


def check_polygon(
    encoding: Encoding, control_points: FloatArray, context: AttemptContext
) -> CurveCheck:
    return check_curve(
        context.grid, encoding.pieces(control_points), encoding.breaks, context.tolerance
    )


def route_arc(context: AttemptContext) -> FloatArray:
    """Arc length along the route polyline at each of its vertices."""
    return arc_lengths(context.path.polyline)


def corner_sizes(context: AttemptContext) -> FloatArray:
    """The spacing ``h`` at every route vertex: as wide as its room and its turn allow."""
    vertices = context.path.polyline
    size = context.grid.cell_size
    sizes = np.full(len(vertices), MAX_SPACING_CELLS * size)
    if len(vertices) < 3:
        return sizes
    cosine = turn_cosines(vertices)
    sine = np.maximum(np.sin(0.5 * np.arccos(cosine)), 1e-3)
    room = point_clearances(context.grid, vertices[1:-1])
    fit = CORNER_SAFETY * room / (CORNER_CUT * sine)
    sizes[1:-1] = np.clip(fit, MIN_SPACING_CELLS * size, MAX_SPACING_CELLS * size)
    return sizes


def tighten(
    encoding: CompositeEncoding,
    violations: list[tuple[float, float, int]],
    context: AttemptContext,
) -> FloatArray:
    """Halve ``h`` at the route vertices near the control points of the colliding pieces."""
    sizes = encoding.sizes.copy()
    floor = MIN_SPACING_CELLS * context.grid.cell_size
    arc = route_arc(context)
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


def control_polygon(
    context: AttemptContext, sizes: FloatArray, max_pieces: int
) -> CompositeEncoding:
    """The control polygon graded by the vertex spacings, capped at ``max_pieces`` pieces
    (``stretched`` says whether the cap widened it).

    Control points are placed along the route at arc lengths ``s_0 = 0 < s_1 < ... = L``
    with the step at ``s`` equal to ``min_i(h_i + GRADING |s - s_i|)`` (at most
    ``LEG_SPACING_CELLS`` cells), and every vertex that turns by more than ``SHARP_TURN``
    is a control point itself; too many pieces widen every step.
    """
    vertices = context.path.polyline
    size = context.grid.cell_size
    arc = route_arc(context)
    length = float(arc[-1])
    sharp = arc[1:-1][np.arccos(turn_cosines(vertices)) > SHARP_TURN]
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
        if len(stations) - 5 <= max_pieces or stretch > 64:
            break
        stretch *= 1.5
    anchor = np.array(stations)
    if anchor.size < 6:
        anchor = np.linspace(0.0, length, 6)
    polygon = points_along(vertices, anchor)
    polygon[0], polygon[-1] = context.start, context.goal
    room = point_clearances(context.grid, polygon[1:-1])
    half_box = np.repeat(np.clip(room, size, BOX_CELLS * size), 2)
    centre = polygon[1:-1].reshape(-1)
    bounds = np.stack([centre - half_box, centre + half_box], axis=1)
    return CompositeEncoding(
        polygon,
        bounds,
        sizes,
        anchor,
        context.ends,
        context.floor,
        max_pieces=max_pieces,
        stretched=stretch > 1.0,
    )
