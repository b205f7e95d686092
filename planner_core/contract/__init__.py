"""Layer 5, contract: the plan's JSON request and response models shared by the API and the
CLI (:mod:`.requests`, :mod:`.responses`), and the conversion of a request into a planner
call (:mod:`.convert`). Imports the layers below."""

from planner_core.contract.convert import (
    Limits,
    PreparedPlan,
    RequestError,
    build_map,
    plan_settings,
    prepare_plan,
)
from planner_core.contract.requests import (
    AlgorithmName,
    BuiltinMap,
    CellListMap,
    KinematicsOptions,
    MapResolver,
    OccupancyMap,
    PlanRequest,
    Point,
    RosCostmap,
    RosOccupancyGrid,
    StoredMap,
    Strict,
    WarmStartCurve,
    WarmStartPlan,
)
from planner_core.contract.responses import NavMsgsPath, PlanResult, finite_or_null, json_safe

__all__ = [
    "AlgorithmName",
    "BuiltinMap",
    "CellListMap",
    "KinematicsOptions",
    "Limits",
    "MapResolver",
    "NavMsgsPath",
    "OccupancyMap",
    "PlanRequest",
    "PlanResult",
    "Point",
    "PreparedPlan",
    "RequestError",
    "RosCostmap",
    "RosOccupancyGrid",
    "StoredMap",
    "Strict",
    "WarmStartCurve",
    "WarmStartPlan",
    "build_map",
    "finite_or_null",
    "json_safe",
    "plan_settings",
    "prepare_plan",
]
