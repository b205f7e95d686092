"""Job specs: PlanSettings and benchmark runs to JSON and back, generically and faithfully."""

from __future__ import annotations

import json
from dataclasses import fields, replace
from pathlib import Path

import pytest

from planner_core.contract import KinematicsOptions
from planner_core.optimize.suite import suite_cells
from planner_core.planning import PlanSettings
from planner_core.planning.cost import CostWeights
from service.specs import (
    VERSION,
    BenchmarkSpec,
    PlanSpec,
    SpecError,
    settings_from_json,
    settings_json,
)

SETTINGS = [
    PlanSettings(),
    PlanSettings.paper(seed=7),
    PlanSettings(
        method="cubic_segments",
        waypoints=3,
        algorithm="mdpso",
        algorithm_options={"inertia": 0.5},
        weights=CostWeights(length=2.0, penalty_ratio=90.0),
        initial_control_points=((0.0, 0.0), (1.5, 2.25), (3.0, 4.0)),
        curvature_limit=0.2,
        time_budget_s=1.5,
        seed=2**63 - 1,
    ),
]


def test_every_dataclass_field_is_written() -> None:
    data = settings_json(PlanSettings())
    assert set(data) == {f.name for f in fields(PlanSettings)}
    assert set(data["weights"]) == {f.name for f in fields(CostWeights)}


@pytest.mark.parametrize("settings", SETTINGS, ids=["defaults", "paper", "segments"])
def test_settings_survive_json(settings: PlanSettings) -> None:
    stored = json.loads(json.dumps(settings_json(settings)))
    assert settings_from_json(stored) == settings


def test_unknown_or_mistyped_settings_are_refused() -> None:
    data = settings_json(PlanSettings())
    with pytest.raises(SpecError, match="fields this version does not read"):
        settings_from_json({**data, "length_scale": 2.0})
    with pytest.raises(SpecError, match="fields this version does not read"):
        settings_from_json({**data, "weights": {**data["weights"], "smoothness": 1.0}})
    with pytest.raises(SpecError, match="unreadable"):
        settings_from_json({**data, "swarm_size": "many"})


def test_plan_spec_round_trip_and_version() -> None:
    spec = PlanSpec(
        {"id": "0" * 32},
        (5.0, 5.0),
        (155.0, 155.0),
        replace(PlanSettings(), seed=3),
        KinematicsOptions(wheel_base=0.5, speed=1.0),
    )
    stored = json.loads(json.dumps(spec.to_json()))
    assert PlanSpec.from_json(stored) == spec
    assert PlanSpec.from_json(stored).map_id == "0" * 32
    with pytest.raises(SpecError, match="version"):
        PlanSpec.from_json({**stored, "version": 99})
    with pytest.raises(SpecError, match="kind"):
        BenchmarkSpec.from_json(stored)


def test_benchmark_spec_round_trip_cells_and_estimate() -> None:
    spec = BenchmarkSpec(
        ["pso_ldiw", "fopso"], ["sphere"], 20, 5, 100, 3, 9, {"fopso": {"alpha": 0.7}}
    )
    stored = json.loads(json.dumps(spec.to_json()))
    assert BenchmarkSpec.from_json(stored) == spec
    assert spec.cells() == suite_cells(
        ["pso_ldiw", "fopso"],
        ["sphere"],
        swarm_size=20,
        dimension=5,
        iterations=100,
        repetitions=3,
        seed=9,
        options={"fopso": {"alpha": 0.7}},
    )
    assert spec.cell_work == 20 * 5 * 100 * 3
    assert spec.estimated_s(workers=2, rate=1000.0) == 1 * 30_000 / 1000.0  # 2 cells, 2 workers
    assert spec.estimated_s(workers=1, rate=1000.0) == 2 * 30_000 / 1000.0
    with pytest.raises(SpecError):
        BenchmarkSpec.from_json({**stored, "restarts": 2})


def test_a_version_1_spec_is_read_under_the_renamed_fields() -> None:
    """A plan spec stored by version 1 (``control_points`` and ``max_curvature`` in its
    settings, none of the fields added since) reads as the same plan."""
    stored = json.loads((Path(__file__).parent / "data" / "plan_spec_v1.json").read_text())
    assert stored["version"] == 1 and "control_points" in stored["settings"]
    spec = PlanSpec.from_json(stored)
    assert spec.settings.control_point_count == 9 and spec.settings.curvature_limit == 0.05
    assert spec.settings.start_heading == 0.5 and spec.settings.iterations == 30
    assert spec.to_json()["version"] == VERSION
    assert PlanSpec.from_json(spec.to_json()) == spec
    unknown = {**stored, "settings": {**stored["settings"], "turbo": True}}
    with pytest.raises(SpecError, match="fields this version does not read"):
        PlanSpec.from_json(unknown)
