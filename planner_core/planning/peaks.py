"""The single curve's peaks lowered after the swarm: Eq. 10 in its epigraph form, solved
locally by SLSQP (``docs/design.md``, "The peaks").

Eq. 10 scores the largest ``|kappa|`` and ``|dkappa|``; where two samples share a peak the
cost has a kink, which a swarm (or a simplex) settles near but not on. With ``a`` and ``b``
standing for the two peaks' weighted costs the problem is smooth:

    minimise  w1 L(x) + a + b
    such that ck |kappa_i(x)| <= a,  cd |dkappa_i(x)| <= b,  d_i(x) >= margin

with ``ck`` and ``cd`` Eq. 10's weights of the two peaks (``a`` at most ``ck`` times the
curvature limit when one is set) and ``d_i`` the distance of sample ``i`` to the nearest
blocked cell or the map's edge. At the search's ``PEAK_SAMPLES`` samples: the curvature
rows are the largest ``|kappa|`` and ``|dkappa|`` of each ``WINDOW`` consecutive samples, the
clearance is held at the ``ROWS`` samples nearest an obstacle, each by the half-plane
through its nearest obstacle point facing it (chosen afresh each of the ``ROUNDS`` rounds).
Gradients are forward differences of one batched evaluation of the particle and its steps;
SLSQP works in cells and J per cell. A round's step (or ``BACKTRACK`` parts of it) is kept
only where the search's own cost at every sample (penalty included) is lower and the curve
changes its turning direction no more often; the exact verdict then judges it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from planner_core.geometry.bezier import curvature, curvature_derivative
from planner_core.geometry.curves import Encoding, SampledCurve
from planner_core.geometry.smoothness import SIGN_TURN, sign_changes
from planner_core.maps.clearance import nearest_obstacles
from planner_core.maps.grid import GridMap
from planner_core.optimize import OptimizeResult
from planner_core.planning.cost import CostWeights

__all__ = [
    "PEAK_ITERATIONS",
    "PEAK_SAMPLES",
    "PEAK_STARTS",
    "ROUNDS",
    "ROWS",
    "lower_peaks",
    "lowered",
    "polish_starts",
]

FloatArray = NDArray[np.float64]

PEAK_SAMPLES = 256
ROWS = 24
ROUNDS = 2
PEAK_ITERATIONS = 6
WINDOW = 8
END_LOBE_TURN = np.radians(15.0)
STRAIGHTEN_COST = 0.05
PEAK_STARTS = 2
START_SPACING_CELLS = 1.0
REACH_CELLS = 4.0
SLACK_CELLS = 1e-3
STEP = 1e-6
FTOL = 1e-6
BACKTRACK = np.array([1.0, 0.5, 0.25])
_INWARD = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])


@dataclass(frozen=True)
class _Terms:
    """A curve's length and, at the chosen samples, its weighted ``|kappa|`` and
    ``|dkappa|`` and clearance, with their gradients in the particle (``(rows, n)``)."""

    length: float
    kappa: FloatArray
    dkappa: FloatArray
    clearance: FloatArray
    straight: FloatArray
    d_length: FloatArray
    d_kappa: FloatArray
    d_dkappa: FloatArray
    d_clearance: FloatArray
    d_straight: FloatArray


class _Epigraph:
    """The terms of the epigraph problem at particles, each particle evaluated once."""

    def __init__(
        self, encoding: Encoding, grid: GridMap, margin: float, derivative: str, peaks: FloatArray
    ) -> None:
        self.encoding = encoding
        self.grid = grid
        self.margin = margin
        self.derivative = derivative
        self.peaks = peaks
        self.curve = encoding.sampled(PEAK_SAMPLES)
        self.reach = margin + REACH_CELLS * grid.cell_size
        self.near = np.arange(0)
        self.normal = np.zeros((0, 2))
        self.offset = np.zeros(0)
        self.lobe = np.arange(0)
        self.lobe_sign = np.zeros(0)
        self._at: FloatArray | None = None
        self._terms: _Terms | None = None

    def select(self, x: FloatArray) -> None:
        """Constrain the clearance at the ``ROWS`` samples of ``x`` nearest an obstacle, each
        by the half-plane through its nearest obstacle point facing it (the distance to that
        point is at least the distance to the half-plane, so the constraint is safe)."""
        points = self.curve.matrix[: self.curve.samples] @ self.encoding.control_points(x)
        clearance, normal = self._clearance(points)
        self.near = np.argsort(clearance)[:ROWS]
        self.normal = normal[self.near]
        self.offset = clearance[self.near] - np.sum(self.normal * points[self.near], axis=1)
        self.lobe, self.lobe_sign = _end_lobes(self.curve, self.encoding, x)
        self._at = None

    def terms(self, x: FloatArray) -> _Terms:
        """The :class:`_Terms` of particle ``x`` with their gradients (forward differences,
        all in one batch: SLSQP asks for the gradients at nearly every point it evaluates)."""
        cached = self._terms
        if cached is not None and self._at is not None and np.array_equal(x, self._at):
            return cached
        steps = STEP * np.maximum(self.grid.cell_size, np.abs(x))
        particles = np.vstack([x, x + np.diag(steps)])
        points = self.encoding.control_points(particles)
        m = self.curve.samples
        count = len(points)
        d = (self.curve.matrix @ points.transpose(1, 0, 2).reshape(-1, 2 * count)).reshape(
            4, m, count, 2
        )
        p0, p1, p2, p3 = (d[order].transpose(1, 0, 2) for order in range(4))
        rate = np.hypot(p1[..., 0], p1[..., 1])
        length = rate @ self.curve.weights
        signed = curvature(p1, p2)  # Eq. 5
        kappa = np.abs(signed)
        straight = self.peaks[0] * self.lobe_sign * signed[:, self.lobe]
        dkappa = np.abs(curvature_derivative(p1, p2, p3))
        if self.derivative == "ds":
            dkappa = dkappa / rate
        kappa, dkappa = self.peaks[0] * kappa, self.peaks[1] * dkappa
        near, steepest = self.near, [_window_peaks(kappa[0]), _window_peaks(dkappa[0])]
        clearance = np.sum(self.normal * p0[0, near], axis=1) + self.offset
        moved = (p0[1:, near] - p0[0, near]) / steps[:, None, None]  # dP_i / dx_j

        def slope(values: FloatArray, pick: NDArray[np.intp]) -> FloatArray:
            return ((values[1:, pick] - values[0, pick]) / steps[:, None]).T

        self._at = x.copy()
        self._terms = _Terms(
            length=float(length[0]),
            kappa=kappa[0, steepest[0]],
            dkappa=dkappa[0, steepest[1]],
            clearance=clearance,
            straight=straight[0],
            d_length=(length[1:] - length[0]) / steps,
            d_kappa=slope(kappa, steepest[0]),
            d_dkappa=slope(dkappa, steepest[1]),
            d_clearance=np.einsum("sc,jsc->sj", self.normal, moved),
            d_straight=((straight[1:] - straight[0]) / steps[:, None]).T,
        )
        return self._terms

    def rows_at(self, z: FloatArray) -> FloatArray:
        """The constraints at ``z = (x, a, b)``, each >= 0 where it holds."""
        n = z.size - 2
        terms = self.terms(z[:n])
        return np.concatenate(
            [
                z[n] - terms.kappa,
                z[n + 1] - terms.dkappa,
                terms.clearance - self.margin,
                terms.straight,
            ]
        )

    def jacobian_at(self, z: FloatArray) -> FloatArray:
        """The constraints' Jacobian at ``z``."""
        terms = self.terms(z[: z.size - 2])
        rows = [terms.d_kappa.shape[0], terms.d_dkappa.shape[0]]
        slopes = np.vstack([-terms.d_kappa, -terms.d_dkappa, terms.d_clearance, terms.d_straight])
        ends = np.zeros((slopes.shape[0], 2))
        ends[: rows[0], 0] = 1.0
        ends[rows[0] : rows[0] + rows[1], 1] = 1.0
        return np.hstack([slopes, ends])

    def _clearance(self, points: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Each point's distance to the nearest blocked cell or the map's edge (capped at
        ``reach``) and that distance's gradient (a unit vector, 0 beyond the cap)."""
        distance, closest = nearest_obstacles(self.grid, points, self.reach)
        with np.errstate(invalid="ignore", divide="ignore"):
            normal = (points - closest) / distance[:, None]
        normal[~np.isfinite(distance) | (distance == 0.0)] = 0.0
        x_min, x_max, y_min, y_max = self.grid.extent
        edges = np.stack(
            [points[:, 0] - x_min, x_max - points[:, 0], points[:, 1] - y_min, y_max - points[:, 1]]
        )
        side = np.argmin(edges, axis=0)
        edge = edges[side, np.arange(points.shape[0])]
        nearer = edge < distance
        distance = np.where(nearer, edge, distance)
        normal[nearer] = _INWARD[side[nearer]]
        normal[distance >= self.reach] = 0.0
        return np.minimum(distance, self.reach), normal


def _window_peaks(values: FloatArray) -> NDArray[np.intp]:
    """The index of the largest of each ``WINDOW`` consecutive values."""
    windows = values.reshape(-1, WINDOW)
    return np.arange(windows.shape[0]) * WINDOW + np.argmax(windows, axis=1)


def _speed_and_curvature(
    curve: SampledCurve, encoding: Encoding, positions: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``|P'(t)|`` and the signed curvature (Eq. 5) of the particle's curve at ``curve``'s
    samples."""
    m = curve.samples
    first, second = np.split(curve.matrix[m : 3 * m] @ encoding.control_points(positions), 2)
    return np.hypot(first[:, 0], first[:, 1]), curvature(first, second)


def _end_lobes(
    curve: SampledCurve, encoding: Encoding, positions: FloatArray
) -> tuple[NDArray[np.int64], FloatArray]:
    """The samples of the curve's first and last lobe (a stretch of one turning direction)
    where it turns by enough to count (``SIGN_TURN``) but less than ``END_LOBE_TURN`` and
    the lobe next to it, with the sign of that neighbour: a wiggle off the start or the goal
    that Eq. 10 does not see."""
    m = curve.samples
    speed, kappa = _speed_and_curvature(curve, encoding, positions)
    turn = 0.5 * (kappa[1:] * speed[1:] + kappa[:-1] * speed[:-1]) * np.diff(curve.t)
    sign = np.sign(kappa)
    starts = np.flatnonzero(np.concatenate([[True], sign[1:] != sign[:-1]]))
    if starts.size < 3:
        return np.arange(0), np.zeros(0)
    lobes = np.add.reduceat(np.append(turn, 0.0), starts)
    picked: list[NDArray[np.int64]] = []
    signs: list[FloatArray] = []
    for lobe, neighbour, span in (
        (0, 1, np.arange(starts[0], starts[1])),
        (-1, -2, np.arange(starts[-1], m)),
    ):
        if SIGN_TURN <= abs(lobes[lobe]) < min(END_LOBE_TURN, abs(lobes[neighbour])):
            picked.append(span)
            signs.append(np.full(span.size, np.sign(lobes[neighbour])))
    if not picked:
        return np.arange(0), np.zeros(0)
    return np.concatenate(picked), np.concatenate(signs)


def _turns(curve: SampledCurve, encoding: Encoding, positions: FloatArray) -> int:
    """How often the particle's curve changes its turning direction (at ``curve``'s samples)."""
    speed, kappa = _speed_and_curvature(curve, encoding, positions)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(curve.t))])
    return sign_changes(s, kappa)


def lower_peaks(
    encoding: Encoding,
    positions: FloatArray,
    grid: GridMap,
    weights: CostWeights,
    margin: float,
    derivative: str,
    curvature_limit: float | None,
    cost: Callable[[FloatArray], FloatArray],
    iterations: int,
) -> FloatArray:
    """``positions`` with Eq. 10's peaks, length and clearance traded by SLSQP on the
    epigraph form (module docstring), at most ``iterations`` iterations a round;
    ``positions`` unchanged unless the result lowers ``cost``."""
    scale = weights.scale_for(grid)
    peaks = np.array(
        [
            weights.curvature * scale**2,
            weights.curvature_derivative * scale ** (3 if derivative == "ds" else 2),
        ]
    )
    # the search's test, in float32, may call a sample exactly at the margin bad
    margin = margin + SLACK_CELLS * grid.cell_size
    epigraph = _Epigraph(encoding, grid, margin, derivative, peaks)
    top = None if curvature_limit is None else peaks[0] * curvature_limit
    bounds = [*map(tuple, encoding.bounds), (0.0, top), (0.0, None)]
    n, unit = positions.size, grid.cell_size
    x = positions
    turns = _turns(epigraph.curve, encoding, x)
    for _ in range(ROUNDS):
        epigraph.select(x)
        terms = epigraph.terms(x)
        start = np.concatenate([x, [terms.kappa.max(), terms.dkappa.max()]])
        if top is not None:
            start[n] = min(start[n], top)
        # SLSQP's own steps and tolerances are in cells and J per cell: the same plan on
        # the same map in another unit is the same (a power of two apart, bit for bit)
        solved = minimize(
            lambda w: weights.length * epigraph.terms(w[:n] * unit).length / unit + w[n] + w[n + 1],
            start / unit,
            jac=lambda w: np.concatenate(
                [weights.length * epigraph.terms(w[:n] * unit).d_length, [1, 1]]
            ),
            method="SLSQP",
            bounds=[(low / unit, None if high is None else high / unit) for low, high in bounds],
            constraints=[
                {
                    "type": "ineq",
                    "fun": lambda w: epigraph.rows_at(w * unit) / unit,
                    "jac": lambda w: epigraph.jacobian_at(w * unit),
                }
            ],
            options={"maxiter": iterations, "ftol": FTOL},
        )
        proposal = np.clip(solved.x[:n] * unit, encoding.bounds[:, 0], encoding.bounds[:, 1])
        if not np.all(np.isfinite(proposal)):
            break
        # the step, or part of it where the whole one adds a turn (a lobe where the
        # flattened curvature crosses zero) or raises the search's cost; one that takes a
        # turn out may cost up to STRAIGHTEN_COST more
        trials = x + BACKTRACK[:, None] * (proposal - x)
        scores = cost(np.vstack([x, trials]))
        kept = None
        for trial, score in zip(trials, scores[1:], strict=True):
            if score >= (1.0 + STRAIGHTEN_COST) * scores[0]:
                continue
            trial_turns = _turns(epigraph.curve, encoding, trial)
            if trial_turns < turns or (trial_turns == turns and score < scores[0]):
                kept, turns = trial, trial_turns
                break
        if kept is None:
            break
        x = kept
    return x


def polish_starts(first: FloatArray, result: OptimizeResult, spacing: float) -> FloatArray:
    """Where to lower the peaks from: ``first`` (the swarm's best, polished), then the best
    personal bests that lie more than ``spacing`` from every start before them in some
    coordinate (another basin of Eq. 10, which the swarm had not given up yet),
    ``PEAK_STARTS`` at most."""
    starts = [first]
    if result.personal_bests is None or result.personal_best_costs is None:
        return np.array(starts)
    candidates = result.personal_bests[np.argsort(result.personal_best_costs, kind="stable")]
    # a candidate near a start stays near it as starts are added: each pass drops those
    while len(starts) < PEAK_STARTS:
        candidates = candidates[np.max(np.abs(candidates - starts[-1]), axis=1) > spacing]
        if candidates.shape[0] == 0:
            break
        starts.append(candidates[0])
    return np.array(starts)


def lowered(
    encoding: Encoding,
    starts: FloatArray,
    grid: GridMap,
    weights: CostWeights,
    margin: float,
    derivative: str,
    curvature_limit: float | None,
    cost: Callable[[FloatArray], FloatArray],
    iterations: int,
) -> list[FloatArray]:
    """Each of ``starts`` lowered (:func:`lower_peaks`), the curves that change their turning
    direction least often first and, among them, those of the lowest ``cost``."""
    curves = [
        lower_peaks(
            encoding,
            start,
            grid,
            weights,
            margin,
            derivative,
            curvature_limit,
            cost,
            iterations,
        )
        for start in starts
    ]
    curve = encoding.sampled(PEAK_SAMPLES)
    turns = [_turns(curve, encoding, particle) for particle in curves]
    scores = cost(np.array(curves))
    order = sorted(range(len(curves)), key=lambda i: (turns[i], float(scores[i])))
    return [curves[i] for i in order]
