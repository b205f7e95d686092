"""``python -m service`` / ``pathplan-service``: run the API with uvicorn."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from service.settings import Settings


def export_openapi(path: str) -> None:
    """Write the app's OpenAPI document (sorted keys, stable across runs)."""
    from service.main import create_app

    document = create_app(Settings()).openapi()
    text = json.dumps(document, indent=2, sort_keys=True) + "\n"
    if path == "-":
        sys.stdout.write(text)
    else:
        Path(path).write_text(text)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="pathplan-service", description=__doc__)
    parser.add_argument("--host", help="listen address (PLANNER_HOST, default 127.0.0.1)")
    parser.add_argument("--port", type=int, help="listen port (PLANNER_PORT, default 8000)")
    parser.add_argument("--workers", type=int, help="worker processes (PLANNER_WORKERS)")
    parser.add_argument("--db", help="SQLite job store path (PLANNER_DB)")
    parser.add_argument(
        "--export-openapi", metavar="PATH", help="write the OpenAPI document and exit"
    )
    args = parser.parse_args(argv)
    if args.export_openapi:
        export_openapi(args.export_openapi)
        return 0
    overrides = {k: v for k, v in vars(args).items() if k != "export_openapi" and v is not None}
    settings = Settings(**overrides)

    import uvicorn

    from service.main import create_app

    jobs = "PostgreSQL (PLANNER_DATABASE_URL)" if settings.database_url else settings.db
    print(
        f"pathplan service on http://{settings.host}:{settings.port}  "
        f"(API docs: http://{settings.host}:{settings.port}/docs, jobs in {jobs})",
        flush=True,
    )
    uvicorn.run(
        create_app(settings),
        host=settings.host,
        port=settings.port,
        log_level=settings.log_level.lower(),
        timeout_graceful_shutdown=int(settings.shutdown_grace_s) + 5,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
