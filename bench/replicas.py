"""Load two API replicas on one PostgreSQL and break something in the middle: count every job.

Starts a real PostgreSQL (tests/postgres.py: Debian's ``postgresql`` binaries, initdb in a
temporary folder), then for each ``--fault`` a fresh schema, two ``python -m service``
replicas on it (each in its own process group, ``--workers`` local workers, a short lease) and
``--clients`` client threads. Client ``i``'s ``n``-th plan goes to replica ``(i + n) % 2``;
a client whose replica does not answer (connection refused, 5xx) tries the other, as a load
balancer would, and sends every plan with its own ``Idempotency-Key``, so a retried POST never
makes a second job. Halfway through the run the fault strikes:

- ``kill``: ``kill -9`` of replica 0's whole process group (the server and its workers);
- ``restart``: PostgreSQL crashed and restarted (``pg_ctl -m immediate restart``);
- ``none``: nothing, the baseline of the same run (the machine is shared: compare ratios).

Afterwards every accepted job is read through the surviving replica (replica 1). Counted:
succeeded, failed (by reason), lost (accepted, then unknown or not ended), and run twice.

*Run twice* is judged from the database's own record, not from what clients saw: a trigger
(installed by this script in the run's schema, not by the service) logs every change of a
job's ``status``, ``owner`` or ``result``. A job ran twice when its result was written more
than once, when it ended more than once, or when it was started again while the replica that
held it before was still alive (re-queued by anyone other than a dead holder's lease running
out). A job re-started after its holder was killed is a *re-run*, the designed recovery (its
first attempt died with its replica, writing nothing), counted separately; ``attempts`` as
the API reports it must equal the starts the trigger logged.

Run: python bench/replicas.py --clients 16 --seconds 40 --fault none kill restart
"""

from __future__ import annotations

import argparse
import itertools
import os
import signal
import statistics
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import psycopg

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.live import TERMINAL, LiveServer
from tests.postgres import PostgresServer, find_binaries

AUDIT = """
CREATE TABLE job_audit (
    n bigserial PRIMARY KEY,
    job_id text NOT NULL,
    status text NOT NULL,
    owner text,
    attempts integer NOT NULL,
    result_written boolean NOT NULL,
    at double precision NOT NULL DEFAULT extract(epoch FROM clock_timestamp())
);
CREATE FUNCTION audit_job() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    IF TG_OP = 'INSERT' OR NEW.status IS DISTINCT FROM OLD.status
            OR NEW.owner IS DISTINCT FROM OLD.owner OR NEW.result IS DISTINCT FROM OLD.result THEN
        INSERT INTO job_audit (job_id, status, owner, attempts, result_written)
        VALUES (NEW.id, NEW.status, NEW.owner, NEW.attempts,
                NEW.result IS NOT NULL
                AND (TG_OP = 'INSERT' OR NEW.result IS DISTINCT FROM OLD.result));
    END IF;
    RETURN NEW;
END $$;
CREATE TRIGGER jobs_audit AFTER INSERT OR UPDATE ON jobs
    FOR EACH ROW EXECUTE FUNCTION audit_job();
"""


@dataclass
class Load:
    """What the clients saw."""

    accepted: dict[str, str] = field(default_factory=dict)  # Idempotency-Key -> job id
    latencies: list[float] = field(default_factory=list)
    ended: Counter[str] = field(default_factory=Counter)
    answers: Counter[str] = field(default_factory=Counter)  # "replica 0: 202", "... refused"
    given_up: int = 0  # plans no replica accepted in time
    lock: threading.Lock = field(default_factory=threading.Lock)

    def saw(self, replica: int, answer: str) -> None:
        with self.lock:
            self.answers[f"replica {replica}: {answer}"] += 1


