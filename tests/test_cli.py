"""The ``pathplan`` CLI: every map input kind, --out as the API's PlanResult, exit codes, plots.

Plans here are small (the built-in 16 x 16 map, the 60 x 40 map_server map in tests/data, few
iterations) so the tests stay quick on a shared machine.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from planner_core.cli import collision_spans, main
from planner_core.contract import PlanRequest, PlanResult, prepare_plan
from planner_core.maps import read_map_server
from planner_core.planning import plan

DATA = Path(__file__).parent / "data"
QUICK = ["--set", "optimizer.iterations=30", "--set", "optimizer.swarm_size=20"]
TINY = ["--start=-0.62,0.47", "--goal", "1.58,0.47", "--seed", "1"]
TINY += ["--set", "optimizer.iterations=40", "--set", "optimizer.swarm_size=30"]


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(["plan", *argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _result(path: Path) -> PlanResult:
    return PlanResult.model_validate(json.loads(path.read_text()))


def test_builtin_map_out_is_the_api_result(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "result.json"
    code, text, _ = _run(
        capsys,
        "--map",
        "paper_fig3",
        "--start",
        "5,5",
        "--goal",
        "155,155",
        "--seed",
        "1",
        "--out",
        str(out),
        *QUICK,
    )
    assert code == 0 and "feasible" in text and "J " in text and "length" in text
    result = _result(out)
    assert result.feasible and result.seed == 1 and len(result.path.t) == 1001
    request = PlanRequest.model_validate(
        {
            "map": {"builtin": "paper_fig3"},
            "start": {"x": 5, "y": 5},
            "goal": {"x": 155, "y": 155},
            "optimizer": {"seed": 1, "iterations": 30, "swarm_size": 20},
        }
    )
    prepared = prepare_plan(request)
    expected = PlanResult.from_plan(
        plan(prepared.grid, prepared.start, prepared.goal, prepared.settings), request.kinematics
    ).model_dump(mode="json")
    written = json.loads(out.read_text())
    assert set(written) == set(PlanResult.model_fields)
    for key in ("control_points", "path", "cost", "curvature_derivative_ds", "violations"):
        assert written[key] == expected[key]


@pytest.mark.parametrize("yaml_name", ["tiny_map.yaml", "tiny_map_png.yaml"])
def test_map_server_map(yaml_name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "result.json"
    code, text, _ = _run(
        capsys,
        "--map",
        str(DATA / yaml_name),
        *TINY,
        "--set",
        "search.inflation_radius=0.1",
        "--out",
        str(out),
    )
    assert code == 0, text
    result = _result(out)
    assert result.feasible and result.min_clearance is not None and result.min_clearance >= 0.1
    assert result.control_points[0] == [-0.62, 0.47] and result.control_points[-1] == [1.58, 0.47]
    # the path goes around the block in the middle (x 0.4..0.6, y 0.15..0.75)
    middle = [y for x, y in zip(result.path.x, result.path.y, strict=True) if 0.4 <= x <= 0.6]
    assert middle and all(y > 0.75 or y < 0.15 for y in middle)


def test_map_server_reads_as_ros_occupancy_grid() -> None:
    pgm, png = (read_map_server(DATA / name) for name in ("tiny_map.yaml", "tiny_map_png.yaml"))
    assert pgm == png
    info, data = pgm["info"], pgm["data"]
    assert info == {"resolution": 0.05, "width": 60, "height": 40, "origin": {"x": -1.0, "y": -0.5}}
    assert data.count(100) == 12 * 4 and data.count(-1) == 2 * 60 * 2 + 2 * 36 * 2
    # row 0 of the data is the bottom of the map (the image's last row): unknown
    assert data[:60] == [-1] * 60 and data[2 * 60 + 2] == 0


def test_map_json_object(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    map_file = tmp_path / "map.json"
    rows = [[0] * 12 for _ in range(8)]
    for row in range(0, 4):
        rows[row][6] = 1
    map_file.write_text(json.dumps({"occupancy": rows, "cell_size": 0.5}))
    out = tmp_path / "result.json"
    code, text, _ = _run(
        capsys,
        "--map",
        str(map_file),
        "--start",
        "0.7,0.7",
        "--goal",
        "5.3,0.7",
        "--seed",
        "2",
        *QUICK,
        "--out",
        str(out),
    )
    assert code == 0, text
    assert _result(out).feasible


def test_whole_request_with_settings(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    request = tmp_path / "request.json"
    request.write_text(
        json.dumps(
            {
                "map": {"builtin": "paper_fig3"},
                "start": {"x": 155, "y": 5},
                "goal": {"x": 5, "y": 155},
                "optimizer": {"seed": 4, "iterations": 30, "swarm_size": 20},
                "kinematics": {"wheel_base": 0.3, "speed": 1.0},
            }
        )
    )
    out = tmp_path / "result.json"
    code, _, _ = _run(
        capsys,
        "--request",
        str(request),
        "--set",
        "curve.control_points=9",
        "--set",
        "curve.samples=301",
        "--out",
        str(out),
    )
    result = _result(out)
    assert code == (0 if result.feasible else 1)
    assert result.attempts[0].control_point_count == 9 and len(result.path.x) == 301
    assert result.seed == 4 and result.wheels is not None and len(result.wheels.speed) == 301


def test_compare_writes_both_results_and_a_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, other, figure = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "plan.png"
    code, text, _ = _run(
        capsys,
        "--case",
        "I",
        "--seed",
        "1",
        *QUICK,
        "--compare",
        "--out",
        str(out),
        "--compare-out",
        str(other),
        "--plot",
        str(figure),
    )
    assert code in (0, 1) and "cubic_segments + mdpso" in text and "joints" in text
    # auto: the paper's single curve, or the composite one where that curve wiggles
    assert _result(out).method in ("bezier", "composite")
    assert _result(other).method == "cubic_segments"
    assert code == (0 if _result(out).feasible and _result(other).feasible else 1)
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and figure.stat().st_size > 20_000


def test_svg_plot_of_a_map_server_map(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    figure = tmp_path / "plan.svg"
    code, text, _ = _run(capsys, "--map", str(DATA / "tiny_map.yaml"), *TINY, "--plot", str(figure))
    assert code in (0, 1) and f"plot: {figure}" in text
    svg = figure.read_text()
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg and "tiny_map.yaml" in svg


def test_infeasible_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    code, text, _ = _run(
        capsys,
        "--case",
        "I",
        "--paper",
        "--seed",
        "3",
        "--set",
        "optimizer.iterations=1",
        "--set",
        "optimizer.swarm_size=2",
    )
    assert code == 1 and "INFEASIBLE" in text and "collides for t in [" in text


def test_no_free_path_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    map_file = tmp_path / "walled.json"
    map_file.write_text(json.dumps({"width": 5, "height": 3, "blocked": [2, 7, 12]}))
    code, text, _ = _run(capsys, "--map", str(map_file), "--start", "0.5,0.5", "--goal", "4.5,0.5")
    assert code == 1 and text.startswith("no path:")


def test_collision_spans_join_contiguous_ranges() -> None:
    violations = [(0.1, 0.2, 5), (0.2, 0.3, 6), (0.5, 0.6, -1)]
    assert collision_spans(violations) == [(0.1, 0.3, [5, 6]), (0.5, 0.6, [-1])]


@pytest.fixture(scope="module")
def api(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    from fastapi.testclient import TestClient

    from service.main import create_app
    from service.settings import Settings

    db = str(tmp_path_factory.mktemp("cli-api") / "jobs.sqlite3")
    with TestClient(create_app(Settings(db=db, workers=1))) as client:  # type: ignore[call-arg]
        yield client


BAD_INPUTS = [
    (["--case", "I", "--start", "75,15"], {}, "body.start"),
    (["--case", "I", "--set", "curve.nope=1"], {"curve": {"nope": 1}}, "body.curve.nope"),
    (
        ["--case", "I", "--set", "curve.control_points=2"],
        {"curve": {"control_points": 2}},
        "body.curve.control_points",
    ),
    (
        ["--case", "I", "--set", "curve.control_points=30"],
        {"curve": {"control_points": 30}},
        "body.curve.control_points",
    ),
    (
        ["--case", "I", "--set", "curve.method=spline"],
        {"curve": {"method": "spline"}},
        "body.curve.method",
    ),
    (
        ["--case", "I", "--set", 'optimizer.options={"nope": 7}'],
        {"optimizer": {"options": {"nope": 7}}},
        "body.optimizer.options",
    ),
    (
        ["--case", "I", "--set", "search.inflation_radius=-1"],
        {"search": {"inflation_radius": -1}},
        "body.search.inflation_radius",
    ),
    (
        ["--case", "I", "--set", 'weights.length="a"'],
        {"weights": {"length": "a"}},
        "body.weights.length",
    ),
]


@pytest.mark.parametrize(
    ("argv", "overrides", "field"),
    BAD_INPUTS,
    ids=[b[2] + str(i) for i, b in enumerate(BAD_INPUTS)],
)
def test_bad_input_exits_2_naming_the_field_as_the_api(
    argv: list[str],
    overrides: dict[str, Any],
    field: str,
    api: Any,
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, text, error = _run(capsys, *argv)
    assert code == 2 and text == ""
    named = [line.strip().split(":")[0] for line in error.splitlines()[1:]]
    assert field in named, error
    body: dict[str, Any] = {
        "map": {"builtin": "paper_fig3"},
        "start": {"x": 75, "y": 15} if field == "body.start" else {"x": 5, "y": 5},
        "goal": {"x": 155, "y": 155},
        **overrides,
    }
    response = api.post("/v1/plans", params={"validate_only": "true"}, json=body)
    assert response.status_code in (413, 422)
    problem = response.json()
    assert named == [p["name"] for p in problem["invalid_params"]]
    assert problem["title"] in error.splitlines()[0]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--map", "missing.yaml", "--start", "1,1", "--goal", "2,2"], "cannot read missing.yaml"),
        (["--map", "nowhere", "--start", "1,1", "--goal", "2,2"], "body.map.builtin.builtin"),
        (["--map", str(DATA / "tiny_map.pgm")], "not a built-in map"),
        (["--request", "missing.json"], "missing.json"),
        (["--map", "paper_fig3"], "body.start: Field required"),
        (["--case", "II", "--map", str(DATA / "tiny_map.yaml")], "needs a built-in map"),
        (
            ["--case", "I", "--set", "curve.method=bezier", "--set", "curve.method.x=1"],
            "body.curve.method is not a group",
        ),
    ],
)
def test_unreadable_or_incomplete_input_exits_2(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, error = _run(capsys, *argv)
    assert code == 2 and message in error, error


def test_bad_option_syntax_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["plan", "--case", "I", "--start", "5;5"])
    assert exit_info.value.code == 2 and "--start" in capsys.readouterr().err


def test_whole_request_passed_as_map_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    request = tmp_path / "req.json"
    request.write_text(json.dumps({"map": {"builtin": "paper_fig3"}, "start": {"x": 5, "y": 5}}))
    code, _, error = _run(capsys, "--map", str(request))
    assert code == 2 and "--request" in error


def test_bench_table_json_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    results, figure = tmp_path / "bench.json", tmp_path / "curves.png"
    code = main(
        [
            "bench",
            "--preset",
            "quick",
            "--algorithms",
            "improved_pso",
            "pso_ldiw",
            "--functions",
            "sphere",
            "--iterations",
            "20",
            "--repetitions",
            "2",
            "--jobs",
            "1",
            "--json",
            str(results),
            "--plot",
            str(figure),
        ]
    )
    text = capsys.readouterr().out
    assert code == 0 and "Sphere" in text and "Rate" in text
    cells = json.loads(results.read_text())["cells"]
    assert [c["algorithm"] for c in cells] == ["improved_pso", "pso_ldiw"]
    assert figure.read_bytes()[:4] == b"\x89PNG"


BLOCK_WEB = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {"fastapi", "uvicorn", "starlette", "httpx", "pydantic_settings"}:
            raise ModuleNotFoundError(f"blocked {name}")
        return None
sys.meta_path.insert(0, Block())
from planner_core.cli import main
code = main(["plan", "--case", "I", "--seed", "1", "--set", "optimizer.iterations=20"])
heavy = sorted(m for m in ("matplotlib", "fastapi", "uvicorn", "starlette") if m in sys.modules)
print("loaded:", heavy)
raise SystemExit(code)
"""


