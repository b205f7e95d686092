"""Build the repository's Dockerfile with podman, run it, and run the integration tests on it.

Skipped where podman or the local base image is missing (``.ci/podman-setup`` makes both),
unless ``PLANNER_REQUIRE_CONTAINER=1``, as in ``.ci/run``, where a skip would hide a failure.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
import uuid
from pathlib import Path

import httpx
import pytest

from tests.live import free_port

ROOT = Path(__file__).resolve().parents[1]
BASE = os.environ.get("PLANNER_CONTAINER_BASE", "localhost/python-base:3.11")

pytestmark = [pytest.mark.container, pytest.mark.slow]


def _unavailable(reason: str) -> None:
    if os.environ.get("PLANNER_REQUIRE_CONTAINER") == "1":
        pytest.fail(reason)
    pytest.skip(reason)


def _podman(*args: str, timeout: float = 900) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["podman", *args], capture_output=True, text=True, timeout=timeout)


def test_image_builds_runs_and_passes_the_integration_tests(
    capsys: pytest.CaptureFixture[str],
) -> None:
    if shutil.which("podman") is None:
        _unavailable("podman is not installed")
    if _podman("image", "exists", BASE).returncode != 0:
        _unavailable(f"base image {BASE} is missing (run .ci/podman-setup)")
    tag = f"localhost/pathplan-test:{uuid.uuid4().hex[:8]}"
    started = time.monotonic()
    build = _podman(
        "build",
        "--format",
        "docker",
        "--isolation=chroot",
        "-v",
        "/etc/ssl/certs:/etc/ssl/certs:ro",
        "--env",
        "PIP_CERT=/etc/ssl/certs/ca-certificates.crt",
        "--build-arg",
        f"BASE={BASE}",
        "-t",
        tag,
        str(ROOT),
    )
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    build_s = time.monotonic() - started
    size = int(_podman("image", "inspect", "--format", "{{.Size}}", tag).stdout.strip())
    name = f"pathplan-{uuid.uuid4().hex[:8]}"
    port = free_port()
    try:
        run = _podman("run", "-d", "--rm", "-p", f"127.0.0.1:{port}:8000", "--name", name, tag)
        assert run.returncode == 0, run.stderr
        started = time.monotonic()
        base_url = f"http://127.0.0.1:{port}"
        while time.monotonic() - started < 120:
            try:
                if httpx.get(base_url + "/readyz", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.1)
        else:
            pytest.fail("container not ready within 120 s: " + _podman("logs", name).stderr[-2000:])
        healthy_s = time.monotonic() - started
        health = _podman("healthcheck", "run", name, timeout=60)
        assert health.returncode == 0, health.stdout + health.stderr
        user = _podman("exec", name, "id", "-u").stdout.strip()
        assert user == "10001"
        tests = subprocess.run(
            [
                sys.executable,
                "-m",
                "pytest",
                "-q",
                "-p",
                "no:cacheprovider",
                "tests/test_integration.py",
                "tests/test_client.py",
            ],
            cwd=ROOT,
            env={**os.environ, "PLANNER_BASE_URL": base_url},
            capture_output=True,
            text=True,
            timeout=900,
        )
        with capsys.disabled():
            print(
                f"\ncontainer: image {tag} {size / 1e6:.0f} MB, built in {build_s:.1f} s, "
                f"healthy {healthy_s:.1f} s after start; integration tests against it: "
                f"{tests.stdout.strip().splitlines()[-1]}"
            )
        assert tests.returncode == 0, tests.stdout[-4000:] + tests.stderr[-2000:]
    finally:
        _podman("rm", "-f", name)
        _podman("rmi", "-f", tag)
