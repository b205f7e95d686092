"""``composite``: a clamped quintic B-spline (a chain of quintic Bezier pieces with C4 joints)
whose control polygon follows the taut grid route (:mod:`.composite_polygon`), for long
winding routes on real maps.

The seed polygon is checked exactly and the corners it collides at are tightened (``h``
halved) until it is feasible; restarts tighten the corners where the optimised curve
collided. Where ``max_pieces`` is unset the cap on the pieces starts at
``AUTOMATIC_PIECES`` and doubles each time a polygon or curve it widened collides. The
swarm moves each control point within its own box; a polish takes out the wiggles the swarm
left where they cost it nothing.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from planner_core.geometry.bspline import basis_matrix
from planner_core.geometry.curves import COMPOSITE_DEGREE, CompositeCurve, Curve, Encoding
from planner_core.maps.clearance import point_clearances
from planner_core.planning.methods.base import AttemptContext, CurveMethod, moved, noisy_copies
from planner_core.planning.methods.composite_polygon import (
    BOX_CELLS,
    CompositeEncoding,
    check_polygon,
    control_polygon,
    corner_sizes,
    tighten,
)
from planner_core.planning.search import Attempt
from planner_core.planning.settings import PlanSettings

__all__ = ["COMPOSITE_SAMPLES_CAP", "CompositeMethod"]

FloatArray = NDArray[np.float64]

SEED_REPAIRS = 8
# the automatic cap on the pieces (curve.max_pieces unset): on a long winding route (a 48 m
# route through a maze, 126 m along warehouse aisles) 64 pieces widened every corner and the
# halving of the colliding ones was undone by the widening: four attempts failed, or eight
# seed repairs ran in a cycle
AUTOMATIC_PIECES = 64
MAX_AUTOMATIC_PIECES = 512
COMPOSITE_SAMPLES_CAP = 2048
SAMPLE_SPACING_CELLS = 2.5
MERGE_RATIO = 0.1
FIT_SAMPLES = 16
POLISH_ROUNDS = 3
BENDING = 40.0
CURVATURE_VARIATION = 1.6e6
# the swarm chooses the shape, the refinement its last millimetres: on the 2000 x 2000 Nav2
# maps the swarm's J at its 70th iteration of 100 was within 0.06 % of its last (median of
# 14 plans), and 70 % of ``iterations`` before the refinement gave the plan in 0.86x the time
# with the comparator of bench/smoothness.py still finding nothing to take out (0.966 max
# |kappa|, 0.920 TV on 80 pairs); 50 % was faster (0.76x) but those medians stayed <= 1 on
# only 81 % of resampled draws (BENCHMARKS.md, "The composite swarm shortened")
REFINED_SWARM_SHARE = 0.7


def _wider(encoding: CompositeEncoding, context: AttemptContext) -> int:
    """The cap on the pieces after ``encoding``'s polygon or curve collided: doubled (to at
    most ``MAX_AUTOMATIC_PIECES``) where the cap is automatic and widened that polygon, as it
    was otherwise (a widened corner the tightening halves is widened again)."""
    if context.max_pieces is not None or not encoding.stretched:
        return encoding.max_pieces
    return min(2 * encoding.max_pieces, MAX_AUTOMATIC_PIECES)


class CompositeMethod(CurveMethod):
    """A clamped quintic B-spline along the taut route (see the module docstring)."""

    name = "composite"
    follows_route = True
    # Eq. 10 scores only the two peaks: with 20-60 free control points the swarm's noise
    # stays below them unless the whole profile is scored (``docs/design.md``). Kept small:
    # the integral terms grow with the square of the curvature, and where they outweigh the
    # length they drown the obstacle penalty (4e4 and 1.6e9 made J 800x the length on
    # paper_fig3, and replan repairs then failed).
    default_bending = BENDING
    default_curvature_variation = CURVATURE_VARIATION

    def swarm_iterations(self, settings: PlanSettings) -> int:
        """``REFINED_SWARM_SHARE`` of ``iterations`` where the refinement follows the swarm
        (``refine_iterations`` > 0), all of them otherwise."""
        if settings.refine_iterations > 0:
            return max(1, round(REFINED_SWARM_SHARE * settings.iterations))
        return settings.iterations

    def search_size(self, settings: PlanSettings) -> int:
        """The most samples a composite curve's cost takes (the curve follows the route)."""
        return settings.search_samples or COMPOSITE_SAMPLES_CAP

    def encoding(self, context: AttemptContext, attempt: int, previous: Attempt | None) -> Encoding:
        cap = AUTOMATIC_PIECES if context.max_pieces is None else context.max_pieces
        if previous is not None and isinstance(previous.encoding, CompositeEncoding):
            sizes, cap = previous.encoding.sizes, previous.encoding.max_pieces
            if not previous.searched.check.feasible:
                sizes = tighten(previous.encoding, previous.searched.check.violations, context)
                cap = _wider(previous.encoding, context)
        else:
            sizes = corner_sizes(context)
        encoding = control_polygon(context, sizes, cap)
        for _ in range(SEED_REPAIRS):
            check = check_polygon(encoding, encoding.polygon, context)
            if check.feasible:
                break
            tighter = tighten(encoding, check.violations, context)
            cap = _wider(encoding, context)
            if np.array_equal(tighter, encoding.sizes) and cap == encoding.max_pieces:
                break
            encoding = control_polygon(context, tighter, cap)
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

    def resume(self, context: AttemptContext, tail: Curve) -> tuple[Encoding, FloatArray]:
        """The tail is a clamped quintic spline on its own knots: its ends moved to the new
        ones, every inner point in a box of its clearance (as a fresh seed's)."""
        points = moved(tail.points, context)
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
