"""tools/check_path.py, the independent path checker: it finds collisions, thin clearance,
curvature jumps and a path that is not its curve, and uses none of planner_core."""

from __future__ import annotations

import ast
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planner_core.contract import PlanResult
from planner_core.maps import read_map_server_occupancy
from planner_core.planning import PlanSettings, plan

ROOT = Path(__file__).resolve().parents[1]
TOOL = ROOT / "tools" / "check_path.py"
TINY = ROOT / "tests" / "data" / "tiny_map.yaml"  # 3 x 2 m, a wall at x 0.4..0.6, y 0.2..0.8


def _bezier(points: list[list[float]], count: int = 200) -> np.ndarray:
    """The curve by its Bernstein form (another way than the tool's de Casteljau)."""
    control = np.asarray(points, dtype=float)
    n = len(control) - 1
    t = np.linspace(0, 1, count)[:, None]
    basis = np.hstack([math.comb(n, k) * t**k * (1 - t) ** (n - k) for k in range(n + 1)])
    return basis @ control


def _result(pieces: list[list[list[float]]], shift: float = 0.0) -> dict[str, Any]:
    path = np.vstack([_bezier(piece) for piece in pieces]) + shift
    result: dict[str, Any] = {"feasible": True, "control_points": pieces[0]}
    if len(pieces) > 1:
        result["segments"] = pieces
    result["path"] = {"x": path[:, 0].tolist(), "y": path[:, 1].tolist()}
    return result


def _check(tmp_path: Path, result: dict[str, Any], *options: str) -> tuple[int, dict[str, Any]]:
    target = tmp_path / "result.json"
    target.write_text(json.dumps({"status": "succeeded", "result": result}))  # a whole job
    run = subprocess.run(
        [sys.executable, str(TOOL), str(TINY), str(target), *options],
        capture_output=True,
        text=True,
        timeout=120,
    )
    return run.returncode, json.loads(run.stdout)


ALONG_THE_TOP = [[-0.7, 1.2], [0.1, 1.2], [0.9, 1.2], [1.6, 1.2]]  # 0.2 m from unknown space


def test_a_clear_straight_path_passes_and_its_clearance_is_exact(tmp_path: Path) -> None:
    code, verdict = _check(tmp_path, _result([ALONG_THE_TOP]), "--radius", "0.1")
    assert code == 0 and verdict["ok"], verdict
    assert verdict["path_deviation"] < 1e-6  # the path's samples lie on the rebuilt curve
    assert verdict["clearance"] == pytest.approx(0.2, abs=1e-9)  # unknown from y 1.4 and x -0.9
    assert verdict["samples"] > 2.3 / (0.05 / 20)  # dense: a twentieth of a cell apart
    code, verdict = _check(tmp_path, _result([ALONG_THE_TOP]), "--radius", "0.25")
    assert code == 1 and not verdict["clearance_ok"] and verdict["collision_free"]


def test_a_path_through_the_wall_collides(tmp_path: Path) -> None:
    through = [[-0.8, 0.5], [0.0, 0.5], [1.6, 0.5]]
    code, verdict = _check(tmp_path, _result([through]))
    assert code == 1 and not verdict["collision_free"]
    assert verdict["samples_in_blocked_or_outside"] > 0 and verdict["clearance"] == 0


def test_a_curvature_jump_at_a_joint_is_found(tmp_path: Path) -> None:
    straight = [[-0.8, 0.0], [-0.5, 0.0], [-0.2, 0.0]]
    turn = [[-0.2, 0.0], [0.1, 0.0], [0.1, 0.1]]  # same heading at the joint, curvature jumps
    code, verdict = _check(tmp_path, _result([straight, turn]))
    assert code == 1 and verdict["collision_free"] and not verdict["curvature_continuous"]
    assert verdict["joint_jumps"]["heading"] < 1e-12
    assert verdict["joint_jumps"]["curvature"] == pytest.approx(
        0.6 * 0.2 / 0.6**3
    )  # 0 to v x a / v^3


def test_a_path_that_is_not_its_curve_is_found(tmp_path: Path) -> None:
    code, verdict = _check(tmp_path, _result([ALONG_THE_TOP], shift=0.002))  # 1/25 of a cell
    assert code == 1 and not verdict["path_on_curve"] and verdict["path_deviation"] > 0.0015


def test_bad_input_exits_2(tmp_path: Path) -> None:
    code, verdict = _check(tmp_path, {"feasible": True})
    assert code == 2 and "error" in verdict


@pytest.mark.parametrize("method", ["auto", "composite", "cubic_segments"])
def test_planned_results_checked(tmp_path: Path, method: str) -> None:
    grid = read_map_server_occupancy(TINY).grid()
    settings = PlanSettings(
        seed=1, method=method, iterations=40, swarm_size=30, inflation_radius=0.1
    )
    planned = plan(grid, (-0.62, 0.47), (1.58, 0.47), settings)
    result = PlanResult.from_plan(planned).model_dump(mode="json")
    assert result["feasible"], result["message"]
    code, verdict = _check(tmp_path, result, "--radius", "0.1")
    if method == "cubic_segments":  # the comparison method: curvature jumps at its joints
        assert code == 1 and verdict["collision_free"] and verdict["clearance_ok"]
        assert not verdict["curvature_continuous"]
    else:
        assert code == 0 and verdict["ok"], verdict
        assert verdict["clearance"] >= 0.1 - 0.0025
        assert verdict["clearance"] == pytest.approx(result["min_clearance"], abs=0.01)


def test_the_checker_uses_none_of_planner_core() -> None:
    tree = ast.parse(TOOL.read_text())
    modules = {
        alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.Import)
        for alias in node.names
    }
    modules |= {node.module or "" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    roots = {name.split(".")[0] for name in modules}
    assert roots <= {"__future__", "argparse", "itertools", "json", "math", "sys", "pathlib"} | {
        "typing",
        "numpy",
        "yaml",
        "PIL",
        "scipy",
    }, roots
