"""End conditions: a start or goal heading and curvature, honoured by construction.

A curve of control points ``Q_0 .. Q_{K-1}`` leaves ``Q_0`` along ``Q_1 - Q_0`` and, for every
encoding here, has the start curvature

    ``kappa(0) = f * cross(Q_1 - Q_0, Q_2 - Q_1) / |Q_1 - Q_0|^3``

with a factor ``f`` of the encoding: ``(n - 1) / n`` for a Bezier curve of degree ``n`` (from
Eqs. 3-5 at ``t = 0``), ``(p - 1) / p * u_{p+1} / u_{p+2}`` for a clamped B-spline of degree
``p`` with knots ``u``; the cubic segments start with a straight piece, so their end curvature
is always 0 (no factor). So a heading ``h`` is met exactly by ``Q_1 = Q_0 + a (cos h, sin h)``
with ``a > 0``, and a curvature ``kappa`` then by ``Q_2 = Q_1 + b d + c n`` with ``d`` the
heading, ``n`` its left normal and ``c = kappa a^2 / f``; ``b`` stays free. The goal is the
start of the reversed curve, whose heading is ``h + pi`` and whose curvature is ``-kappa``.

:class:`EndLayout` is the map an encoding owns: the particle holds ``a`` (and ``b``) for each
constrained end instead of the two coordinates of ``Q_1`` (and ``Q_2``), then the free inner
points; ``docs/design.md``, "Poses and replanning".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["EndCondition", "EndConditionError", "EndLayout"]

FloatArray = NDArray[np.float64]


class EndConditionError(ValueError):
    """End conditions a curve cannot meet; ``end`` is ``"start"`` or ``"goal"``, ``field``
    the condition at fault (``"heading"``, ``"curvature"`` or ``"control_points"``)."""

    def __init__(self, message: str, end: str, field: str) -> None:
        super().__init__(message)
        self.end = end
        self.field = field


@dataclass(frozen=True)
class EndCondition:
    """The heading (radians, counter-clockwise from +x) and signed curvature (1 / map unit)
    a curve must have at one end; None leaves it free. A curvature needs a heading."""

    heading: float | None = None
    curvature: float | None = None

    @property
    def free(self) -> bool:
        return self.heading is None and self.curvature is None


def _frame(heading: float) -> tuple[FloatArray, FloatArray]:
    direction = np.array([math.cos(heading), math.sin(heading)])
    return direction, np.array([-direction[1], direction[0]])


@dataclass(frozen=True)
class _End:
    """One constrained end in its own orientation: the start, or the goal of the reversed
    curve. ``indices`` are the control points it fixes, from the end point inwards."""

    name: str
    indices: tuple[int, ...]
    direction: FloatArray
    normal: FloatArray
    curvature: float
    factor: float

    @property
    def scalars(self) -> int:
        return len(self.indices) - 1


class EndLayout:
    """The particle of an encoding with end conditions, and its map to the control points.

    The particle is ``[start scalars, free inner points (x, y each), goal scalars]``; each
    end holds ``a`` when its heading is given and also ``b`` when its curvature fixes
    ``Q_2`` (module docstring). ``factors`` are the encoding's curvature factors at the start
    and the goal (None: that end's curvature is always 0, so only 0 can be asked for).

    Raises:
        EndConditionError: a curvature without a heading, a nonzero curvature where the
            curve is straight, or too few inner points for both ends.
    """

    def __init__(
        self,
        count: int,
        start: EndCondition,
        goal: EndCondition,
        factors: tuple[float | None, float | None],
    ) -> None:
        self.count = int(count)
        ends = []
        for name, condition, factor in (
            ("start", start, factors[0]),
            ("goal", goal, factors[1]),
        ):
            end = self._end(name, condition, factor)
            if end is not None:
                ends.append(end)
        self.start_end = next((e for e in ends if e.name == "start"), None)
        self.goal_end = next((e for e in ends if e.name == "goal"), None)
        fixed_start = 0 if self.start_end is None else self.start_end.scalars
        fixed_goal = 0 if self.goal_end is None else self.goal_end.scalars
        inner = self.count - 2
        if fixed_start + fixed_goal > inner:
            raise EndConditionError(
                f"the end conditions fix {fixed_start + fixed_goal} inner control points, "
                f"but the curve has only {inner}",
                "start" if fixed_start else "goal",
                "control_points",
            )
        self.fixed_start, self.fixed_goal = fixed_start, fixed_goal
        self.free_points = inner - fixed_start - fixed_goal
        self.dimension = fixed_start + 2 * self.free_points + fixed_goal

    def _end(self, name: str, condition: EndCondition, factor: float | None) -> _End | None:
        if condition.heading is None:
            if condition.curvature is not None:
                raise EndConditionError(
                    f"a {name} curvature needs a {name} heading", name, "curvature"
                )
            return None
        if not math.isfinite(condition.heading):
            raise EndConditionError(f"the {name} heading must be finite", name, "heading")
        kappa = condition.curvature
        if kappa is not None and not math.isfinite(kappa):
            raise EndConditionError(f"the {name} curvature must be finite", name, "curvature")
        if factor is None and kappa:
            raise EndConditionError(
                f"this curve is straight at its {name} (curvature 0), so the {name} "
                f"curvature {kappa:g} cannot be met",
                name,
                "curvature",
            )
        fixes_second = kappa is not None and factor is not None
        last = self.count - 1
        if name == "start":
            heading, indices = condition.heading, (0, 1, 2)
            signed = 0.0 if kappa is None else kappa
        else:
            heading, indices = condition.heading + math.pi, (last, last - 1, last - 2)
            signed = 0.0 if kappa is None else -kappa
        direction, normal = _frame(heading)
        used = indices[: 3 if fixes_second else 2]
        return _End(name, used, direction, normal, signed, 1.0 if factor is None else factor)

    @property
    def constrained(self) -> bool:
        return self.start_end is not None or self.goal_end is not None

    @property
    def scalar_rows(self) -> NDArray[np.int64]:
        """The particle's rows that hold the ends' scalars (``a`` and ``b``)."""
        heads, _, tails = self._slices()
        return np.r_[np.arange(heads.start, heads.stop), np.arange(tails.start, tails.stop)]

    def _slices(self) -> tuple[slice, slice, slice]:
        first = self.fixed_start
        free = slice(first, first + 2 * self.free_points)
        return slice(0, first), free, slice(free.stop, self.dimension)

    def control_points(
        self, positions: ArrayLike, start: FloatArray, goal: FloatArray
    ) -> FloatArray:
        """``(..., K, 2)`` control points of particles ``(..., dimension)``."""
        flat = np.asarray(positions, dtype=np.float64)
        batch = flat.shape[:-1]
        heads, free, tails = self._slices()
        points = np.empty((*batch, self.count, 2))
        points[..., 0, :] = start
        points[..., -1, :] = goal
        first = 1 + self.fixed_start
        points[..., first : first + self.free_points, :] = flat[..., free].reshape(
            *batch, self.free_points, 2
        )
        for end, scalars in ((self.start_end, flat[..., heads]), (self.goal_end, flat[..., tails])):
            if end is None:
                continue
            if end.name == "goal":
                scalars = scalars[..., ::-1]
            anchor = points[..., end.indices[0], :]
            a = scalars[..., :1]
            second = anchor + a * end.direction
            points[..., end.indices[1], :] = second
            if end.scalars == 2:
                b = scalars[..., 1:2]
                offset = end.curvature * a * a / end.factor
                points[..., end.indices[2], :] = second + b * end.direction + offset * end.normal
        return points

    def positions(self, control_points: ArrayLike) -> FloatArray:
        """The particle of control points ``(..., K, 2)``: the inverse of
        :meth:`control_points` for points that meet the conditions, their projection onto
        the conditions otherwise (``a`` and ``b`` along the heading)."""
        points = np.asarray(control_points, dtype=np.float64)
        batch = points.shape[:-2]
        heads, free, tails = self._slices()
        flat = np.empty((*batch, self.dimension))
        first = 1 + self.fixed_start
        flat[..., free] = points[..., first : first + self.free_points, :].reshape(*batch, -1)
        for end, where in ((self.start_end, heads), (self.goal_end, tails)):
            if end is None:
                continue
            legs = [
                points[..., end.indices[k + 1], :] - points[..., end.indices[k], :]
                for k in range(end.scalars)
            ]
            scalars = np.stack([leg @ end.direction for leg in legs], axis=-1)
            flat[..., where] = scalars[..., ::-1] if end.name == "goal" else scalars
        return flat

    def bounds(
        self, point_bounds: ArrayLike, floor: float, reference: FloatArray | None = None
    ) -> FloatArray:
        """``(dimension, 2)`` search box from the box of every inner point ``(2 (K - 2), 2)``.

        ``a`` is at least ``floor``; with a ``reference`` polygon that meets the conditions
        (a seed or the previous curve's remainder) ``a`` spans half to twice the reference's
        and ``b`` the reference's plus or minus its point's box; without one ``a`` reaches as
        far along the heading as the point's box allows and so does ``b``. ``b`` is never
        negative: a third control point behind the second along the heading folds the
        control polygon back, which makes the curve turn on the spot right after leaving.
        """
        box = np.asarray(point_bounds, dtype=np.float64).reshape(self.count - 2, 2, 2)
        heads, free, tails = self._slices()
        result = np.empty((self.dimension, 2))
        first = 1 + self.fixed_start
        result[free] = box[first - 1 : first - 1 + self.free_points].reshape(-1, 2)
        for end, where in ((self.start_end, heads), (self.goal_end, tails)):
            if end is None:
                continue
            rows = []
            for k in range(end.scalars):
                inner = box[end.indices[k + 1] - 1]
                half = 0.5 * float(np.max(inner[:, 1] - inner[:, 0]))
                if reference is not None:
                    leg = reference[end.indices[k + 1]] - reference[end.indices[k]]
                    along = float(leg @ end.direction)
                    if k == 0 and along > 0:
                        rows.append((0.5 * along, 2.0 * along))
                        continue
                    if k == 1:
                        rows.append((max(along - half, 0.0), max(along + half, half)))
                        continue
                reach = float(np.hypot(*(inner[:, 1] - inner[:, 0])))
                rows.append((floor, max(reach, 2.0 * floor)) if k == 0 else (0.0, reach))
            chosen = np.array(rows)
            result[where] = chosen[::-1] if end.name == "goal" else chosen
        return result
