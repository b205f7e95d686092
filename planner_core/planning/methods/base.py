"""What the attempt loop asks of a curve method, and what the methods share.

A value of ``curve.method`` is a :class:`PlanMethod`: it checks the settings it is asked to
meet (:meth:`PlanMethod.check`), says how large its search is (:meth:`PlanMethod.search_size`,
which the request's work limit counts) and which curve methods a plan runs in what order
(:meth:`PlanMethod.schedule`). A :class:`CurveMethod` is one curve family: it builds each
attempt's encoding, seeds its swarm, polishes its best and continues a previous curve
(:meth:`CurveMethod.resume`, ``docs/design.md``, "Poses and replanning").
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from planner_core.geometry.curves import FREE_ENDS, Curve, Encoding
from planner_core.geometry.ends import EndCondition
from planner_core.geometry.polyline import arc_lengths, length
from planner_core.maps.grid import GridMap
from planner_core.maps.route import Route
from planner_core.planning.cost import CostWeights
from planner_core.planning.search import Attempt
from planner_core.planning.settings import PlanSettings

__all__ = [
    "AttemptContext",
    "CurveMethod",
    "PlanMethod",
    "fixed_scalars",
    "map_bounds",
    "moved",
    "noisy_copies",
]

FloatArray = NDArray[np.float64]

FLOOR_CELLS = 0.25
BLEND_CELLS = 10.0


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
    control_point_count: int
    waypoints: int
    degree_step: int
    max_control_points: int
    max_pieces: int | None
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
        return length(self.route.polyline)

    @property
    def floor(self) -> float:
        """The least distance along a heading to the second control point: a quarter cell."""
        return FLOOR_CELLS * self.grid.cell_size

    @property
    def path(self) -> Route:
        """The route (fresh plans have one)."""
        assert self.route is not None
        return self.route


class PlanMethod(Protocol):
    """A value of ``curve.method``: the curve methods a plan runs and the checks it makes."""

    name: str
    follows_route: bool
    """Whether the curve's size is taken from the grid route (not known before the search)."""

    def curve_methods(self) -> tuple[CurveMethod, ...]:
        """The curve methods a plan of this method may run."""
        ...

    def check(self, settings: PlanSettings) -> None:
        """PlanningError naming the setting this method cannot meet (end conditions, sizes)."""
        ...

    def schedule(self, settings: PlanSettings, route: Route) -> list[tuple[CurveMethod, int]]:
        """The curve methods to try on ``route``, in order, with their number of attempts."""
        ...

    def search_size(self, settings: PlanSettings) -> int:
        """Samples times pieces its costliest attempt scores per particle (the work limit's
        ``search_samples x pieces``)."""
        ...

    def control_point_count(self, settings: PlanSettings) -> int | None:
        """The single curve's control points the request asks for, None where it has none."""
        ...

    def settles(self, method: CurveMethod, attempt: Attempt, context: AttemptContext) -> bool:
        """Whether an acceptable ``attempt`` of ``method`` ends the plan (else the schedule's
        next method is tried, and this curve kept in case none does better)."""
        ...