class Clients:
    """``count`` threads looping POST a plan, long-poll it to its end, until ``stop_at``."""

    def __init__(self, urls: list[str], count: int, iterations: int, tag: str) -> None:
        self.urls = urls
        self.count = count
        self.iterations = iterations
        self.tag = tag
        self.load = Load()

    def run(self, seconds: float) -> float:
        self.stop_at = time.monotonic() + seconds
        threads = [threading.Thread(target=self._loop, args=(i,)) for i in range(self.count)]
        began = time.monotonic()
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        return time.monotonic() - began

    def _loop(self, index: int) -> None:
        clients = [httpx.Client(base_url=url, timeout=30) for url in self.urls]
        n = 0
        while time.monotonic() < self.stop_at:
            n += 1
            key = f"{self.tag}-{index}-{n}"
            body = {
                "map": {"builtin": "paper_fig3"},
                "start": {"x": 5, "y": 5},
                "goal": {"x": 155, "y": 155},
                "optimizer": {"seed": index * 100_000 + n, "iterations": self.iterations},
            }
            started = time.monotonic()
            first = (index + n) % 2
            job_id = self._submit(clients, first, key, body)
            if job_id is None:
                with self.load.lock:
                    self.load.given_up += 1
                continue
            status = self._wait(clients, first, job_id)
            with self.load.lock:
                self.load.latencies.append(time.monotonic() - started)
                self.load.ended[status] += 1
        for client in clients:
            client.close()

    def _submit(
        self, clients: list[httpx.Client], first: int, key: str, body: dict[str, Any]
    ) -> str | None:
        """POST until a replica accepts (the same key each time: one job at most)."""
        deadline = time.monotonic() + 60
        replica = first
        while time.monotonic() < deadline:
            try:
                response = clients[replica].post(
                    "/v1/plans", json=body, headers={"Idempotency-Key": key}
                )
            except httpx.TransportError as exc:
                self.load.saw(replica, type(exc).__name__)
                replica = 1 - replica
                time.sleep(0.1)
                continue
            self.load.saw(replica, str(response.status_code))
            if response.status_code in (200, 202):
                job_id = str(response.json()["id"])
                with self.load.lock:
                    self.load.accepted[key] = job_id
                return job_id
            if response.status_code == 503:
                time.sleep(float(response.headers.get("retry-after", "1")))
            replica = 1 - replica
        return None

    def _wait(self, clients: list[httpx.Client], first: int, job_id: str) -> str:
        """Long-poll the job through either replica to its end ("unended" after 300 s)."""
        deadline = time.monotonic() + 300
        replica = first
        while time.monotonic() < deadline:
            try:
                response = clients[replica].get(f"/v1/plans/{job_id}", params={"wait": 10})
            except httpx.TransportError as exc:
                self.load.saw(replica, type(exc).__name__)
                replica = 1 - replica
                time.sleep(0.1)
                continue
            if response.status_code != 200:
                self.load.saw(replica, str(response.status_code))
                replica = 1 - replica
                time.sleep(0.1)
                continue
            status = str(response.json()["status"])
            if status in TERMINAL:
                return status
        return "unended"


def audit_verdict(rows: list[tuple[Any, ...]], dead: str | None, killed_at: float) -> str:
    """One job's audit rows (status, owner, attempts, result_written, at), in order:
    ``ok``, ``re-run`` (started again after its holder was killed) or ``run twice: why``."""
    if sum(1 for row in rows if row[3]) > 1:
        return "run twice: result written more than once"
    if sum(1 for row in rows if row[0] in TERMINAL) > 1:
        return "run twice: ended more than once"
    starts = [
        i
        for i, row in enumerate(rows)
        if row[0] == "running"
        and (i == 0 or rows[i - 1][0] != "running" or row[1] != rows[i - 1][1])
    ]
    for before, after in itertools.pairwise(starts):
        holder = rows[before][1]
        requeued = next((row for row in rows[before + 1 : after] if row[0] == "queued"), None)
        if requeued is None:
            return f"run twice: taken from {holder} while it ran"
        if dead is None or dead not in holder or requeued[4] < killed_at:
            return f"run twice: re-started while {holder} was alive"
    if rows and rows[-1][2] != len(starts):
        return f"run twice? attempts {rows[-1][2]}, starts logged {len(starts)}"
    return "re-run" if len(starts) > 1 else "ok"


