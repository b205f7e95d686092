"""A plan's result: the returned curve with its profiles, cost, verdict and messages."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from planner_core.geometry.curves import (
    Curve,
    Encoding,
    joint_jumps,
)
from planner_core.geometry.poses import along_arc_length
from planner_core.geometry.smoothness import Smoothness, smoothness
from planner_core.maps.clearance import DiscField
from planner_core.maps.curve_check import CurveCheck
from planner_core.maps.grid import GridMap
from planner_core.planning.cost import PathCost
from planner_core.planning.methods import CURVE_METHODS, AttemptContext
from planner_core.planning.search import Attempt
from planner_core.planning.settings import PlanSettings

__all__ = ["AttemptReport", "PlanResult", "PlanStatus", "assemble"]

FloatArray = NDArray[np.float64]
PlanStatus = Literal["succeeded", "infeasible", "stopped", "time_budget_exhausted"]

MAX_OUTPUT_SAMPLES = 100_001
AHEAD_CELLS = 10.0
ENDS = ("start", "goal")


@dataclass(frozen=True)
class AttemptReport:
    """One optimiser run of a plan; ``cost`` is its best search cost, with its own penalty.

    ``control_point_count`` is K of the attempt's curve (the way points plus the ends for cubic
    segments), ``pieces`` its Bezier pieces; ``continued``: the run refined a previous
    curve's remaining part (``warm_start``).
    """

    method: str
    control_point_count: int
    pieces: int
    penalty_ratio: float
    cost: float
    feasible: bool
    iterations: int
    status: str
    elapsed_s: float
    continued: bool = False


@dataclass(frozen=True)
class PlanResult:
    """A planned path with its profiles, cost, verdict and provenance.

    The path arrays are aligned: ``t`` (curve parameter in [0, 1]), ``x``, ``y``, ``s`` (arc
    length), ``heading`` (radians), ``curvature`` (signed, 1/unit), ``curvature_derivative``
    (d kappa / dt) and ``curvature_derivative_ds`` (d kappa / ds). ``cost`` is J of Eq. 10 for
    the returned curve at ``samples`` samples, its penalty by Definition 1 (no margin);
    ``history`` is the best search cost (margin included) per iteration of the chosen attempt.
    ``feasible`` is the exact verdict; ``min_clearance`` is the distance to the nearest
    blocked cell of the map as given (before inflation). ``method`` is the curve used (for
    ``auto``: the single curve or the composite one); ``segments`` are the Bezier pieces of a
    composite curve or of cubic segments, ``knots`` the composite curve's knot vector, and
    the joint jumps say how much curvature and ``d kappa / ds`` jump where pieces meet.
    ``grid_length`` is the length of the 8-connected grid route between cell centres (0,
    with an empty ``grid_path``, for a continued curve, which needs no route). ``poses`` are
    ``(x, y, yaw)`` every ``path_resolution`` of arc length and at the goal, in ``frame_id``;
    ``continued`` says the curve continues ``warm_start`` (no fresh plan was needed).
    ``reversals`` are the parameters where a curve with end conditions turns back on itself
    (a cusp); such a curve is ``infeasible`` even when collision-free. ``smoothness`` holds
    the returned path's bending energy, total variation of curvature, curvature sign changes
    and peaks, measured on its profile (:mod:`planner_core.geometry.smoothness`).
    """

    control_points: FloatArray
    t: FloatArray
    x: FloatArray
    y: FloatArray
    s: FloatArray
    heading: FloatArray
    curvature: FloatArray
    curvature_derivative: FloatArray
    curvature_derivative_ds: FloatArray
    cost: dict[str, float]
    feasible: bool
    violations: list[tuple[float, float, int]]
    min_clearance: float
    max_curvature: float
    within_curvature_limit: bool
    history: FloatArray
    seed: int
    algorithm: str
    method: str
    requested_method: str
    poses: FloatArray
    path_resolution: float
    frame_id: str
    continued: bool
    reversals: list[float]
    iterations: int
    status: PlanStatus
    message: str
    elapsed_s: float
    attempts: list[AttemptReport]
    grid_path: list[int]
    grid_length: float
    smoothness: Smoothness
    segments: FloatArray | None = None
    knots: FloatArray | None = None
    joint_curvature_jumps: FloatArray | None = None
    joint_curvature_derivative_jumps: FloatArray | None = None

    @property
    def curve(self) -> Curve:
        """The returned curve as data (what :func:`replan` continues)."""
        return Curve.of(self.method, self.control_points, self.knots)


def assemble(
    grid: GridMap,
    planning_grid: GridMap,
    outcome: Attempt,
    settings: PlanSettings,
    context: AttemptContext,
    reports: list[AttemptReport],
    seed: int,
    started: float,
    stop_reason: PlanStatus | None,
) -> PlanResult:
    encoding, result, verdict = outcome.encoding, outcome.result, outcome.verdict
    check, profile, within, reversals = (
        verdict.check,
        verdict.profile,
        verdict.within,
        verdict.reversals,
    )
    points = encoding.control_points(outcome.positions)
    final_cost = PathCost(
        planning_grid,
        encoding.sampled(verdict.samples),
        CURVE_METHODS[encoding.method].cost_weights(settings.weights),
        0.0,
        settings.curvature_derivative,
        obstacles=None if grid is planning_grid else DiscField(grid, planning_grid.radius),
    )
    breakdown = final_cost.breakdown(points)
    cost = {
        name: float(getattr(breakdown, name))
        for name in (
            "total",
            "length",
            "max_curvature",
            "max_curvature_derivative",
            "weighted_length",
            "weighted_curvature",
            "weighted_curvature_derivative",
            "weighted_bending",
            "weighted_curvature_variation",
            "penalty",
            "infeasible_length",
        )
    }
    cost["infeasible_samples"] = int(breakdown.infeasible_samples)
    max_kappa = float(np.max(np.abs(profile.curvature)))
    # the exact check measured it on the map as given (a planning grid inflated from ``grid``
    # is checked as a disc on ``grid``), along a polyline within 1 % of a cell of the curve
    min_clearance = check.min_clearance if check.feasible else 0.0
    status: PlanStatus = stop_reason or ("succeeded" if verdict.acceptable else "infeasible")
    pieces = encoding.segments(points)
    jumps = (None, None) if pieces is None else joint_jumps(pieces)
    notes = list(context.notes)
    continued = any(report.continued for report in reports) and context.route is None
    if continued:
        notes.insert(0, "continues the previous curve from the point nearest the start")
    if outcome.fallback:
        notes.append("the optimised curve collided or turned back, so the seeded curve is returned")
    if not check.feasible:
        notes.extend(_end_reasons(planning_grid, encoding, check, settings))
    elif reversals:
        notes.append(reversal_reason(encoding, reversals, settings))
    resolution = settings.resolution_for(planning_grid)
    return PlanResult(
        control_points=points,
        t=profile.t,
        x=profile.points[:, 0].copy(),
        y=profile.points[:, 1].copy(),
        s=profile.s,
        heading=profile.heading,
        curvature=profile.curvature,
        curvature_derivative=profile.curvature_derivative,
        curvature_derivative_ds=profile.curvature_derivative_ds,
        cost=cost,
        feasible=check.feasible,
        violations=check.violations,
        min_clearance=min_clearance,
        max_curvature=max_kappa,
        within_curvature_limit=within,
        history=result.history,
        seed=seed,
        algorithm=result.algorithm,
        method=encoding.method,
        requested_method=settings.method,
        poses=_poses(encoding.pieces(points), points, resolution),
        path_resolution=resolution,
        frame_id=settings.frame_id,
        continued=continued,
        iterations=result.nit,
        status=status,
        message=_message(status, check, within, settings, reports, notes),
        reversals=reversals,
        elapsed_s=time.perf_counter() - started,
        attempts=reports,
        grid_path=[] if context.route is None else context.route.cells,
        grid_length=0.0 if context.route is None else context.route.grid_length,
        smoothness=smoothness(profile.s, profile.curvature, profile.curvature_derivative_ds),
        segments=pieces,
        knots=encoding.knots,
        joint_curvature_jumps=jumps[0],
        joint_curvature_derivative_jumps=jumps[1],
    )


def _poses(pieces: FloatArray, control_points: FloatArray, spacing: float) -> FloatArray:
    """The poses every ``spacing``, the first and last exactly at the curve's ends (its end
    control points; a composite curve's pieces hold them only to rounding)."""
    poses = along_arc_length(pieces, spacing)
    poses[0, :2], poses[-1, :2] = control_points[0], control_points[-1]
    return poses


