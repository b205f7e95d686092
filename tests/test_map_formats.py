"""Map formats: map_server YAML (PyYAML) and images (Pillow) in map_server's three modes,
nav_msgs/OccupancyGrid and nav2_msgs/Costmap messages, and the built-in maps."""

from __future__ import annotations

import base64
import hashlib
import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scipy import ndimage

from planner_core.contract import PlanRequest, RequestError, build_map
from planner_core.maps import (
    BUILTIN_MAPS,
    MapError,
    costmap_grid,
    map_object,
    map_server_occupancy,
    read_map_server,
    read_map_server_occupancy,
)

# One image row of grey levels (row 0 is the top of the map), as map_server reads them.
LEVELS = [0, 50, 100, 128, 205, 254, 255]
HEADER = "resolution: 0.5\norigin: [0.0, 0.0, 0.0]\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"


def _png(array: np.ndarray, mode: str | None = None) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(array, mode).save(buffer, format="PNG")
    return buffer.getvalue()


def _values(yaml: str, image: bytes) -> list[int]:
    return map_server_occupancy(yaml, image).values.reshape(-1).tolist()


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        ("negate: 0\n", [100, 100, -1, -1, -1, 0, 0]),  # occ = 1 - v/255: > 0.65, < 0.196
        ("negate: 1\n", [0, -1, -1, -1, 100, 100, 100]),  # occ = v/255
        ("negate: 0\nmode: trinary\n", [100, 100, -1, -1, -1, 0, 0]),
        ("negate: 0\nmode: scale\n", [100, 100, 91, 67, 0, 0, 0]),  # rint((occ - free) / ...)
        ("negate: 0\nmode: raw\n", [0, 50, 100, -1, -1, -1, -1]),  # the level itself, 0..100
        ("negate: 1\nmode: raw\n", [0, 50, 100, -1, -1, -1, -1]),  # raw ignores negate
    ],
)
def test_map_server_modes_and_negate(extra: str, expected: list[int]) -> None:
    image = _png(np.array([LEVELS], dtype=np.uint8))
    assert _values(HEADER + extra, image) == expected


def test_alpha_as_map_server_reads_it() -> None:
    # grey, alpha: opaque black, transparent black, transparent white, opaque white
    pixels = np.array([[[0, 255], [0, 0], [255, 0], [255, 255]]], dtype=np.uint8)
    image = _png(pixels, "LA")
    # trinary: the alpha level joins the mean, (3 grey + alpha) / 4
    assert _values(HEADER + "negate: 0\n", image) == [100, 100, -1, 0]
    # scale: a pixel that is not opaque is unknown
    assert _values(HEADER + "negate: 0\nmode: scale\n", image) == [100, -1, -1, 0]


def test_every_image_format_map_server_reads_gives_one_map() -> None:
    grey = np.array([[0, 254, 205], [254, 254, 0]], dtype=np.uint8)
    images = {
        "pgm": b"P5\n# a comment\n3 2\n255\n" + grey.tobytes(),
        "ascii pgm": b"P2\n3 2\n255\n" + " ".join(map(str, grey.reshape(-1))).encode(),
        "png": _png(grey),
        "16-bit png": _png(grey.astype(np.uint16) * 257),
        "rgb png": _png(np.repeat(grey[..., None], 3, axis=-1)),
    }
    for fmt in ("BMP", "TIFF", "GIF"):
        buffer = io.BytesIO()
        Image.fromarray(grey).save(buffer, format=fmt)
        images[fmt] = buffer.getvalue()
    yaml = HEADER + "negate: 0\n"
    expected = [[0, 0, 100], [100, 0, -1]]  # flipped: grid row 0 is the image's bottom row
    for name, image in images.items():
        assert map_server_occupancy(yaml, image).values.tolist() == expected, name