class Scenario:
    """Two replicas on a fresh schema, the clients, one fault halfway, then the count."""

    def __init__(self, server: PostgresServer, args: argparse.Namespace, fault: str) -> None:
        self.postgres = server
        self.args = args
        self.fault = fault
        self.url = server.url()
        self.tmp = Path(tempfile.mkdtemp(prefix="pathplan-replicas-"))
        env = {
            "PLANNER_DATABASE_URL": self.url,
            "PLANNER_WORKERS": str(args.workers),
            "PLANNER_LEASE_S": str(args.lease),
            "PLANNER_LEASE_RENEW_S": str(args.renew),
        }
        self.replicas = [LiveServer(self.tmp / f"unused-{n}.sqlite3", **env) for n in range(2)]
        self.began_at = 0.0  # epoch seconds, when the clients started
        self.killed_at = 0.0  # epoch seconds, comparable with the jobs' finished_at
        self.orphans: list[str] = []
        self.dead: str | None = None
        self.recovered_s: list[float] = []

    def start(self) -> None:
        threads = [threading.Thread(target=r.start) for r in self.replicas]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        with psycopg.connect(self.url, autocommit=True) as db:
            db.execute(AUDIT)

    def strike(self, delay: float) -> None:
        """The fault, ``delay`` seconds into the load."""
        time.sleep(delay)
        if self.fault == "kill":
            victim = self.replicas[0]
            assert victim.process is not None
            self.dead = f"-{victim.process.pid}-"
            with psycopg.connect(self.url) as db:
                rows = db.execute(
                    "SELECT id FROM jobs WHERE status = 'running' AND owner LIKE %s",
                    (f"%{self.dead}%",),
                ).fetchall()
            self.killed_at = time.time()
            os.killpg(victim.process.pid, signal.SIGKILL)
            victim.process.wait()
            victim.process = None
            self.orphans = [row[0] for row in rows]
        elif self.fault == "restart":
            self.killed_at = time.time()
            began = time.monotonic()
            self.postgres.restart()
            for replica in self.replicas:
                replica.wait_healthy(timeout=60)
                self.recovered_s.append(time.monotonic() - began)

    def run(self) -> dict[str, Any]:
        clients = Clients(
            [r.base_url for r in self.replicas], self.args.clients, self.args.iterations, self.fault
        )
        striker = threading.Thread(target=self.strike, args=(self.args.seconds / 2,))
        self.began_at = time.time()
        striker.start()
        wall = clients.run(self.args.seconds)
        striker.join()
        return self.count(clients.load, wall)

    def count(self, load: Load, wall: float) -> dict[str, Any]:
        """Every accepted job read through the survivor, and judged from the audit."""
        survivor = self.replicas[1].client()
        statuses: Counter[str] = Counter()
        reasons: Counter[str] = Counter()
        finished: dict[str, float] = {}
        attempts: Counter[int] = Counter()
        for job_id in load.accepted.values():
            response = survivor.get(f"/v1/plans/{job_id}")
            if response.status_code != 200:
                statuses[f"lost ({response.status_code})"] += 1
                continue
            job = response.json()
            attempts[job["attempts"]] += 1
            if job["status"] not in TERMINAL:
                statuses[f"lost (still {job['status']})"] += 1
                continue
            statuses[job["status"]] += 1
            finished[job_id] = job["finished_at"]
            if job["error"]:
                reasons[job["error"]["reason"]] += 1
        with psycopg.connect(self.url) as db:
            audit = db.execute(
                "SELECT job_id, status, owner, attempts, result_written, at "
                "FROM job_audit ORDER BY n"
            ).fetchall()
            stored = db.execute("SELECT count(*) FROM jobs").fetchone()
        by_job: dict[str, list[tuple[Any, ...]]] = {}
        for row in audit:
            by_job.setdefault(row[0], []).append(row[1:])
        verdicts = Counter(
            audit_verdict(by_job.get(j, []), self.dead, self.killed_at)
            for j in load.accepted.values()
        )
        # Plans ended per second before the fault, and from it to the load's end.
        ended_at = sorted(finished.values())
        fault_at = self.killed_at or self.began_at + self.args.seconds / 2
        before = sum(1 for t in ended_at if t < fault_at) / (fault_at - self.began_at)
        after = sum(1 for t in ended_at if fault_at <= t < self.began_at + wall)
        after /= self.began_at + wall - fault_at
        orphan_end = [finished[j] - self.killed_at for j in self.orphans if j in finished]
        ordered = sorted(load.latencies)
        return {
            "fault": self.fault,
            "wall_s": wall,
            "accepted": len(load.accepted),
            "jobs_stored": stored[0] if stored else None,
            "given_up": load.given_up,
            "statuses": dict(statuses),
            "failed_reasons": dict(reasons),
            "attempts": dict(sorted(attempts.items())),
            "verdicts": dict(verdicts),
            "client_ends": dict(load.ended),
            "completed_per_s": len(ordered) / wall,
            "completed_per_s_before_after_fault": [before, after],
            "p50_s": statistics.median(ordered),
            "p95_s": ordered[max(0, int(0.95 * len(ordered)) - 1)],
            "orphans": len(self.orphans),
            "orphans_ended_after_s": sorted(orphan_end),
            "ready_after_restart_s": self.recovered_s,
            "answers": dict(sorted(load.answers.items())),
        }

    def stop(self) -> None:
        for replica in self.replicas:
            replica.stop(signal.SIGKILL)


def report(numbers: dict[str, Any]) -> None:
    print(f"--- fault: {numbers['fault']} ---")
    for name, value in numbers.items():
        if isinstance(value, float):
            value = round(value, 3)
        elif isinstance(value, list):
            value = [round(v, 2) for v in value]
        print(f"{name}: {value}")
    lost = sum(v for k, v in numbers["statuses"].items() if k.startswith("lost"))
    twice = sum(v for k, v in numbers["verdicts"].items() if k.startswith("run twice"))
    print(f"LOST {lost}  RUN TWICE {twice}  (of {numbers['accepted']} accepted)")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--clients", type=int, default=16)
    parser.add_argument("--seconds", type=float, default=40.0)
    parser.add_argument("--iterations", type=int, default=100, help="plan iterations (paper: 100)")
    parser.add_argument("--workers", type=int, default=2, help="local workers per replica")
    parser.add_argument("--lease", type=float, default=6.0, help="PLANNER_LEASE_S")
    parser.add_argument("--renew", type=float, default=1.0, help="PLANNER_LEASE_RENEW_S")
    parser.add_argument(
        "--fault",
        nargs="+",
        choices=["none", "kill", "restart"],
        default=["none", "kill", "restart"],
    )
    args = parser.parse_args()
    binaries = find_binaries()
    if binaries is None:
        sys.exit("no PostgreSQL server binaries (initdb): apt-get install postgresql")
    print(f"load average {os.getloadavg()}")
    server = PostgresServer(binaries)
    server.start()
    try:
        for fault in args.fault:
            scenario = Scenario(server, args, fault)
            scenario.start()
            try:
                report(scenario.run())
            finally:
                scenario.stop()
    finally:
        server.stop()
    print(f"load average {os.getloadavg()}")


if __name__ == "__main__":
    main()
