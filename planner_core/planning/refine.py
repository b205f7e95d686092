"""The deterministic refinement after the swarm: Levenberg-Marquardt on the curve's smoothness.

Eq. 10 scores only the largest curvature and curvature derivative, so the swarm's best curve
keeps noise wherever it costs nothing; a stochastic search is good at choosing the shape,
poor at its last millimetres. :func:`refine` takes the swarm's best particle and minimises,
over the same particle (so the end headings and curvatures stay held by construction),

    ``E = [l int kappa^2 ds + V l^3 int (dkappa/ds)^2 ds + (P l / kappa_0^2) int kappa^4 ds
           + (B / l) int ((m - d) / m)_+^2 ds + K l int (|kappa| - k)_+^2 ds] / S_0
         + G int |P'|^2 dt / L_0^2``

with ``l`` the robot's scale (the route margin: the robot radius, at least two cells), ``L_0``
the swarm curve's length, ``kappa_0^2 = int kappa^4 ds / int kappa^2 ds`` on the swarm's curve
(where it bends most, so the soft peak weighs as much on a long gentle path as on a tight one;
``1 / l`` for a straight curve), ``S_0`` the first three terms on the swarm's curve (at least
``FLOOR``: so long and short paths are weighed alike), ``d`` the robot disc's exact clearance
on the map as given (:class:`~planner_core.maps.clearance.NearbyObstacles`), ``m`` a margin
of ``MARGIN_CELLS`` cells and ``k`` the curvature limit (``docs/design.md``, "The
refinement"). The first three terms are the bending energy, the variation of the curvature
and a soft peak of it; the fourth shortens the curve and fixes its parametrisation (every
other term is geometric, so sliding control points along the curve would cost nothing); the
last two keep the curve off the obstacles and below the limit. No step moves a point of the
curve more than half its clearance towards an obstacle (conservative advancement), so the
curve never jumps into one.

``E`` is a sum of squares of per-node residuals, and each residual depends only on the curve's
position and first three derivatives at its node, which are linear in the control points. A
node of the composite curve sees six control points (a single Bezier curve all of them), so
the Gauss-Newton matrix is assembled from one small block per piece: the residuals' partial
derivatives (in closed form, vectorised over the nodes) times the local basis (the gauge's
residuals are linear, so their part is built once). The curvature terms are taken at
Gauss-Legendre nodes of every piece, the clearance at points every
``CLEARANCE_SPACING_CELLS`` cells of the curve (at most ``CLEARANCE_SPACING_SCALE`` of the
robot's scale); only the points that may be within the lookout of an obstacle are measured
again, a trial's measure serving the step that takes it.

The step: Levenberg-Marquardt's, cut back (:meth:`SmoothnessEnergy.safe_step`), then the first
of ``STEP_FRACTIONS`` of it that lowers ``E``; the cut-back bends the step, so a fraction the
Gauss-Newton model says cannot lower ``E`` is not tried. A stage stops when the model's
decrease is below its tolerance of ``E`` less the gauge's share (which does not fall below
``G (L / L_0)^2`` whatever the shape).

Two stages, within one budget of steps. Weighed against the swarm's curve, the smoothness
terms fall to a few hundredths of ``S_0`` while the gauge stays near ``G``: by then the gauge
is most of ``E``, its matrix most of the Gauss-Newton matrix and its damping, and the steps
stall where a further local smoothing still lowered the median 2000 x 2000 pair's peak
curvature by 12 % (``bench/smoothness.py``). So the first stage stops at ``FIRST_TOLERANCE``
and a second one goes on from its curve with ``S_0``, ``kappa_0`` and ``L_0`` measured again
there (:meth:`SmoothnessEnergy.normalize`; the gauge ``SECOND_GAUGE`` times ``G``), to
``TOLERANCE``.

The result is a proposal: the planner's exact verdict decides (a refined curve that collides,
turns back or breaks the curvature limit is not returned; the first stage's curve is judged
where the second's is not kept).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg.lapack import dpotrf as potrf
from scipy.linalg.lapack import dpotrs as potrs

from planner_core.geometry.bezier import curvature
from planner_core.geometry.curves import Encoding
from planner_core.maps.clearance import NearbyObstacles
from planner_core.maps.grid import GridMap
from planner_core.planning.normal_equations import (
    CurveNodes,
    PositionLayout,
    even_nodes,
    gauss_nodes,
)

__all__ = ["Refinement", "SmoothnessEnergy", "refine"]

FloatArray = NDArray[np.float64]
# the clearance nodes' positions, the nodes measured, their clearance, nearest obstacle
# points and lower bounds of their clearance (SmoothnessEnergy._measure)
_Measured = tuple[FloatArray, NDArray[np.intp], FloatArray, FloatArray, FloatArray]
# S, C, D and F at the curvature nodes (_invariants)
_Invariants = tuple[FloatArray, FloatArray, FloatArray, FloatArray]
# a trial's particle, control points, components, invariants, residuals and measure
_Trial = tuple[FloatArray, FloatArray, FloatArray, _Invariants, FloatArray, _Measured]

# Gauss-Legendre nodes of a piece (with 6 the 80 pairs of bench/smoothness.py gave comparator
# ratios 0.905 and 0.836 against 0.901 and 0.851, 4 % slower)
NODES_PER_PIECE = 5
CLEARANCE_SPACING_CELLS = 2.0
CLEARANCE_SPACING_SCALE = 0.25
MARGIN_CELLS = 0.5
LOOKOUT_CELLS = 2.0
BUCKET_CELLS = 8.0
VARIATION = 0.5
# the soft peak, against the swarm curve's own curvature (kappa_0): as P l^3 it was too weak
# to act on the long gentle paths of 2000 x 2000 maps, where the comparator of
# bench/smoothness.py then lowered the median pair's peak 13-40 % (BENCHMARKS.md, "The soft
# peak made scale-free"); P = 1 and 2 left it 0.995 and 0.983 of ours over 80 pairs, 3 0.974
PEAK = 3.0
GAUGE = 0.3
FLOOR = 1e-3
REACH = 0.3
# soft: the steps' cut-back keeps the curve off the obstacles, the barrier only says how
# close it may settle (B = 1 held curves away from room the comparator of bench/smoothness.py
# then used: its max |kappa| 1.006 of ours on 40 pairs, 1.000 with 0.3)
BARRIER = 0.3
LIMIT = 1.0e3
MAX_ITERATIONS = 30  # as PlanSettings.refine_iterations
TOLERANCE = 1e-3
STEP_FRACTIONS = (1.0, 0.5, 0.25)
# the first stage stops sooner: the second, weighed against its curve, takes it on
FIRST_TOLERANCE = 1e-2
# the gauge's weight in the second stage, against G: with G alone a second stage let an
# office curve grow 25 % longer (1 / 80 pairs of bench/smoothness.py with a sign change its
# route does not need before, 6 / 80 then; 1 / 80 with 3)
SECOND_GAUGE = 3.0


@dataclass(frozen=True)
class Refinement:
    """What :func:`refine` did: the particle it ends at, the energy before (weighed as the
    first stage weighs it) and after (as the last stage does), the steps it took in all, and
    the particle the first stage ended at (None where the step budget, or a damping that no
    step got past, ended the first stage)."""

    positions: FloatArray
    initial: float
    final: float
    iterations: int
    first_stage: FloatArray | None = None


class SmoothnessEnergy:
    """``E`` of the module docstring over the particles of one encoding, with its
    Gauss-Newton matrix and gradient."""

    def __init__(
        self,
        encoding: Encoding,
        grid: GridMap,
        positions: FloatArray,
        scale: float,
        curvature_limit: float | None = None,
    ) -> None:
        self.encoding = encoding
        # the clearance of the robot's disc: on an inflated map, on the map it came from
        self.obstacles = grid if grid.source is None else grid.source
        self.offset = grid.radius
        self.scale = scale
        self.cell_size = grid.cell_size
        self.margin = MARGIN_CELLS * grid.cell_size
        self.lookout = LOOKOUT_CELLS * grid.cell_size
        self.limit = curvature_limit
        self.count = encoding.count
        pieces, order = encoding.piece_matrix().shape[:2]
        nodes = max(NODES_PER_PIECE, 4 * (order - 1) // pieces)  # a single curve needs more
        t, weights = gauss_nodes(encoding.breaks, nodes)
        self.curvature_nodes = CurveNodes(encoding, t, weights, 4, group=nodes)
        points = encoding.control_points(positions)
        speed = np.hypot(*self.curvature_nodes.at(points)[1].T)
        length = max(float(self.curvature_nodes.weights @ speed), grid.cell_size)
        spacing = min(CLEARANCE_SPACING_CELLS * grid.cell_size, CLEARANCE_SPACING_SCALE * scale)
        t, weights = even_nodes(encoding.breaks, math.ceil(length / spacing) + 1)
        self.clearance_nodes = CurveNodes(encoding, t, weights * length, 1)
        # where each clearance node was last measured, and a lower bound of its clearance
        # there
        self.anchors = np.zeros((t.size, 2))
        self.anchor_clearance = np.full(t.size, -math.inf)
        # the nodes within the lookout at the last evaluate and their nearest obstacle points
        self.watched, self.closest = np.arange(0), np.zeros((0, 2))
        bucket = BUCKET_CELLS * grid.cell_size
        self.nearby = NearbyObstacles(self.obstacles, self.offset + self.lookout, bucket)
        self.layout = PositionLayout(encoding, positions, 1e-6 * self.margin)
        self.gauge_share = 0.0  # the gauge terms' part of the last evaluate's E
        self.trial: _Trial | None = None  # the last trial's (SmoothnessEnergy.energy)
        self.normalize(positions)
        # the residuals that are not linear: bending, variation, peak (and the limit's)
        self.curved = slice(0, 3) if curvature_limit is None else [0, 1, 2, 5]

    def normalize(self, positions: FloatArray, gauge_factor: float = 1.0) -> None:
        """Weighs the terms against the curve at ``positions`` (``S_0``, ``kappa_0`` and
        ``L_0`` of the module docstring measured on it), the gauge ``gauge_factor`` times
        ``G``."""
        scale, nodes = self.scale, self.curvature_nodes
        derivatives = nodes.at(self.encoding.control_points(positions))
        speed = np.hypot(*derivatives[1].T)
        self.length = max(float(nodes.weights @ speed), self.cell_size)
        self.gauge = math.sqrt(GAUGE * gauge_factor) / self.length
        # the smoothness terms and the barriers are measured against the curve's own
        # smoothness (at least FLOOR), so every path, long or short, is scaled alike
        self.norm = 1.0
        kappa = curvature(derivatives[1], derivatives[2])
        ds = nodes.weights * speed
        squares, fourths = float(ds @ kappa**2), float(ds @ kappa**4)
        # P l / kappa_0^2, with kappa_0^2 = 1 / l^2 for a straight curve
        self.peak_factor = PEAK * scale * (squares / fourths if fourths > 0.0 else scale**2)
        components = _components(derivatives)
        start = self._residuals(components, _invariants(components))[:3]
        self.norm = 1.0 / max(float(np.sum(start * start)), FLOOR)
        # the bending, variation, peak and limit residuals' factors at every curvature node
        root = np.sqrt(self.norm * nodes.weights)
        self.roots = [
            math.sqrt(factor * scale**power) * root
            for factor, power in ((1.0, 1), (VARIATION, 3), (LIMIT, 1))
        ]
        self.roots.insert(2, math.sqrt(self.peak_factor) * root)
        # sqrt(B ds / l) at every clearance node
        self.barrier_root = np.sqrt(self.norm * BARRIER / scale * self.clearance_nodes.weights)
        # the last trial's: where it is at ``positions`` its measure holds, its residuals are
        # weighed anew
        if self.trial is not None and (self.trial[0] == positions).all():
            kept, points, components, invariants, _, measured = self.trial
            values = self._residuals(components, invariants)
            self.trial = kept, points, components, invariants, values, measured
        else:
            self.trial = None
        # the gauge's residuals are linear in the control points: their J^T J is constant
        gauge = self.gauge * np.sqrt(nodes.weights)
        jacobian = np.zeros((gauge.size, 2, 2, nodes.width))  # (M, x and y, x and y, width)
        jacobian[:, 0, 0] = jacobian[:, 1, 1] = gauge[:, None] * nodes.basis[:, 1]
        self.gauge_normal = np.zeros((2 * self.count, 2 * self.count))
        nodes.add(
            jacobian.reshape(gauge.size, 2, -1),
            np.zeros((gauge.size, 2)),
            self.gauge_normal,
            np.zeros(2 * self.count),
        )

    def evaluate(self, positions: FloatArray) -> tuple[float, FloatArray, FloatArray]:
        """``E = |r|^2`` at ``positions``, and ``J^T J`` and ``J^T r`` of its residuals ``r``
        (the Gauss-Newton matrix and gradient of ``E / 2``); keeps what :meth:`safe_step`
        needs."""
        nodes = self.curvature_nodes
        if self.trial is not None and (self.trial[0] == positions).all():
            _, points, components, invariants, values, measured = self.trial
        else:
            points = self.encoding.control_points(positions)
            components = _components(nodes.at(points))
            invariants = _invariants(components)
            values = self._residuals(components, invariants)
            measured = self._measure(points)
        partial = self._partials(components, invariants)
        count, rows = partial.shape[:2]
        # d r / d (x_k, y_k): (M, 2 R, 3) @ (M, 3, width) -> (M, R, x and y, width)
        local = np.matmul(partial.reshape(count, 2 * rows, 3), nodes.basis[:, 1:])
        jacobian = local.reshape(count, rows, 2 * nodes.width)
        # the gauge's part (r = J p) is constant
        normal = self.gauge_normal.copy()
        gradient = self.gauge_normal @ points.reshape(-1)
        nodes.add(jacobian, values[self.curved].T, normal, gradient)
        active, barrier, slope = self._clearance(measured)  # the others add nothing
        near = self.clearance_nodes
        outer = slope[:, :, None] * near.basis[active, 0, None, :]  # (A, 2, width)
        jacobian = outer.reshape(active.size, 1, 2 * near.width)
        near.add(jacobian, barrier[:, None], normal, gradient, active)
        self.layout.update(positions)
        self.points = points
        squares = values * values
        energy = float(squares.sum() + barrier @ barrier)
        self.gauge_share = float(squares[3:5].sum())
        return energy, self.layout.reduce(normal), self.layout.pull(gradient)

    def energy(self, positions: FloatArray, above: float = math.inf) -> float:
        """``E`` alone; keeps what it computed, for :meth:`evaluate` if the curve moves
        there. Where a lower bound of ``E`` already reaches ``above``, that bound: the
        clearance is not measured for a trial that cannot be taken."""
        points = self.encoding.control_points(positions)
        components = _components(self.curvature_nodes.at(points))
        invariants = _invariants(components)
        values = self._residuals(components, invariants)
        smooth = float((values * values).sum())
        if smooth >= above:
            return smooth
        position = self.clearance_nodes.at(points)[0]
        # no node is farther from the obstacles than from the obstacle point nearest it at the
        # last evaluate: a lower bound of the barrier, and so of E (past rounding's reach)
        gap = position[self.watched] - self.closest
        _, below = self._barrier(self.watched, np.hypot(gap[:, 0], gap[:, 1]) - self.offset)
        if smooth + below @ below >= above * (1.0 + 1e-12):
            return smooth + float(below @ below)
        measured = self._measure(points, position)
        # for evaluate
        self.trial = positions.copy(), points, components, invariants, values, measured
        _, near, distance = measured[:3]
        _, barrier = self._barrier(near, distance - self.offset)
        return float(smooth + barrier @ barrier)

    def safe_step(self, step: FloatArray) -> FloatArray:
        """``step`` with the moves of some control points cut back: so that no clearance
        node moves, to first order, more than half its clearance towards the obstacles (at
        the last :meth:`evaluate`), and no control point more than ``REACH`` of its shorter
        leg of the control polygon (a step cannot fold the curve into a cusp); the rest of
        the curve moves in full."""
        near, watched = self.clearance_nodes, self.watched
        change = self.layout.apply(step).reshape(self.count, 2)
        # only the nodes within the lookout can move too near: the others have room inf
        moved = near.at(change)[0][watched]
        towards = -np.einsum("nc,nc->n", moved, self.away)
        room = np.maximum(self.room, 0.0)
        cut = np.flatnonzero(towards > 0.5 * room)  # the nodes that would move too near
        allowed = 0.5 * room[cut] / towards[cut]
        cut = watched[cut]
        # each control point moves by the least share its nodes and its legs allow, and
        # each unknown of the particle by the least share of the control points it moves
        leg = self.points[1:] - self.points[:-1]
        legs = np.hypot(leg[:, 0], leg[:, 1])
        shorter = np.empty(self.count)  # each control point's shorter leg
        shorter[0], shorter[-1] = legs[0], legs[-1]
        np.minimum(legs[:-1], legs[1:], out=shorter[1:-1])
        distance = np.hypot(change[:, 0], change[:, 1])
        share = np.minimum(1.0, REACH * shorter / np.maximum(distance, 1e-300))
        if cut.size:
            np.minimum.at(share, near.columns[cut].reshape(-1), np.repeat(allowed, near.width))
        return np.asarray(step * self.layout.least(share), dtype=np.float64)

    def _partials(self, components: FloatArray, invariants: _Invariants) -> FloatArray:
        """The partial derivatives of the bending, variation, peak and limit residuals
        (:meth:`_residuals`) in the first three derivatives at every curvature node:
        ``(M, R', 2, 3)`` (x or y, order).

        With ``S = |P'|^2``, ``C = P' x P''``, ``D = P' . P''`` and ``F = P' x P'''`` at a
        node, the residuals are powers of ``S`` times ``C``, ``C^2``, ``F`` and ``C D``
        (Eq. 5 and its derivative in the arc length, times the root of ``ds``), so each
        partial is a combination of those of ``S``, ``C``, ``D`` and ``F``, which are linear
        in the components."""
        a, b, c, d, e, f = components  # x', y', x'', ...
        speed_sq, cross, dot, cross13 = invariants
        quarter = speed_sq**-0.25  # S^(-1/4)
        q3 = quarter * quarter * quarter
        q5 = q3 * quarter * quarter
        q7, q9 = q5 * quarter * quarter, q5 * q3 * quarter
        q11 = q7 * q3 * quarter
        q15 = q11 * q3 * quarter
        bend, vary, peak = self.roots[:3]
        # d r = r_S dS + r_C dC (+ r_D dD + r_F dF for the variation), residual by residual
        by_s = [
            -1.25 * bend * cross * q9,
            vary * (8.25 * cross * dot * q15 - 1.75 * cross13 * q11),
            -2.75 * peak * cross * cross * q15,
        ]
        by_c = [bend * q5, -3.0 * vary * dot * q11, 2.0 * peak * cross * q11]
        if self.limit is not None:
            above = np.abs(cross) * q5 * quarter > self.limit  # |kappa| over the limit
            over = self.roots[3] * above
            by_s.append(-over * (1.25 * np.abs(cross) * q9 + 0.25 * self.limit * q3))
            by_c.append(over * np.sign(cross) * q5)
        s_, c_ = np.empty((len(by_s), a.size)), np.empty((len(by_c), a.size))  # (R', M)
        s_[:], c_[:] = by_s, by_c
        # dS = (2 x', 2 y', 0, ..), dC = (y'', -x'', -y', x', 0, 0), dD = (x'', y'', x', y', 0, 0),
        # dF = (y''', -x''', 0, 0, -y', x'): x and y of each order
        by_node = np.zeros((a.size, s_.shape[0], 2, 3))
        partial = by_node.transpose(1, 0, 2, 3)  # written residual by residual
        partial[:, :, 0, 0] = 2.0 * a * s_ + d * c_
        partial[:, :, 0, 1] = -b * c_
        partial[:, :, 1, 0] = 2.0 * b * s_ - c * c_
        partial[:, :, 1, 1] = a * c_
        by_d, by_f = -3.0 * vary * cross * q11, vary * q7  # the variation's
        partial[1, :, 0, 0] += c * by_d + f * by_f
        partial[1, :, 0, 1] += a * by_d
        partial[1, :, 0, 2] = -b * by_f
        partial[1, :, 1, 0] += d * by_d - e * by_f
        partial[1, :, 1, 1] += b * by_d
        partial[1, :, 1, 2] = a * by_f
        return by_node

    def _residuals(
        self, components: FloatArray, invariants: _Invariants | None = None
    ) -> FloatArray:
        """Bending, variation, peak, gauge (two) and limit residuals from ``[x', y', x'', y'',
        x''', y''']`` (and their :func:`_invariants`)."""
        x1, y1 = components[:2]
        weights, scale = self.curvature_nodes.weights, self.scale
        speed_sq, cross12, dot12, cross13 = invariants or _invariants(components)
        speed = np.sqrt(speed_sq)
        kappa = cross12 / (speed_sq * speed)  # Eq. 5
        kappa_ds = (cross13 * speed_sq - 3.0 * cross12 * dot12) / (speed_sq * speed_sq * speed_sq)
        root_ds = np.sqrt(self.norm * weights * speed)  # sqrt of each node's share of ds
        gauge = self.gauge * np.sqrt(weights)
        rows = np.empty((5 if self.limit is None else 6, x1.size))
        np.multiply(math.sqrt(scale) * root_ds, kappa, out=rows[0])
        np.multiply(math.sqrt(VARIATION * scale**3) * root_ds, kappa_ds, out=rows[1])
        np.multiply(math.sqrt(self.peak_factor) * root_ds * kappa, kappa, out=rows[2])
        np.multiply(gauge, x1, out=rows[3])
        np.multiply(gauge, y1, out=rows[4])
        if self.limit is not None:
            over = np.where(np.abs(kappa) > self.limit, np.abs(kappa) - self.limit, 0.0)
            np.multiply(math.sqrt(LIMIT * scale) * root_ds, over, out=rows[5])
        return rows

    def _measure(self, points: FloatArray, position: FloatArray | None = None) -> _Measured:
        """The clearance nodes' positions, the nodes that may be within the lookout, and
        their exact clearance within it (``inf`` beyond), nearest obstacle points and a
        lower bound of their clearance.

        A lower bound of a node's clearance where it was last measured, less how far it has
        moved since, bounds it from below (the clearance is 1-Lipschitz): only the nodes it
        does not hold beyond the lookout are measured (``position``: the nodes' positions,
        if known)."""
        if position is None:
            position = self.clearance_nodes.at(points)[0]
        moved = np.hypot(*(position - self.anchors).T)
        near = np.flatnonzero(self.anchor_clearance - moved <= self.lookout)
        distance, nearest, lower = self.nearby(position[near], self.offset + self.lookout)
        return position, near, distance, nearest, lower

    def _clearance(self, measured: _Measured) -> tuple[NDArray[np.intp], FloatArray, FloatArray]:
        """The clearance nodes where the barrier acts, ``sqrt(B ds / l) (m - d) / m`` there
        and its gradient in the node's position, from the measure of the curve
        (:meth:`_measure`); keeps the nodes within the lookout (``watched``), their clearance
        and direction away from obstacles, and where each node was measured."""
        position, near, distance, nearest, lower = measured
        self.anchors[near] = position[near]
        self.anchor_clearance[near] = lower - self.offset
        within = np.isfinite(distance)
        self.watched, self.closest = near[within], nearest[within]
        away = position[self.watched] - self.closest
        norm = np.maximum(np.hypot(away[:, 0], away[:, 1]), 1e-12)
        self.room, self.away = distance[within] - self.offset, away / norm[:, None]
        inside, barrier = self._barrier(self.watched, self.room)
        active = self.watched[inside]
        slope = (-self.barrier_root[active] / self.margin)[:, None] * self.away[inside]
        return active, barrier, slope

    def _barrier(
        self, nodes: NDArray[np.intp], room: FloatArray
    ) -> tuple[NDArray[np.intp], FloatArray]:
        """Where among clearance ``nodes`` of clearance ``room`` the barrier acts (places in
        ``nodes``), and ``sqrt(B ds / l) (m - d) / m`` there."""
        inside = np.flatnonzero(room < self.margin)
        return inside, self.barrier_root[nodes[inside]] * (self.margin - room[inside]) / self.margin


def _invariants(components: FloatArray) -> _Invariants:
    """``S = |P'|^2``, ``C = P' x P''``, ``D = P' . P''`` and ``F = P' x P'''`` at the
    nodes, from their :func:`_components`."""
    x1, y1, x2, y2, x3, y3 = components
    return x1 * x1 + y1 * y1, x1 * y2 - y1 * x2, x1 * x2 + y1 * y2, x1 * y3 - y1 * x3


def _components(derivatives: FloatArray) -> FloatArray:
    """The rows x', y', x'', y'', x''', y''' of a curve's ``(4, M, 2)`` derivatives at
    ``M`` nodes."""
    return derivatives[1:].transpose(0, 2, 1).reshape(6, -1)


def refine(
    encoding: Encoding,
    positions: FloatArray,
    grid: GridMap,
    scale: float,
    curvature_limit: float | None = None,
    deadline: float | None = None,
    iterations: int = MAX_ITERATIONS,
) -> Refinement:
    """Levenberg-Marquardt on :class:`SmoothnessEnergy` from ``positions``, within the
    encoding's bounds, for at most ``iterations`` steps (module docstring)."""
    energy = SmoothnessEnergy(encoding, grid, positions, scale, curvature_limit)
    # The boxes of the inner points are the swarm's search space, not the curve's: only the
    # end conditions' scalars keep theirs (a heading's ``a`` stays positive).
    lower, upper = np.full(positions.size, -np.inf), np.full(positions.size, np.inf)
    rows = encoding.layout.scalar_rows
    lower[rows], upper[rows] = encoding.bounds[rows, 0], encoding.bounds[rows, 1]
    current = np.clip(positions, lower, upper)
    best, normal, gradient = energy.evaluate(current)
    initial = best
    damping, taken = 1e-2, 0
    first_stage: FloatArray | None = None
    while taken < iterations and damping < 1e8:
        if deadline is not None and time.perf_counter() > deadline:
            break
        diagonal = normal.diagonal()
        floor = 1e-12 * max(float(diagonal.max()), 1.0)
        damped = normal.copy()
        damped.flat[:: normal.shape[0] + 1] += damping * np.maximum(diagonal, floor)
        step = -_solve(damped, gradient)
        # the Gauss-Newton model's decrease of E / 2 for the full step: converged when small
        # against E less the gauge's share (on long paths the gauge's floor G (L / L_0)^2
        # came to be most of E, and measured against the whole the refinement stopped while
        # the smoothness terms still fell 2 % a step)
        tolerance = FIRST_TOLERANCE if first_stage is None else TOLERANCE
        if -(gradient @ step + 0.5 * step @ normal @ step) <= tolerance * (
            best - energy.gauge_share
        ):
            if first_stage is not None:
                break
            # the second stage: weighed against the first one's curve
            first_stage = current
            energy.normalize(current, SECOND_GAUGE)
            best, normal, gradient = energy.evaluate(current)
            damping = 1e-2
            continue
        safe = energy.safe_step(step)
        # the cut-back bends the step: a fraction of it the model says cannot lower E is
        # not tried
        slope, curve = gradient @ safe, safe @ normal @ safe
        value = best
        for fraction in STEP_FRACTIONS:
            if fraction * (slope + 0.5 * fraction * curve) >= 0.0:
                continue
            trial = np.minimum(np.maximum(current + fraction * safe, lower), upper)
            value = energy.energy(trial, best)
            if value < best:
                break
        if value >= best:
            damping *= 8.0
            continue
        current = trial
        best, normal, gradient = energy.evaluate(current)
        damping = max(damping / 3.0, 1e-9) if fraction == 1.0 else damping * 2.0
        taken += 1
    return Refinement(current, initial, best, taken, first_stage)


def _solve(matrix: FloatArray, vector: FloatArray) -> FloatArray:
    """``matrix^-1 vector`` for a damped Gauss-Newton matrix: by Cholesky (it is positive
    definite), by LU should rounding make it not quite so."""
    # LAPACK's own routines: scipy.linalg's wrappers cost more than the factorisation of a
    # refinement's small matrix; the (symmetric) matrix's transpose is in LAPACK's order, so
    # factoring its lower triangle copies nothing
    factor, info = potrf(matrix.T, lower=True, clean=False)
    if info == 0:
        solution, info = potrs(factor, vector, lower=True)
        if info == 0:
            return np.asarray(solution, dtype=np.float64)
    return np.asarray(np.linalg.solve(matrix, vector), dtype=np.float64)
