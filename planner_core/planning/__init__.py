"""Layer 4, planning: settings and their checks, the curve methods, the cost (Eq. 10), the
search and its exact verdict, the result, and ``plan`` / ``replan``. Imports geometry, maps
and optimize."""

from planner_core.planning.cost import CostWeights, PathCost
from planner_core.planning.methods import METHODS
from planner_core.planning.planner import PlanProgress, first_encoding, plan, replan
from planner_core.planning.result import AttemptReport, PlanResult
from planner_core.planning.settings import NoPathError, PlanningError, PlanSettings
from planner_core.planning.validation import check_settings, plan_work, validate_endpoints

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
    "plan_work",
    "replan",
    "validate_endpoints",
]