def _end_reasons(
    grid: GridMap, encoding: Encoding, check: CurveCheck, settings: PlanSettings
) -> list[str]:
    """Why a curve that meets its end conditions collides, for each end it collides near.

    A collision at ``t`` below the start's reach (above the goal's, see
    :meth:`~planner_core.geometry.curves.Encoding.reach`) lies where the end's fixed control points
    hold the curve; the note names the condition and how far the planning grid stays free
    along the heading from that end (``AHEAD_CELLS`` cells are looked at).
    """
    reach = encoding.reach()
    reasons = []
    for index, (end, condition) in enumerate(zip(ENDS, settings.ends, strict=True)):
        if condition.heading is None:
            continue
        near = [v for v in check.violations if (v[0] < reach[0] if index == 0 else v[1] > reach[1])]
        what = f"{end} heading {condition.heading:.6g} rad"
        if condition.curvature is not None:
            what += f" and curvature {condition.curvature:.6g}"
        if not near:
            reasons.append(f"the {what} is held")
            continue
        sign = 1.0 if index == 0 else -1.0
        origin = encoding.start if index == 0 else encoding.goal
        direction = sign * np.array([math.cos(condition.heading), math.sin(condition.heading)])
        step = grid.cell_size / 8
        distance = np.arange(1, round(8 * AHEAD_CELLS) + 1) * step
        free = grid.points_feasible(origin + distance[:, None] * direction)
        verb = "leaves the start" if index == 0 else "reaches the goal"
        text = (
            f"it collides where the {what} holds the curve "
            f"(t {'<' if index == 0 else '>'} {reach[index]:.3f}): no collision-free curve "
            f"that {verb} that way was found"
        )
        if not free.all():
            blocked = float(distance[int(np.argmin(free))])
            side = "ahead of the start" if index == 0 else "before the goal"
            text += (
                f"; the planning grid (the map inflated by the robot radius) is blocked "
                f"within {blocked:.4g} {side} along that heading"
            )
        reasons.append(text)
    return reasons


