"""The repository stands on its own: no tracked file names a path outside it."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# A development machine's folders, and the development folder beside the repository.
OUTSIDE = re.compile(r"/work/|/home/\w|/Users/\w|(?<![\w-])shared/(?:maps|tools|spec|paper)\b")


def _tracked_files() -> list[Path]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout: the tracked files are unknown")
    listing = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True, timeout=60
    )
    return [ROOT / name for name in listing.stdout.decode().split("\0") if name]


def test_no_tracked_file_names_a_path_outside_the_repository() -> None:
    found = []
    for path in _tracked_files():
        if path == Path(__file__).resolve() or not path.is_file():
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:  # images, maps
            continue
        for number, line in enumerate(text.splitlines(), 1):
            if OUTSIDE.search(line):
                found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()[:100]}")
    assert found == []


def test_the_pattern_finds_what_it_should() -> None:
    for line in ("see /work/main/x.yaml", "../shared/tools/check_path.py", "in shared/maps"):
        assert OUTSIDE.search(line), line
    for line in ("planner_core/maps/data/tb3_sandbox.yaml", "GET /v1/plans/../../x", "a/work"):
        assert not OUTSIDE.search(line), line
