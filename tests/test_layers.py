"""The layering, read from the source with ``ast``: every import counts (type-checking ones and
those inside functions too). No import cycle among planner_core and service modules;
planner_core imports nothing of the web; its layers import one way; modules and functions stay
short."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("planner_core", "service")
WEB = {"service", "fastapi", "starlette", "sse_starlette", "uvicorn"}
# planner_core's layers, lowest first; a module may import its own layer and those below.
LAYERS = {
    "geometry": 0,
    "maps": 1,
    "optimize": 2,
    "planning": 3,
    "contract": 4,
    "cli": 5,
    "plots": 5,
}
SURFACE = "planner_core"  # its __init__: the public surface above the layers (exempt)
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 120


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@cache
def _sources() -> dict[str, Path]:
    """Every module of the two packages by dotted name."""
    return {
        _module_name(path): path
        for package in PACKAGES
        for path in sorted((ROOT / package).rglob("*.py"))
    }


def _imported(node: ast.Import | ast.ImportFrom, module: str, is_package: bool) -> Iterator[str]:
    """The dotted names an import statement names: modules, or packages and their members."""
    if isinstance(node, ast.Import):
        yield from (alias.name for alias in node.names)
        return
    if node.level:
        anchor = module.split(".") if is_package else module.split(".")[:-1]
        anchor = anchor[: len(anchor) - node.level + 1]
        base = ".".join([*anchor, node.module] if node.module else anchor)
    else:
        base = node.module or ""
    if base == "__future__":
        return
    for alias in node.names:
        yield f"{base}.{alias.name}"


@cache
def _imports() -> dict[str, set[str]]:
    """Each module's imports: our modules by name (``from pkg import name`` is ``pkg.name``
    when that is a module, else ``pkg``), other libraries by their top-level name."""
    modules = _sources()
    graph: dict[str, set[str]] = {}
    for module, path in modules.items():
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if not isinstance(node, ast.Import | ast.ImportFrom):
                continue
            for name in _imported(node, module, path.name == "__init__.py"):
                parts = name.split(".")
                ours = [".".join(parts[:n]) for n in range(len(parts), 0, -1)]
                target = next((m for m in ours if m in modules), parts[0])
                if target != module:
                    targets.add(target)
        graph[module] = targets
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for successor in graph.get(node, ()):
            if successor not in graph:
                continue
            if successor not in index:
                visit(successor)
                low[node] = min(low[node], low[successor])
            elif successor in on_stack:
                low[node] = min(low[node], index[successor])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def _layer(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] != SURFACE:
        return None
    if len(parts) == 1:
        return max(LAYERS.values())
    return LAYERS.get(parts[1])


def test_the_import_graph_is_read() -> None:
    graph = _imports()
    assert "planner_core.contract" in graph["service.convert"]
    assert "service.stores.base" in graph["service.jobs"]
    assert "fastapi" in graph["service.deps"]


def test_no_import_cycle() -> None:
    cycles = _cycles(_imports())
    assert not cycles, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def test_cycles_are_found() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e"}}
    assert _cycles(graph) == [["a", "b", "c"]]


def test_planner_core_imports_nothing_of_the_web() -> None:
    offending = {
        module: sorted(targets & WEB | {t for t in targets if t.startswith("service.")})
        for module, targets in _imports().items()
        if module.split(".")[0] == SURFACE
    }
    assert {m: t for m, t in offending.items() if t} == {}


def test_planner_core_layers_import_one_way() -> None:
    upward = []
    for module, targets in _imports().items():
        if module == SURFACE or module.split(".")[0] != SURFACE:
            continue
        layer = _layer(module)
        assert layer is not None, f"{module} is in no layer of {sorted(LAYERS)}"
        for target in sorted(targets):
            target_layer = _layer(target)
            if target_layer is not None and target_layer > layer:
                upward.append(f"{module} -> {target}")
    assert not upward, "upward imports:\n" + "\n".join(upward)


def test_modules_and_functions_are_short() -> None:
    long = []
    for module, path in _sources().items():
        text = path.read_text()
        lines = len(text.splitlines())
        if lines > MAX_MODULE_LINES:
            long.append(f"{module}: {lines} lines")
        for node in ast.walk(ast.parse(text, str(path))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                length = (node.end_lineno or node.lineno) - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    long.append(f"{module}.{node.name} (line {node.lineno}): {length} lines")
    assert not long, "over the limits:\n" + "\n".join(long)
