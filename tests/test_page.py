"""The web page in a real browser: headless Chromium (Debian's package) driven by Playwright.

A live server with an API key serves the page; the tests plan case I and check what is drawn,
show the API's problem for a start in a blocked cell, enter the key, upload map_server maps
(the page's PGM and PNG reading must send exactly the map the CLI reads), and load the built-in
tb3_sandbox: the view fits its known part and the robot radius' zone is shaded
(``PLANNER_PAGE_SCREENSHOT=docs/page-tb3.png`` saves the page with its plan). Skipped when
Playwright or Chromium is missing, unless PLANNER_REQUIRE_BROWSER=1 (set by .ci/run).
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from planner_core.contract import PlanResult
from planner_core.maps import read_map_server
from tests.live import LiveServer

pytestmark = pytest.mark.integration

CHROMIUM = os.environ.get("PLANNER_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
KEY = "page-test-key"
DATA = Path(__file__).parent / "data"


def _missing_browser() -> str | None:
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install -e '.[test]')"
    if shutil.which(CHROMIUM) is None:
        return f"no Chromium at {CHROMIUM} (bash .ci/browser-setup installs it)"
    return None


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    reason = _missing_browser()
    if reason is not None:
        if os.environ.get("PLANNER_REQUIRE_BROWSER") == "1":
            pytest.fail(f"PLANNER_REQUIRE_BROWSER=1 but {reason}")
        pytest.skip(reason)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield chromium
        chromium.close()


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    live = LiveServer(tmp_path_factory.mktemp("page") / "jobs.sqlite3", PLANNER_API_KEY=KEY)
    live.start()
    with live.client(headers={"Authorization": f"Bearer {KEY}"}) as client:
        # A stored map in GET /v1/maps beside the built-ins: the page lists built-ins only.
        stored = client.post("/v1/maps", json={"width": 4, "height": 4, "blocked": [5]})
        assert stored.status_code == 201, stored.text
    yield live
    live.stop()


class Page:
    """A fresh browser context on the page, with the console's errors collected."""

    def __init__(self, browser: Any, server: LiveServer, key: str | None = KEY) -> None:
        self.context = browser.new_context(viewport={"width": 1440, "height": 860})
        if key is not None:
            self.context.add_init_script(f"localStorage.setItem('pathplan.apiKey', {key!r})")
        self.page = self.context.new_page()
        self.errors: list[str] = []
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(m.text))
        self.page.on("pageerror", lambda e: self.errors.append(f"uncaught: {e}"))
        self.page.goto(server.base_url + "/")
        self.page.wait_for_selector("body[data-ready=true]", timeout=30_000)

    def pixels(self, canvas: str, rgb: tuple[int, int, int]) -> int:
        """Pixels of a canvas within a small distance of a colour."""
        script = """([id, rgb]) => {
            const c = document.getElementById(id);
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let n = 0;
            for (let i = 0; i < d.length; i += 4) {
                if (Math.abs(d[i] - rgb[0]) + Math.abs(d[i + 1] - rgb[1]) + Math.abs(d[i + 2] - rgb[2]) < 40) n++;
            }
            return n;
        }"""
        return int(self.page.evaluate(script, [canvas, list(rgb)]))

    def map_point(
        self, x: float, y: float, extent: tuple[float, float, float, float]
    ) -> dict[str, float]:
        """Where the page draws map point (x, y) of a freshly fitted map, in canvas pixels."""
        box = self.page.locator("#map").bounding_box()
        x0, x1, y0, y1 = extent
        scale = 0.96 * min(box["width"] / (x1 - x0), box["height"] / (y1 - y0))
        return {
            "x": (x - (x0 + x1) / 2) * scale + box["width"] / 2,
            "y": ((y0 + y1) / 2 - y) * scale + box["height"] / 2,
        }

    def close(self) -> None:
        self.context.close()


RED, BLUE = (214, 39, 40), (31, 119, 180)


