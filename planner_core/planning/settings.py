"""Every setting of a plan, its errors, and the checks of their ranges."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from planner_core.geometry.curves import (
    Curve,
)
from planner_core.geometry.ends import EndCondition
from planner_core.maps.grid import GridMap
from planner_core.planning.cost import CostWeights

__all__ = ["MethodName", "NoPathError", "PlanSettings", "PlanningError"]

FloatArray = NDArray[np.float64]
MethodName = Literal["auto", "bezier", "composite", "cubic_segments"]

ROUTE_MARGIN_CELLS = 2.0


class PlanningError(ValueError):
    """A request that cannot be planned, with the field at fault in ``field``."""

    def __init__(self, message: str, field: str) -> None:
        super().__init__(message)
        self.field = field


class NoPathError(PlanningError):
    """No chain of free cells joins the start to the goal, so no feasible path exists."""


@dataclass(frozen=True)
class PlanSettings:
    """Every setting of a plan; the defaults are the paper's where it gives one.

    Attributes:
        method: ``"auto"``, ``"bezier"`` (the paper's single curve), ``"composite"`` (C4
            quintic pieces) or ``"cubic_segments"`` (the paper's comparison method [26]).
        control_point_count: n + 1 of the single Bezier curve's first attempt (paper: 7).
        waypoints: way points of the cubic-segments method.
        max_pieces: most quintic pieces of a composite curve; None: 64, doubled (to at most
            512) each time a polygon or curve that cap widened collides.
        swarm_size, iterations: S and kmax (paper: 50 and 100; the single Bezier curve runs 2S
            particles for 40 % of kmax where its peaks are lowered after the swarm, see
            ``refine_iterations``, or S for 80 % where 40 % is under 30 iterations; the
            composite curve 70 % of kmax where it is refined after the swarm).
        algorithm: registry name; None means ``improved_pso`` (``mdpso`` for cubic segments).
        algorithm_options: overrides of the algorithm's default options.
        weights: Eq. 10 weights, the penalty ratio, the length scale (paper: 1, 10000, 1000,
            30; the length scale ``cell_size / 10``) and the integral smoothness terms' weights
            (None: the curve method's default; 0 in paper mode, so J is Eq. 10 exactly).
        samples: samples of the returned path and profiles; None: 1001, or one per half cell
            of path where that is more.
        search_samples: samples per curve during the search; None: the method's choice (256
            for the single curve, 1001 in paper mode, about one per 1.5 cells of route for
            the composite curve).
        search_precision: float32 (``"single"``, about 1.7x faster) or float64 arithmetic in
            the search's cost; the returned cost and every check are always float64.
        clearance: margin (map units) the search keeps from obstacles and the map edge; None
            means 5 % of the cell size (0.5 units on ``paper_fig3``).
        curvature_derivative: ``"dt"`` or ``"ds"`` in the cost (``docs/design.md``).
        bounds_margin: how far beyond the map edges the free points of the single curve and
            the segments may go; None means a quarter of the map's larger side.
        route_margin: how far from obstacles the grid route keeps where it can; None means
            the robot radius, at least 2 cells.
        initialization: ``"grid_path"`` (part of the swarm along the route) or ``"random"``.
        grid_fraction: share of the swarm seeded along the route (a fifth of it for the
            single Bezier curve's wider swarm).
        grid_noise: standard deviation of the seeding noise, in cells (composite curve: in
            quarters of each control point's box).
        max_attempts: attempts in all (1 = no restarts).
        degree_step: control points added at each restart of the single curve.
        penalty_growth: each restart multiplies the penalty ratio by this, so a swarm that
            settled in an infeasible minimum meets a steeper penalty next time (1 = constant).
        max_control_points: cap on the control points of a single curve.
        initial_control_points: a warm start (e.g. the previous plan), fitted to each
            attempt's curve with the new endpoints, seeding a quarter of the swarm.
        curvature_limit: optional limit on max |kappa| (1 / minimum turning radius): the search
            is steered below it and the result says whether it holds.
        inflation_radius: robot radius; cells within it of an obstacle are blocked.
        time_budget_s: stop with the best curve so far after this many seconds.
        seed: seeds every random stream (None: fresh entropy, echoed in the result).
        tolerance: how deep (map units) the exact check lets a curve touch a blocked cell.
        start_heading, goal_heading: the path's heading at the start and the goal (radians,
            counter-clockwise from +x, ROS yaw); None leaves it free.
        start_curvature, goal_curvature: its signed curvature there (1 / map unit; needs
            the heading); the cubic segments are straight at both ends, so only 0 there.
        warm_start: a previous curve to continue (``replan``): its part from the point
            nearest ``start`` to its end seeds the plan; its method is the plan's.
        replan_iterations: iterations of the swarm that repairs a continued curve where
            its remaining part, moved to the new start, collides.
        refine_iterations: most steps of the deterministic refinement of each attempt's best
            curve (:mod:`planner_core.planning.refine`); 0 leaves the swarm's curve as it is,
            and also switches off the single Bezier curve's lowering of Eq. 10's peaks
            (:mod:`planner_core.planning.peaks`), before which its swarm runs twice
            ``swarm_size`` for 40 % of ``iterations``.
        path_resolution: arc length between the result's poses (None: the map's cell size).
        frame_id: the frame the result's coordinates are in (the ROS output's header).
    """

    method: MethodName = "auto"
    control_point_count: int = 7
    waypoints: int = 5
    max_pieces: int | None = None
    swarm_size: int = 50
    iterations: int = 100
    algorithm: str | None = None
    algorithm_options: dict[str, Any] = field(default_factory=dict)
    weights: CostWeights = field(default_factory=CostWeights)
    samples: int | None = None
    search_samples: int | None = None
    search_precision: Literal["single", "double"] = "single"
    clearance: float | None = None
    curvature_derivative: Literal["dt", "ds"] = "dt"
    bounds_margin: float | None = None
    route_margin: float | None = None
    initialization: Literal["grid_path", "random"] = "grid_path"
    grid_fraction: float = 0.5
    grid_noise: float = 0.5
    max_attempts: int = 4
    degree_step: int = 2
    penalty_growth: float = 3.0
    max_control_points: int = 25
    initial_control_points: tuple[tuple[float, float], ...] | None = None
    curvature_limit: float | None = None
    inflation_radius: float = 0.0
    time_budget_s: float | None = None
    seed: int | None = None
    tolerance: float = 1e-6
    start_heading: float | None = None
    start_curvature: float | None = None
    goal_heading: float | None = None
    goal_curvature: float | None = None
    warm_start: Curve | None = None
    replan_iterations: int = 20
    refine_iterations: int = 30
    path_resolution: float | None = None
    frame_id: str = "map"

    @classmethod
    def paper(cls, **overrides: Any) -> PlanSettings:
        """The paper's exact method: one Bezier curve, random start, one attempt, no margin,
        1001 samples, the weights in map units."""
        base = cls(
            method="bezier",
            weights=CostWeights(length_scale=1.0, bending=0.0, curvature_variation=0.0),
            initialization="random",
            max_attempts=1,
            clearance=0.0,
            search_samples=1001,
            search_precision="double",
            bounds_margin=0.0,
            refine_iterations=0,
        )
        return replace(base, **overrides)

    def clearance_for(self, grid: GridMap) -> float:
        """The search margin on ``grid`` (the default scales with the cell size)."""
        return 0.05 * grid.cell_size if self.clearance is None else float(self.clearance)

    def route_margin_for(self, grid: GridMap) -> float:
        """How far the grid route keeps from obstacles where it can (map units)."""
        if self.route_margin is None:
            return max(ROUTE_MARGIN_CELLS * grid.cell_size, self.inflation_radius)
        return float(self.route_margin)

    @property
    def ends(self) -> tuple[EndCondition, EndCondition]:
        """The start and goal conditions."""
        return (
            EndCondition(self.start_heading, self.start_curvature),
            EndCondition(self.goal_heading, self.goal_curvature),
        )

    def resolution_for(self, grid: GridMap) -> float:
        """Arc length between the result's poses on ``grid``."""
        return grid.cell_size if self.path_resolution is None else float(self.path_resolution)
