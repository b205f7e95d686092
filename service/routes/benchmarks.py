"""``/v1/benchmarks``: benchmark-suite jobs (the paper's Table II)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

from service.convert import benchmark_spec
from service.jobs import JobManager
from service.models import BenchmarkJob, BenchmarkRequest, ValidatedBenchmark
from service.routes.jobs import build_router
from service.settings import Settings


def validate(
    body: BenchmarkRequest, settings: Settings, manager: JobManager
) -> tuple[dict[str, Any], BaseModel]:
    """Normalise a benchmark request; the worker payload and the validate_only answer."""
    arguments = benchmark_spec(body, settings)
    validated = ValidatedBenchmark(
        request=body.model_dump(mode="json"), cells=arguments["cells"], work=arguments["work"]
    )
    return arguments, validated


router = build_router(
    kind="benchmark",
    path="/v1/benchmarks",
    noun="benchmark",
    request_model=BenchmarkRequest,
    job_model=BenchmarkJob,
    validated_model=ValidatedBenchmark,
    validate=validate,
)
