"""Wall time of the paper's Table II protocol, and a check that its numbers are unchanged.

Each measurement runs the whole suite one way and returns its cells; today there is one,
``cli``: ``pathplan bench --preset paper --jobs 2`` as a subprocess, the command users run.
Every measurement's cells are compared, bit for bit, with a stored run of the same settings
in ``bench/data/table2_reference.json`` (exact best, mean, std and success rate, and SHA-256
digests of each cell's 50 final values and its mean curve), recorded from the ``pathplan
bench`` JSON of commit 93b0790, before the suite was made faster; the improved PSO, SDPSO and
MDPSO cells again once Eq. 19's Gram matrix was made exact (their rounding had followed the
CPU's BLAS kernel).

Run:
    python bench/bench_suite.py                    # the full protocol, 20000 iterations
    python bench/bench_suite.py --iterations 2000  # a shorter run of the same shape
    python bench/bench_suite.py --reference-from run.json  # store a trusted run's digests

A measurement of another way of running the suite (e.g. through the HTTP endpoint) is one
more function returning a ``Run``, added to ``MEASUREMENTS``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from planner_core.optimize.suite import PAPER_PROTOCOL

REFERENCE = Path(__file__).parent / "data" / "table2_reference.json"
STATISTICS = ("best", "mean", "std", "success_rate")


@dataclass(frozen=True)
class Settings:
    """What to run: the paper preset, optionally with fewer iterations, on ``jobs`` processes."""

    iterations: int | None
    jobs: int

    @property
    def key(self) -> str:
        """The name of these settings' stored run."""
        if self.iterations in (None, PAPER_PROTOCOL["iterations"]):
            return "paper"
        return f"paper, {self.iterations} iterations"


@dataclass(frozen=True)
class Run:
    """One measured run of the suite."""

    name: str
    wall_s: float
    cpu_s: float | None
    cells: list[dict[str, Any]]


def run_cli(settings: Settings) -> Run:
    """``pathplan bench --preset paper --jobs N`` in a subprocess; its JSON holds the cells."""
    with tempfile.TemporaryDirectory() as folder:
        output = Path(folder) / "bench.json"
        command = [sys.executable, "-m", "planner_core.cli", "bench", "--preset", "paper"]
        command += ["--jobs", str(settings.jobs), "--json", str(output), "--plot", ""]
        if settings.iterations is not None:
            command += ["--iterations", str(settings.iterations)]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - started
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
        return Run("cli", wall, cpu, json.loads(output.read_text())["cells"])


MEASUREMENTS: dict[str, Callable[[Settings], Run]] = {"cli": run_cli}


def digest(values: list[float]) -> str:
    """SHA-256 of the values' exact hexadecimal forms (JSON floats round-trip exactly)."""
    data = b"".join(float(v).hex().encode() + b"," for v in values)
    return hashlib.sha256(data).hexdigest()


def cell_digests(cells: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per ``algorithm/function``: the exact statistics and digests of finals and curve."""
    return {
        f"{c['algorithm']}/{c['function']}": {
            **{name: c[name] for name in STATISTICS},
            "finals": digest(c["finals"]),
            "curve": digest(c["curve"]),
        }
        for c in cells
    }


def differences(run: Run, reference: dict[str, dict[str, Any]]) -> list[str]:
    """Every way the run's cells differ from the stored ones (empty when identical)."""
    got = cell_digests(run.cells)
    problems = [f"{key}: missing" for key in reference if key not in got]
    problems += [f"{key}: not in the stored run" for key in got if key not in reference]
    for key in sorted(set(got) & set(reference)):
        changed = [name for name, value in reference[key].items() if got[key][name] != value]
        if changed:
            problems.append(f"{key}: {', '.join(changed)} differ")
    return problems


def load() -> str:
    return "load average " + " ".join(f"{value:.2f}" for value in os.getloadavg())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--iterations", type=int, help="fewer iterations (default: 20000)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--measure", nargs="+", choices=sorted(MEASUREMENTS))
    parser.add_argument("--reference-from", help="store this pathplan bench JSON's digests")
    args = parser.parse_args()
    stored = json.loads(REFERENCE.read_text()) if REFERENCE.exists() else {}
    if args.reference_from:
        payload = json.loads(Path(args.reference_from).read_text())
        settings = Settings(payload["settings"]["iterations"], args.jobs)
        stored[settings.key] = cell_digests(payload["cells"])
        REFERENCE.write_text(json.dumps(stored, indent=1, sort_keys=True) + "\n")
        print(f"stored {len(payload['cells'])} cells as {settings.key!r} in {REFERENCE}")
        return 0
    settings = Settings(args.iterations, args.jobs)
    reference = stored.get(settings.key)
    failed = False
    for name in args.measure or list(MEASUREMENTS):
        print(f"{name}: {settings.key}, jobs={settings.jobs}; before: {load()}", flush=True)
        run = MEASUREMENTS[name](settings)
        cpu = "" if run.cpu_s is None else f", CPU {run.cpu_s:.1f} s"
        print(f"{name}: wall time {run.wall_s:.1f} s{cpu}; after: {load()}")
        if reference is None:
            print(f"{name}: no stored run for {settings.key!r}, results not checked")
            continue
        problems = differences(run, reference)
        failed = failed or bool(problems)
        verdict = "identical to the stored run" if not problems else "DIFFERENT from the stored run"
        print(f"{name}: {len(run.cells)} cells {verdict}")
        for problem in problems:
            print(f"  {problem}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
