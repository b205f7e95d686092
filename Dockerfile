# pathplan: the planning service in one container (one uvicorn process, SQLite job store in /data;
# PLANNER_DATABASE_URL=postgresql://... for PostgreSQL and several replicas: deploy/compose.yaml).
# Build: docker build -t pathplan .      (BASE must be a Debian-like image with python3 >= 3.11)
ARG BASE=python:3.11-slim

FROM ${BASE} AS build
# Extras beside "service": "dask" makes the image a scheduler and worker too, "postgres" lets
# replicas share a PostgreSQL job store; one image serves every role of deploy/compose.yaml.
ARG EXTRAS=dask,postgres
WORKDIR /src
RUN python3 -m venv /opt/venv
COPY pyproject.toml README.md ./
COPY planner_core ./planner_core
COPY service ./service
RUN /opt/venv/bin/pip install --no-cache-dir --disable-pip-version-check --no-compile ".[service,${EXTRAS}]"

FROM ${BASE}
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PLANNER_HOST=0.0.0.0 \
    PLANNER_PORT=8000 \
    PLANNER_DB=/data/pathplan-jobs.sqlite3
RUN useradd --system --uid 10001 --user-group --home-dir /data --shell /usr/sbin/nologin pathplan \
    && mkdir -p /data \
    && chown pathplan:pathplan /data
COPY --from=build /opt/venv /opt/venv
USER 10001:10001
WORKDIR /data
VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK --interval=5s --timeout=3s --start-period=30s --retries=3 \
    CMD ["python3", "-c", "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:%s/healthz' % os.environ.get('PLANNER_PORT', '8000'), timeout=2)"]
CMD ["python3", "-m", "service"]