class CurveMethod(ABC):
    """One curve family's attempts: its encodings, seeds, polish and continuation."""

    name: str
    default_algorithm = "improved_pso"
    follows_route = False
    refines = True
    """Whether the smoothness refinement follows the swarm (planning/refine.py)."""
    lowers_peaks = False
    """Whether Eq. 10's peaks are lowered after the swarm (planning/peaks.py)."""
    default_bending = 0.0
    """``wb`` of the cost's bending term where the request leaves it unset (0: Eq. 10)."""
    default_curvature_variation = 0.0
    """``wv`` of the cost's curvature-variation term where the request leaves it unset."""

    def curve_methods(self) -> tuple[CurveMethod, ...]:
        return (self,)

    def cost_weights(self, weights: CostWeights) -> CostWeights:
        """``weights`` with the integral terms left unset given this method's defaults."""
        return weights.resolved(self.default_bending, self.default_curvature_variation)

    def check(self, settings: PlanSettings) -> None:
        """No setting beyond the common ones to check."""
        return None

    def schedule(self, settings: PlanSettings, route: Route) -> list[tuple[CurveMethod, int]]:
        return [(self, settings.max_attempts)]

    def control_point_count(self, settings: PlanSettings) -> int | None:
        return None

    def settles(self, method: CurveMethod, attempt: Attempt, context: AttemptContext) -> bool:
        """An acceptable curve is the plan's."""
        return True

    def swarm_size(self, settings: PlanSettings) -> int:
        """The particles of each attempt's swarm."""
        return settings.swarm_size

    def swarm_iterations(self, settings: PlanSettings) -> int:
        """The iterations of each attempt's swarm."""
        return settings.iterations

    def grid_fraction(self, settings: PlanSettings) -> float:
        """The share of each attempt's swarm seeded along the route."""
        return settings.grid_fraction

    def algorithm(self, settings: PlanSettings) -> str:
        """The algorithm this method's attempts use."""
        return settings.algorithm if settings.algorithm is not None else self.default_algorithm

    @abstractmethod
    def search_size(self, settings: PlanSettings) -> int: ...

    @abstractmethod
    def encoding(self, context: AttemptContext, attempt: int, previous: Attempt | None) -> Encoding:
        """Attempt ``attempt``'s encoding (``previous``: the last attempt's outcome)."""

    @abstractmethod
    def seeds(
        self,
        encoding: Encoding,
        context: AttemptContext,
        rng: np.random.Generator,
        swarm_size: int,
        grid_fraction: float,
        grid_noise: float,
    ) -> FloatArray | None:
        """Initial particles along the route (None: all random)."""

    @abstractmethod
    def search_samples(self, encoding: Encoding, context: AttemptContext) -> int:
        """Samples per curve of the search's cost."""

    def polish(
        self, encoding: Encoding, positions: FloatArray, cost: Callable[[FloatArray], FloatArray]
    ) -> FloatArray:
        """Nothing to polish: the swarm's best is the attempt's curve."""
        return positions

    @abstractmethod
    def resume(self, context: AttemptContext, tail: Curve) -> tuple[Encoding, FloatArray]:
        """The encoding that continues ``tail`` (a previous curve's remaining part) from
        ``context.start`` under ``context.ends``, and the particle of ``tail`` itself."""


def fixed_scalars(ends: tuple[EndCondition, EndCondition]) -> int:
    """How many inner control points the end conditions fix (a heading one, a curvature one)."""
    return sum((end.heading is not None) + (end.curvature is not None) for end in ends)


def map_bounds(context: AttemptContext, inner: int) -> FloatArray:
    """The map's extent plus ``bounds_margin`` (a quarter of its larger side by default)."""
    x_min, x_max, y_min, y_max = context.grid.extent
    margin = context.bounds_margin
    if margin is None:
        margin = 0.25 * max(x_max - x_min, y_max - y_min)
    lower = np.tile([x_min - margin, y_min - margin], inner)
    upper = np.tile([x_max + margin, y_max + margin], inner)
    return np.stack([lower, upper], axis=1)


def noisy_copies(
    centre: FloatArray, count: int, scale: FloatArray | float, rng: np.random.Generator
) -> FloatArray:
    """``count`` particles around ``centre``: the first exactly at it, the rest with noise."""
    noise = rng.normal(0.0, 1.0, (count, centre.size)) * scale
    noise[0] = 0.0
    return centre[None, :] + noise


def moved(points: FloatArray, context: AttemptContext) -> FloatArray:
    """A curve's control points with its ends moved to the plan's start and goal.

    Each end's offset is spread over the control points within ``BLEND_CELLS`` cells of it
    along the control polygon, with a raised-cosine falloff, so a robot a little off its
    path gets a gentle correction instead of a bend inside the first, possibly very short,
    knot span; with the robot on the path the offset, and the change, is nothing.
    """
    moved = np.array(points, dtype=np.float64)
    along = arc_lengths(moved)
    reach = min(BLEND_CELLS * context.grid.cell_size, 0.5 * float(along[-1]))
    for offset, distance in (
        (context.start - moved[0], along),
        (context.goal - moved[-1], along[-1] - along),
    ):
        weight = 0.5 * (1.0 + np.cos(np.pi * np.minimum(distance / max(reach, 1e-300), 1.0)))
        moved += weight[:, None] * offset
    moved[0], moved[-1] = context.start, context.goal
    return moved