def test_cli_runs_without_the_service_extra() -> None:
    """FastAPI, uvicorn, httpx and pydantic-settings made unimportable: the CLI still plans."""
    done = subprocess.run(
        [sys.executable, "-c", BLOCK_WEB], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode in (0, 1), done.stderr
    assert "feasible" in done.stdout.lower() and "loaded: []" in done.stdout


def test_a_start_heading_and_the_nav_msgs_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    nav = tmp_path / "path.json"
    code, text, _ = _run(
        capsys,
        "--map",
        "paper_fig3",
        "--start=5,5,0.5",
        "--goal=155,155,1.0",
        "--seed",
        "1",
        "--nav-path",
        str(nav),
        "--set",
        "ros.frame_id=odom",
        *QUICK,
    )
    assert code == 0 and f"nav_msgs/Path: {nav}" in text
    path = json.loads(nav.read_text())
    assert path["header"]["frame_id"] == "odom"
    first = path["poses"][0]["pose"]
    assert first["position"] == {"x": 5.0, "y": 5.0, "z": 0.0}
    assert first["orientation"]["z"] == pytest.approx(math.sin(0.25), abs=1e-12)
    with pytest.raises(SystemExit) as bad:
        main(["plan", "--map", "paper_fig3", "--start", "5,5,1,2", "--goal", "9,9"])
    assert bad.value.code == 2 and "x,y or x,y,heading" in capsys.readouterr().err