def reversal_reason(encoding: Encoding, reversals: list[float], settings: PlanSettings) -> str:
    """Why a collision-free curve that meets its end conditions is refused: it turns back."""
    reach = encoding.reach()
    ends = [
        f"the {name} heading {condition.heading:.6g} rad"
        for index, (name, condition) in enumerate(zip(ENDS, settings.ends, strict=True))
        if condition.heading is not None
        and any((t < reach[0]) if index == 0 else (t > reach[1]) for t in reversals)
    ]
    held = " and ".join(ends) or "the end conditions"
    where = ", ".join(f"{t:.4f}" for t in reversals[:5])
    return (
        f"the curve turns back on itself at t {where} (a cusp, where the robot would stop and "
        f"turn on the spot): no collision-free curve was found that meets {held} and keeps "
        "moving forward"
    )


def _message(
    status: PlanStatus,
    check: CurveCheck,
    within: bool,
    settings: PlanSettings,
    reports: list[AttemptReport],
    notes: list[str],
) -> str:
    tried = ", ".join(
        f"{r.method} {r.control_point_count} points: {'feasible' if r.feasible else 'infeasible'}"
        for r in reports
    )
    extra = "".join(f"; {note}" for note in notes)
    if status == "succeeded":
        return f"feasible path found ({tried}){extra}"
    if status == "stopped":
        return f"stopped on request ({tried}){extra}"
    if status == "time_budget_exhausted":
        verdict = "feasible" if check.feasible else "not feasible"
        return (
            f"time budget of {settings.time_budget_s} s used up; best curve is {verdict} "
            f"({tried}){extra}"
        )
    if not check.feasible:
        where = "; ".join(
            f"t {a:.3f}-{b:.3f} {'map edge' if cell < 0 else f'cell {cell}'}"
            for a, b, cell in check.violations[:5]
        )
        return (
            f"no feasible curve found in {len(reports)} attempt(s) ({tried}); "
            f"collides at {where}{extra}"
        )
    if not within:
        return f"best curve exceeds max_curvature {settings.curvature_limit} ({tried}){extra}"
    return f"no curve without a reversal found in {len(reports)} attempt(s) ({tried}){extra}"
