"""``/v1/benchmarks``: benchmark-suite jobs (the paper's Table II)."""

from __future__ import annotations

from service.convert import Submission, benchmark_submission
from service.jobs import JobManager
from service.maps import MapCatalogue
from service.models import BenchmarkJob, BenchmarkRequest, ValidatedBenchmark
from service.routes.jobs import build_router
from service.settings import Settings


def validate(
    body: BenchmarkRequest, settings: Settings, manager: JobManager, catalogue: MapCatalogue
) -> Submission:
    """Normalise a benchmark request into its job spec, sized for the workers there are."""
    return benchmark_submission(body, settings, manager.capacity)


router = build_router(
    kind="benchmark",
    path="/v1/benchmarks",
    noun="benchmark",
    request_model=BenchmarkRequest,
    job_model=BenchmarkJob,
    validated_model=ValidatedBenchmark,
    validate=validate,
)
