"""Results on the way out: numbers that are not finite become null, and the models say so."""

from __future__ import annotations

import math
from dataclasses import asdict, replace

import numpy as np

from planner_core.contract import PlanResult, json_safe
from planner_core.maps import BUILTIN_MAPS
from planner_core.optimize.suite import QUICK_PRESET, run_suite
from planner_core.planning import PlanSettings, plan
from service.models import Suite
from tests.live import assert_matches


def test_non_finite_plan_values_are_null_not_stand_ins() -> None:
    planned = plan(
        BUILTIN_MAPS["paper_fig3"].grid, (5, 5), (155, 155), PlanSettings(seed=1, iterations=5)
    )
    curvature = planned.curvature.copy()
    curvature[[0, 7]] = [np.inf, np.nan]
    broken = replace(
        planned,
        curvature=curvature,
        cost={**planned.cost, "total": math.inf, "max_curvature": math.inf},
        max_curvature=math.inf,
    )
    body = PlanResult.from_plan(broken).model_dump(mode="json")
    assert body["curvature"][0] is None and body["curvature"][7] is None
    assert body["curvature"][1:7] == planned.curvature[1:7].tolist()
    assert body["cost"]["total"] is None and body["max_curvature"] is None
    assert body["cost"]["length"] == planned.cost["length"]
    assert_matches(PlanResult, body)


def test_non_finite_suite_values_are_null() -> None:
    suite = run_suite(["pso_ldiw"], ["sphere"], **{**QUICK_PRESET, "iterations": 20}, seed=1)
    cell = replace(suite.cells[0], best=math.inf, finals=[math.nan, *suite.cells[0].finals[1:]])
    body = json_safe(asdict(replace(suite, cells=[cell])))
    assert body["cells"][0]["best"] is None and body["cells"][0]["finals"][0] is None
    assert_matches(Suite, body)
