"""The curve methods of a plan, one object per method, chosen by name (``METHODS``).

:func:`planner_core.planning.plan` runs the same attempt loop for all of them:

* ``auto`` (the default, :mod:`.auto`): the single Bezier curve where it fits the route, the
  composite curve otherwise;
* ``bezier`` (:mod:`.bezier`): the paper's single high-degree Bezier curve;
* ``composite`` (:mod:`.composite`): quintic pieces with C4 joints along the taut route;
* ``cubic_segments`` (:mod:`.segments`): the paper's comparison method [26].

Each method checks the settings it cannot meet and sizes its own search (:mod:`.base`). With a
start or goal heading every method's encoding holds it by construction
(:mod:`planner_core.geometry.ends`); the seeds are projected onto it.
"""

from planner_core.planning.methods.auto import AutoMethod
from planner_core.planning.methods.base import AttemptContext, CurveMethod, PlanMethod
from planner_core.planning.methods.bezier import BezierMethod
from planner_core.planning.methods.composite import CompositeMethod
from planner_core.planning.methods.segments import SegmentsMethod

__all__ = ["CURVE_METHODS", "METHODS", "AttemptContext", "CurveMethod", "PlanMethod"]

CURVE_METHODS: dict[str, CurveMethod] = {
    method.name: method for method in (BezierMethod(), SegmentsMethod(), CompositeMethod())
}
"""The curve methods, by the ``method`` a result names."""

METHODS: dict[str, PlanMethod] = {
    "auto": AutoMethod(CURVE_METHODS["bezier"], CURVE_METHODS["composite"]),
    **CURVE_METHODS,
}
"""Every value of ``curve.method``: ``auto`` and the curve methods."""
