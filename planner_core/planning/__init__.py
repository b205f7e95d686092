"""Layer 4, planning: settings and their checks, the curve methods, the cost (Eq. 10), the
search and its exact verdict, the result, and ``plan`` / ``replan``. Imports geometry, maps
and optimize."""

from planner_core.planning.cost import CostWeights, PathCost
from planner_core.planning.methods import METHODS
from planner_core.planning.planner import (
    AttemptReport,
    NoPathError,
    PlanningError,
    PlanProgress,
    PlanResult,
    PlanSettings,
    check_settings,
    first_encoding,
    plan,
    replan,
    validate_endpoints,
)

__all__ = [
    "METHODS",
    "AttemptReport",
    "CostWeights",
    "NoPathError",
    "PathCost",
    "PlanProgress",
    "PlanResult",
    "PlanSettings",
    "PlanningError",
    "check_settings",
    "first_encoding",
    "plan",
    "replan",
    "validate_endpoints",
]
