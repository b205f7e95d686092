"""Contract fuzzing with schemathesis: every operation, bounded, against a live server.

No 5xx, every response matches the status codes, headers and schemas the document declares,
and requests that break the schema are refused. The server gets small work limits so that
generated requests stay quick. Examples are derandomised (the same in every run) unless
``PLANNER_FUZZ_RANDOM=1``; ``PLANNER_FUZZ_EXAMPLES`` raises the count for a longer hunt.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

schemathesis = pytest.importorskip("schemathesis")
from hypothesis import HealthCheck, settings  # noqa: E402

from tests.live import LiveServer  # noqa: E402

OPENAPI = Path(__file__).resolve().parents[1] / "openapi" / "openapi.json"
schema = schemathesis.openapi.from_path(OPENAPI)

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def fuzz_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    server = LiveServer(
        tmp_path_factory.mktemp("fuzz") / "jobs.sqlite3",
        PLANNER_MAX_PLAN_WORK="2000000",
        PLANNER_MAX_BENCHMARK_WORK="2000000",
        PLANNER_JOB_TIMEOUT_S="10",
        PLANNER_MAX_CELLS="100000",
    )
    server.start()
    yield server
    server.stop()


@schema.parametrize()
@settings(
    max_examples=int(os.environ.get("PLANNER_FUZZ_EXAMPLES", "30")),
    deadline=None,
    suppress_health_check=list(HealthCheck),
    derandomize=os.environ.get("PLANNER_FUZZ_RANDOM") != "1",
)
def test_operation_honours_its_contract(case, fuzz_server: LiveServer) -> None:  # type: ignore[no-untyped-def]
    # Requests the schema allows may still be refused on meaning (a start inside an obstacle,
    # an unknown algorithm option), so "schema-valid means accepted" is not asked for.
    case.call_and_validate(
        base_url=fuzz_server.base_url,
        timeout=60,
        excluded_checks=[schemathesis.checks.positive_data_acceptance],
    )