def test_plan_case_i_draws_both_paths(browser: Any, server: LiveServer, tmp_path: Path) -> None:
    view = Page(browser, server)
    page = view.page
    options = page.locator("#map-select option").all_inner_texts()
    built_in = ["paper_fig3", "tb3_sandbox", "100by100_10", "100by100_15"]
    assert options == [f"{name} (built-in)" for name in built_in]  # not the stored map
    methods = page.locator('[data-plan="A"][data-field="curve.method"] option').all_inner_texts()
    assert {"bezier", "cubic_segments"} <= set(methods)
    assert view.pixels("map", RED) == 0
    page.click("text=case I")
    assert page.input_value("#start-x") == "5" and page.input_value("#goal-y") == "155"
    with page.expect_request(lambda r: r.url.endswith("/events")) as stream:
        page.click("#plan")
    assert stream.value.headers["authorization"] == f"Bearer {KEY}"
    page.wait_for_selector("#verdict-A", timeout=120_000)
    page.wait_for_selector("#verdict-B", timeout=120_000)
    assert page.inner_text("#verdict-A") == "feasible"
    verdict_b = page.inner_text("#verdict-B")
    assert verdict_b == "feasible" or verdict_b.startswith("INFEASIBLE: ")
    page.wait_for_function("document.getElementById('map').dataset.pathPoints?.includes('A')")
    drawn = json.loads(page.get_attribute("#map", "data-path-points") or "{}")
    assert drawn == {"A": 1001, "B": 1001}
    assert view.pixels("map", RED) > 300 and view.pixels("map", BLUE) > 300
    assert view.pixels("kappa", RED) > 50 and view.pixels("dkappa", BLUE) > 50
    assert page.inner_text('[data-progress="A"]') == "succeeded"
    bar = page.locator('[data-progress="A"] .bar span').evaluate("e => e.style.width")
    assert bar == "100%"
    with page.expect_download() as download:
        page.click("#download-A")
    saved = tmp_path / "a.json"
    download.value.save_as(saved)
    result = PlanResult.model_validate(json.loads(saved.read_text()))
    assert result.feasible and result.seed == 1 and result.method == "bezier"
    assert len(result.path.x) == 1001 and len(result.control_points) == 7
    shown = {  # the results table shows the smoothness of the result it holds
        label: page.locator("#results tr", has=page.locator("th", has_text=label))
        .locator("td")
        .first.inner_text()
        for label in ("curvature sign changes", "bending energy")
    }
    assert shown["curvature sign changes"] == str(result.smoothness.sign_changes)
    assert result.smoothness.bending_energy is not None
    assert float(shown["bending energy"]) == pytest.approx(result.smoothness.bending_energy, 1e-3)
    assert view.errors == []
    view.close()


def test_start_in_a_blocked_cell_shows_the_api_problem(browser: Any, server: LiveServer) -> None:
    view = Page(browser, server)
    page = view.page
    page.click("#compare")
    page.click("text=case I")
    page.locator("#map").click(position=view.map_point(75, 15, (0, 160, 0, 160)))
    assert 70 <= float(page.input_value("#start-x")) < 80
    assert 10 <= float(page.input_value("#start-y")) < 20
    page.click("#plan")
    problem = page.locator("#problem")
    problem.wait_for(state="visible", timeout=30_000)
    text = problem.inner_text()
    assert "Invalid request (422)" in text and "in blocked cell 23" in text
    assert problem.locator("code").all_inner_texts() == ["body.start"]
    assert page.locator("#verdict-A").count() == 0
    assert [e for e in view.errors if "422" not in e] == []
    view.close()


def test_api_key_entered_on_the_page(browser: Any, server: LiveServer) -> None:
    view = Page(browser, server, key=None)
    page = view.page
    problem = page.locator("#problem")
    assert problem.is_visible() and "Unauthorized (401)" in problem.inner_text()
    assert page.locator("#map-select option").count() == 0
    page.fill("#api-key", KEY)
    page.press("#api-key", "Enter")
    page.wait_for_selector("#map-select option", state="attached")
    assert not problem.is_visible()
    assert (
        page.locator('[data-field="optimizer.algorithm"] option[value="improved_pso"]').count() == 2
    )
    view.close()


