# pathplan scaled out: PostgreSQL holds jobs, results, stored maps and idempotency keys; two API
# replicas share it (a job is claimed by one replica, leased, and re-queued if that replica
# dies); the plans run on a Dask scheduler and its workers. One image serves every role.
#
#   podman build -t pathplan . && podman compose -f deploy/compose.yaml up
#   curl -s localhost:8001/readyz; curl -s localhost:8002/readyz    # either replica answers
#
# Put a load balancer (nginx, HAProxy, a Kubernetes Service) in front of api-1 and api-2.
name: pathplan

x-api: &api
  image: pathplan
  depends_on:
    postgres:
      condition: service_healthy
    scheduler:
      condition: service_started
  environment:
    PLANNER_DATABASE_URL: postgresql://pathplan:pathplan@postgres:5432/pathplan
    PLANNER_DASK_SCHEDULER: tcp://scheduler:8786
    PLANNER_LEASE_S: "20"
    PLANNER_LEASE_RENEW_S: "3"
    PLANNER_MAX_ATTEMPTS: "3"
  restart: unless-stopped

services:
  postgres:
    image: docker.io/library/postgres:16
    environment:
      POSTGRES_USER: pathplan
      POSTGRES_PASSWORD: pathplan
      POSTGRES_DB: pathplan
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "pathplan"]
      interval: 2s
      retries: 30
    restart: unless-stopped

  scheduler:
    image: pathplan
    command: ["dask", "scheduler", "--host", "0.0.0.0", "--port", "8786", "--no-dashboard"]
    restart: unless-stopped

  worker:
    image: pathplan
    command: ["dask", "worker", "tcp://scheduler:8786", "--nthreads", "1", "--nworkers", "2"]
    depends_on: [scheduler]
    deploy:
      replicas: 2
    restart: unless-stopped

  api-1:
    <<: *api
    ports: ["8001:8000"]

  api-2:
    <<: *api
    ports: ["8002:8000"]

volumes:
  pgdata:
