"""Job specs: a request validated once into what the worker consumes, as JSON.

The spec is stored with the job (a restart re-queues it from there), travels to a local or a
Dask worker, and is all the worker reads; nothing is validated or built from the request a
second time.

* A plan: its map by reference (``{"builtin": name}`` or ``{"id": ...}``, an inline map being
  stored once under its content id), start, goal, the complete
  :class:`~planner_core.planning.planner.PlanSettings`, and the kinematics for the wheel speeds.
* A benchmark: the suite's arguments; its cells are derived from them.

PlanSettings (and BenchmarkSpec) are serialised from their dataclass fields with pydantic,
nested dataclasses such as ``CostWeights`` included, so fields planner_core adds flow through
unlisted. Reading checks that every field of the JSON re-encodes to itself, so a spec written
by another version with fields this one does not know fails with :class:`SpecError` instead
of running with settings quietly dropped; a field the spec lacks (one added since it was
stored) takes its default, and fields renamed since its version are read under their new
names (:data:`RENAMED`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from pydantic import TypeAdapter

from planner_core.contract import KinematicsOptions
from planner_core.optimize.suite import CellSpec, suite_cells
from planner_core.planning import PlanSettings

VERSION = 2
RENAMED = {1: {"control_points": "control_point_count", "max_curvature": "curvature_limit"}}
"""PlanSettings fields renamed since a spec version: a stored spec of that version is read with
its fields under their new names."""


class SpecError(ValueError):
    """A stored job spec this version cannot read faithfully."""


def _read(adapter: TypeAdapter[Any], data: Any, what: str) -> Any:
    try:
        value = adapter.validate_python(data)
    except ValueError as exc:
        raise SpecError(f"unreadable {what}: {exc}") from exc
    if _written(adapter.dump_python(value, mode="json"), data) != data:
        raise SpecError(f"{what} has fields this version does not read: {sorted(data)}")
    return value


def _written(dumped: Any, data: Any) -> Any:
    """``dumped`` restricted to the fields ``data`` has (nested dicts too)."""
    if isinstance(dumped, dict) and isinstance(data, dict):
        return {key: _written(dumped[key], data[key]) for key in data if key in dumped}
    return dumped


_SETTINGS: TypeAdapter[PlanSettings] = TypeAdapter(PlanSettings)


def settings_json(settings: PlanSettings) -> dict[str, Any]:
    """PlanSettings as JSON, every dataclass field (nested ones too)."""
    data: dict[str, Any] = _SETTINGS.dump_python(settings, mode="json")
    return data


def settings_from_json(data: dict[str, Any]) -> PlanSettings:
    """The inverse of :func:`settings_json`; SpecError for fields this version lacks."""
    settings: PlanSettings = _read(_SETTINGS, data, "plan settings")
    return settings


def _check_version(data: dict[str, Any], kind: str) -> None:
    if data.get("version") not in (VERSION, *RENAMED) or data.get("kind") != kind:
        raise SpecError(
            f"job spec of version {data.get('version')!r} and kind {data.get('kind')!r}; "
            f"this service reads version {VERSION} {kind} specs"
        )


def _renamed(settings: dict[str, Any], version: int) -> dict[str, Any]:
    """A stored spec's settings with the fields renamed since its version under new names."""
    names = RENAMED.get(version, {})
    return {names.get(key, key): value for key, value in settings.items()}


@dataclass(frozen=True)
class PlanSpec:
    """One plan, ready to run: ``map`` is ``{"builtin": name}`` or ``{"id": map_id}``."""

    map: dict[str, str]
    start: tuple[float, float]
    goal: tuple[float, float]
    settings: PlanSettings
    kinematics: KinematicsOptions | None = None

    @property
    def map_id(self) -> str | None:
        """The stored map's id (None for a built-in map)."""
        return self.map.get("id")

    def to_json(self) -> dict[str, Any]:
        return {
            "version": VERSION,
            "kind": "plan",
            "map": dict(self.map),
            "start": list(self.start),
            "goal": list(self.goal),
            "settings": settings_json(self.settings),
            "kinematics": None if self.kinematics is None else self.kinematics.model_dump(),
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> PlanSpec:
        _check_version(data, "plan")
        try:
            kinematics = data["kinematics"]
            return cls(
                map={str(k): str(v) for k, v in data["map"].items()},
                start=(float(data["start"][0]), float(data["start"][1])),
                goal=(float(data["goal"][0]), float(data["goal"][1])),
                settings=settings_from_json(_renamed(data["settings"], data["version"])),
                kinematics=None if kinematics is None else KinematicsOptions(**kinematics),
            )
        except (KeyError, IndexError, TypeError, ValueError) as exc:
            raise SpecError(f"unreadable plan spec: {exc}") from exc


@dataclass(frozen=True)
class BenchmarkSpec:
    """A benchmark-suite run: the arguments of :func:`~planner_core.optimize.suite.suite_cells`."""

    algorithms: list[str]
    functions: list[str]
    swarm_size: int
    dimension: int
    iterations: int
    repetitions: int
    seed: int
    options: dict[str, dict[str, Any]] = field(default_factory=dict)

    def cells(self) -> list[CellSpec]:
        """The run's cells in (function, algorithm) order (ValueError for unknown names)."""
        return suite_cells(
            self.algorithms,
            self.functions,
            swarm_size=self.swarm_size,
            dimension=self.dimension,
            iterations=self.iterations,
            repetitions=self.repetitions,
            seed=self.seed,
            options=self.options,
        )

    @property
    def cell_work(self) -> int:
        """``S x D x iterations x repetitions`` of one cell."""
        return self.swarm_size * self.dimension * self.iterations * self.repetitions

    def estimated_s(self, workers: int, rate: float) -> float:
        """Wall time on ``workers`` at ``rate`` cell work per worker-second, cells spread evenly."""
        cells = len(self.algorithms) * len(self.functions)
        return math.ceil(cells / max(workers, 1)) * self.cell_work / rate

    def to_json(self) -> dict[str, Any]:
        fields = _BENCHMARK.dump_python(self, mode="json")
        return {"version": VERSION, "kind": "benchmark", **fields}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> BenchmarkSpec:
        _check_version(data, "benchmark")
        fields = {k: v for k, v in data.items() if k not in ("version", "kind")}
        spec: BenchmarkSpec = _read(_BENCHMARK, fields, "benchmark spec")
        return spec


_BENCHMARK: TypeAdapter[BenchmarkSpec] = TypeAdapter(BenchmarkSpec)