def test_yamls_the_old_line_parser_got_wrong(tmp_path: Path) -> None:
    """A quoted image name with '#', the document as one flow mapping, and a multi-line origin:
    the old parser cut lines at the first '#' and ':' and read lists only on one line."""
    grey = np.array([[0, 254]], dtype=np.uint8)
    (tmp_path / "map #2.png").write_bytes(_png(grey))
    documents = {
        "quoted.yaml": "image: 'map #2.png'  # the name has a hash\nresolution: 0.5\n"
        "origin: [-1.0, 2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
        "flow.yaml": '{image: "map #2.png", resolution: 0.5, origin: [-1.0, 2.0, 0], '
        "negate: false, occupied_thresh: 0.65, free_thresh: 0.196}\n",
        "multiline.yaml": 'image: "map #2.png"\nresolution: 0.5\norigin:\n  - -1.0\n  - 2.0\n'
        "  - 0.0\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
        "folded.yaml": 'image: "map #2.png"\nresolution: 0.5\norigin: [-1.0,\n    2.0, 0.0]\n'
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n",
    }
    for name, text in documents.items():
        (tmp_path / name).write_text(text)
        message = read_map_server(tmp_path / name)
        assert message["info"]["origin"] == {"x": -1.0, "y": 2.0}, name
        assert message["info"]["resolution"] == 0.5 and message["data"] == [100, 0], name


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("image: m.png\norigin: [0, 0, 0]\nnegate: 0\n", ["bad.yaml", "'resolution'"]),
        ("image: m.png\nresolution: fine\n", ["bad.yaml", "resolution", "'fine'"]),
        ("image: m.png\nresolution: 1\norigin: {x: 0, y: 0}\n", ["bad.yaml", "origin"]),
        ("image: m.png\nresolution: 1\norigin: [0, 0]\n", ["bad.yaml", "origin", "[x, y, yaw]"]),
        ("image: m.png\nresolution: 1\norigin: [0, 0, 1.5]\n", ["bad.yaml", "rotated"]),
        (HEADER + "image: m.png\n", ["bad.yaml", "'negate'"]),
        (HEADER + "image: m.png\nnegate: 0\nmode: fuzzy\n", ["bad.yaml", "mode", "'fuzzy'"]),
        ("image: [m.png\n", ["bad.yaml", "not valid YAML"]),
        ("- image: m.png\n", ["bad.yaml", "mapping"]),
    ],
)
def test_yaml_errors_name_the_file_and_the_field(tmp_path: Path, text: str, words: list) -> None:
    (tmp_path / "bad.yaml").write_text(text)
    with pytest.raises(MapError) as error:
        read_map_server(tmp_path / "bad.yaml")
    assert error.value.field == "yaml"
    assert all(word in str(error.value) for word in words), str(error.value)


def test_image_errors_name_the_file(tmp_path: Path) -> None:
    yaml = tmp_path / "map.yaml"
    yaml.write_text(HEADER + "negate: 0\nimage: gone.pgm\n")
    with pytest.raises(MapError) as error:
        read_map_server(yaml)
    assert error.value.field == "image" and "gone.pgm" in str(error.value)
    (tmp_path / "gone.pgm").write_bytes(b"P5\nwide tall\n255\n")
    with pytest.raises(MapError) as error:
        read_map_server(yaml)
    assert error.value.field == "image" and "gone.pgm" in str(error.value)
    (tmp_path / "gone.pgm").write_bytes(b"P5\n100 100\n255\n" + bytes(10_000))
    with pytest.raises(MapError) as error:
        read_map_server_occupancy(yaml, max_cells=9_999)
    assert error.value.field == "map.cells"


COSTS = [0, 1, 128, 252, 253, 254, 255]
ENDS = {"start": {"x": -0.75, "y": 2.25}, "goal": {"x": 0.75, "y": 2.25}}


def _costmap(data: object, **extra: object) -> dict:
    pose = {"position": {"x": -1.0, "y": 2.0, "z": 0.0}, "orientation": {"w": 1.0}}
    metadata = {"resolution": 0.5, "size_x": 7, "size_y": 1, "origin": pose, "layer": "master"}
    return {"header": {"frame_id": "map"}, "metadata": metadata, "data": data, **extra}


def test_costmap_lethal_and_inscribed_blocked_unknown_as_asked() -> None:
    grid = costmap_grid(_costmap(COSTS))
    assert grid.blocked.tolist() == [[False, False, False, False, True, True, True]]
    assert grid.origin == (-1.0, 2.0) and grid.cell_size == 0.5
    lenient = costmap_grid(_costmap(COSTS), unknown_is_blocked=False)
    assert lenient.blocked.tolist() == [[False, False, False, False, True, True, False]]
    strict = costmap_grid(_costmap(COSTS), occupied_threshold=128, unknown_is_blocked=False)
    assert strict.blocked.tolist() == [[False, False, True, True, True, True, False]]
    rosbridge = _costmap(base64.b64encode(bytes(COSTS)).decode())  # uint8[] as rosbridge sends
    assert np.array_equal(costmap_grid(rosbridge).blocked, grid.blocked)


