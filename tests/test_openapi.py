"""The committed OpenAPI document: fresh, valid, and documenting every route's responses."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from service.main import create_app
from service.settings import Settings

OPENAPI = Path(__file__).resolve().parents[1] / "openapi" / "openapi.json"


def _document() -> dict:  # type: ignore[type-arg]
    return create_app(Settings()).openapi()


def test_committed_document_is_fresh() -> None:
    committed = json.loads(OPENAPI.read_text())
    assert committed == json.loads(json.dumps(_document())), (
        "openapi/openapi.json is stale: run `pathplan-service --export-openapi openapi/openapi.json`"
    )


def test_document_validates() -> None:
    validator = pytest.importorskip("openapi_spec_validator")
    validator.validate(json.loads(OPENAPI.read_text()))


def test_operation_ids_tags_and_responses() -> None:
    document = json.loads(OPENAPI.read_text())
    operations = {
        op["operationId"]: (path, method, op)
        for path, item in document["paths"].items()
        for method, op in item.items()
    }
    expected = {
        "createPlan",
        "getPlan",
        "cancelPlan",
        "listPlans",
        "streamPlanEvents",
        "createBenchmark",
        "getBenchmark",
        "cancelBenchmark",
        "listBenchmarks",
        "streamBenchmarkEvents",
        "listMaps",
        "listAlgorithms",
        "health",
        "ready",
        "metrics",
    }
    assert expected <= set(operations)
    for _, _, op in operations.values():
        assert op.get("tags"), op["operationId"]
    create = operations["createPlan"][2]["responses"]
    for code in ("200", "202", "401", "413", "422", "503"):
        assert code in create, code
    assert "application/problem+json" in create["422"]["content"]
    assert "404" in operations["getPlan"][2]["responses"]
    schemas = document["components"]["schemas"]
    assert {"type", "title", "status", "detail"} <= set(schemas["Problem"]["properties"])
    examples = schemas["PlanRequest"]["examples"]
    assert examples[0]["start"] == {"x": 5, "y": 5} and examples[1]["start"] == {"x": 155, "y": 5}