@pytest.mark.parametrize(
    ("yaml_name", "image"),
    [("tiny_map.yaml", "tiny_map.pgm"), ("tiny_map_png.yaml", "tiny_map.png")],
)
def test_uploaded_map_server_map(
    browser: Any, server: LiveServer, yaml_name: str, image: str
) -> None:
    view = Page(browser, server)
    page = view.page
    page.set_input_files("#map-files", [str(DATA / yaml_name), str(DATA / image)])
    page.wait_for_function("document.getElementById('map-info').textContent.startsWith('60 ×')")
    assert "60 × 40 cells of 0.05 map units, origin (-1, -0.5)" in page.inner_text("#map-info")
    page.click("#compare")
    for field, value in (
        ("start-x", "-0.62"),
        ("start-y", "0.47"),
        ("goal-x", "1.58"),
        ("goal-y", "0.47"),
    ):
        page.fill(f"#{field}", value)
    page.fill("#robot-radius", "0.1")
    page.fill('[data-plan="A"][data-field="optimizer.iterations"]', "40")
    page.fill('[data-plan="A"][data-field="optimizer.swarm_size"]', "30")
    with page.expect_request(lambda r: r.url.endswith("/v1/plans") and r.method == "POST") as sent:
        page.click("#plan")
    body = sent.value.post_data_json
    assert body["map"] == {
        **read_map_server(DATA / yaml_name),
        "occupied_threshold": 50,
        "unknown_is_blocked": True,
    }
    assert body["start"] == {"x": -0.62, "y": 0.47} and body["search"] == {"inflation_radius": 0.1}
    page.wait_for_selector("#verdict-A", timeout=120_000)
    assert page.inner_text("#verdict-A") == "feasible"
    assert view.errors == []
    view.close()


FREE_RGB, INFLATED_RGB = (255, 255, 255), (247, 212, 190)


def test_builtin_tb3_sandbox_fills_the_view_with_its_inflated_zone(
    browser: Any, server: LiveServer
) -> None:
    view = Page(browser, server)
    page = view.page
    page.select_option("#map-select", "builtin:tb3_sandbox")
    page.wait_for_function("document.getElementById('map-info').textContent.startsWith('384 ×')")
    assert page.input_value("#robot-radius") == "0.22"  # the map's robot radius
    assert page.input_value("#start-x") == "-0.775" and page.input_value("#goal-y") == "-1.725"
    page.wait_for_timeout(300)
    canvas = page.locator("#map").evaluate("c => c.width * c.height")
    known = view.pixels("map", FREE_RGB) + view.pixels("map", INFLATED_RGB)
    # The known part (8773 of 147456 cells: a 6 % island if the whole grid were fitted) fills it.
    assert known > 0.3 * canvas, (known, canvas)
    shaded = view.pixels("map", INFLATED_RGB)
    assert shaded > 0.05 * canvas
    page.fill("#robot-radius", "0")
    page.wait_for_timeout(300)
    assert view.pixels("map", INFLATED_RGB) == 0
    page.fill("#robot-radius", "0.22")
    page.click("#compare")  # one plan
    with page.expect_request(lambda r: r.url.endswith("/v1/plans") and r.method == "POST") as sent:
        page.click("#plan")
    body = sent.value.post_data_json
    assert body["map"] == {"builtin": "tb3_sandbox"}
    assert body["search"] == {"inflation_radius": 0.22}
    page.wait_for_selector("#verdict-A", timeout=120_000)
    assert page.inner_text("#verdict-A") == "feasible"
    page.wait_for_function("document.getElementById('map').dataset.pathPoints?.includes('A')")
    assert view.pixels("map", RED) > 200
    target = os.environ.get("PLANNER_PAGE_SCREENSHOT")
    if target:
        page.wait_for_timeout(300)
        page.screenshot(path=target)
    assert view.errors == []
    view.close()