def test_costmap_through_the_request_model() -> None:
    message = _costmap(COSTS, unknown_is_blocked=False, occupied_threshold=254)
    request = PlanRequest.model_validate({"map": message, **ENDS})
    grid = build_map(request.map)
    assert grid.blocked.tolist() == [[False, False, False, False, False, True, False]]
    for bad, field in (
        (_costmap([0] * 6), "body.map.data"),
        (_costmap([*COSTS[:-1], 256]), "body.map.data"),
        (_costmap("not base64!"), "body.map.data"),
    ):
        with pytest.raises(RequestError) as error:
            build_map(PlanRequest.model_validate({"map": bad, **ENDS}).map)
        assert getattr(error.value, "field", None) == field, error.value
    turned = _costmap(COSTS)
    turned["metadata"]["origin"]["orientation"] = {"z": 0.38, "w": 0.92}
    with pytest.raises(RequestError, match="rotated"):
        build_map(PlanRequest.model_validate({"map": turned, **ENDS}).map)


def test_builtin_maps_are_read_lazily() -> None:
    script = (
        "import planner_core, service.main\n"
        "from planner_core.maps import BUILTIN_MAPS\n"
        "assert not any('occupancy' in b.__dict__ for b in BUILTIN_MAPS.values())\n"
    )
    subprocess.run([sys.executable, "-c", script], check=True, timeout=120)


def test_shipped_ros_maps_and_their_cases() -> None:
    sizes = {"tb3_sandbox": 384, "100by100_10": 2000, "100by100_15": 2000}
    for name, size in sizes.items():
        builtin = BUILTIN_MAPS[name]
        assert builtin.yaml is not None and builtin.yaml.is_file()
        assert map_object(name) == {"builtin": name}
        grid = builtin.grid
        assert (grid.width, grid.height, grid.cell_size) == (size, size, 0.05)
        assert builtin.robot_radius == 0.22 and "Apache-2.0" in builtin.source
        # the case: both ends free on the map inflated by the radius, and connected there
        free = ~grid.inflate(builtin.robot_radius).blocked
        labels, _ = ndimage.label(free, structure=np.ones((3, 3)))
        (start, goal) = builtin.cases["nav2"]
        cells = [int(grid.cell_of(*point)) for point in (start, goal)]
        ends = [labels.reshape(-1)[cell] for cell in cells]
        assert ends[0] > 0 and ends[0] == ends[1], name
    tb3 = BUILTIN_MAPS["tb3_sandbox"].occupancy.values
    assert np.count_nonzero(tb3 == -1) == 138_683 and np.count_nonzero(tb3 == 100) == 870
    pixels = np.asarray(Image.open(BUILTIN_MAPS["100by100_10"].yaml.with_suffix(".png")))
    digest = "3b5610bd88241c1752bbd8a59aedb6a03379f41a1308215e265801be09764826"
    assert hashlib.sha256(pixels.tobytes()).hexdigest() == digest  # as data/README.md says


def test_trinary_png_reads_back_as_the_same_values() -> None:
    occupancy = BUILTIN_MAPS["tb3_sandbox"].occupancy
    again = map_server_occupancy(HEADER + "negate: 0\n", occupancy.trinary_png())
    assert np.array_equal(again.values, occupancy.values)


def test_the_example_files_are_valid_requests_and_maps() -> None:
    examples = Path(__file__).resolve().parents[1] / "examples"
    request = PlanRequest.model_validate_json((examples / "req.json").read_text())
    assert build_map(request.map).name == "paper_fig3"
    grids = {}
    for name in ("occupancy-grid.json", "costmap.json"):
        spec = map_object(str(examples / name))
        ends = {"start": {"x": 0.3, "y": 0.5}, "goal": {"x": 1.6, "y": 0.5}}
        grids[name] = build_map(PlanRequest.model_validate({"map": spec, **ends}).map)
    room, costmap = grids["occupancy-grid.json"], grids["costmap.json"]
    assert (room.width, room.height) == (costmap.width, costmap.height) == (40, 30)
    # the costmap blocks the same wall and unknown strip, and its inscribed ring (0.1 m) besides
    assert not np.any(room.blocked & ~costmap.blocked)
    assert costmap.blocked.sum() > room.blocked.sum()
    assert not np.any(costmap.blocked & ~room.inflate(0.1 + 0.05).blocked)
