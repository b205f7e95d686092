"""pathplan's numerical core: smooth, collision-free paths for differential-drive robots.

The public surface, as ``scipy.optimize``'s: plan on a :class:`GridMap` with :func:`plan`
(and continue a plan with :func:`replan`), configured by :class:`PlanSettings`, answered by a
:class:`PlanResult`; :func:`minimize` runs any optimiser of :data:`ALGORITHMS` on a function
such as those of :data:`FUNCTIONS` (the paper's benchmark suite). The layers below, whose
imports run one way, are ``geometry`` <- ``maps`` <- ``optimize`` <- ``planning`` <-
``contract``; ``cli`` and ``plots`` sit on top.
"""

from planner_core.geometry.poses import Pose
from planner_core.maps import BUILTIN_MAPS, GridMap, MapError
from planner_core.optimize import ALGORITHMS, OptimizeResult, minimize
from planner_core.optimize.benchmarks import FUNCTIONS
from planner_core.planning import (
    METHODS,
    CostWeights,
    NoPathError,
    PlanningError,
    PlanProgress,
    PlanResult,
    PlanSettings,
    plan,
    replan,
)

__all__ = [
    "ALGORITHMS",
    "BUILTIN_MAPS",
    "FUNCTIONS",
    "METHODS",
    "CostWeights",
    "GridMap",
    "MapError",
    "NoPathError",
    "OptimizeResult",
    "PlanProgress",
    "PlanResult",
    "PlanSettings",
    "PlanningError",
    "Pose",
    "minimize",
    "plan",
    "replan",
]
