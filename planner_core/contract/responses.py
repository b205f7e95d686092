"""The plan response models: what ``GET /v1/plans/{id}`` and ``pathplan plan --out`` send.

:meth:`PlanResult.from_plan` builds the model from the planner's
:class:`~planner_core.planning.PlanResult`; numbers that are not finite (an infinite curvature
at a cusp, an overflow) are sent as ``null``, never replaced by a finite stand-in (JSON has no
infinity), and the schema marks every such field ``number | null``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Annotated, Any, Literal, get_args, get_origin, get_type_hints

import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, Field, create_model

from planner_core.contract.requests import KinematicsOptions, RosPoint, RosQuaternion
from planner_core.geometry.kinematics import wheel_profile
from planner_core.geometry.poses import yaw_quaternion
from planner_core.planning import AttemptReport
from planner_core.planning import PlanResult as PlannedPath

NOT_FINITE = "null where the value is not finite (an infinite curvature at a cusp, an overflow)"

MaybeFloat = Annotated[float | None, Field(description=NOT_FINITE)]
Floats = Annotated[list[float | None], Field(description=NOT_FINITE)]


def _nullable(hint: Any) -> tuple[Any, bool]:
    """``hint`` with float replaced by ``float | None`` (recursively); whether it changed."""
    if hint is float:
        return float | None, True
    if get_origin(hint) is list:
        item, changed = _nullable(get_args(hint)[0])
        return list[item], changed  # type: ignore[valid-type]
    if dataclasses.is_dataclass(hint):
        return finite_or_null(hint), False  # type: ignore[arg-type]
    return hint, False


@functools.cache
def finite_or_null(source: type[Any]) -> type[BaseModel]:
    """A response model of dataclass ``source`` whose floats may be null (where not finite).

    Derived from the dataclass's fields, so fields added to it appear in the model too.
    """
    hints = get_type_hints(source)
    definitions: dict[str, Any] = {}
    for item in dataclasses.fields(source):
        hint, changed = _nullable(hints[item.name])
        extra: dict[str, Any] = {"description": NOT_FINITE} if changed else {}
        if item.default is not dataclasses.MISSING:
            definitions[item.name] = (hint, Field(item.default, **extra))
        elif item.default_factory is not dataclasses.MISSING:
            definitions[item.name] = (hint, Field(default_factory=item.default_factory, **extra))
        else:
            definitions[item.name] = (hint, Field(..., **extra))
    model: type[BaseModel] = create_model(  # type: ignore[call-overload]
        source.__name__, __doc__=source.__doc__, **definitions
    )
    return model


Attempt = finite_or_null(AttemptReport)


class Cost(BaseModel):
    """J of Eq. 10 for the returned curve and each of its terms (null where not finite)."""

    total: MaybeFloat
    length: MaybeFloat
    max_curvature: MaybeFloat
    max_curvature_derivative: MaybeFloat
    weighted_length: MaybeFloat
    weighted_curvature: MaybeFloat
    weighted_curvature_derivative: MaybeFloat
    weighted_bending: MaybeFloat = Field(
        description="wb l^2 integral kappa^2 ds (0 where weights.bending is 0: Eq. 10)"
    )
    weighted_curvature_variation: MaybeFloat = Field(
        description="wv l^4 integral (d kappa / ds)^2 ds (0 where weights.curvature_variation is 0)"
    )
    penalty: MaybeFloat
    infeasible_length: MaybeFloat
    infeasible_samples: int


class Smoothness(BaseModel):
    """How smooth the returned path is, measured on its samples (``path.s``, ``curvature``,
    ``curvature_derivative_ds``); lengths in map units (metres on ROS maps)."""

    bending_energy: MaybeFloat = Field(
        description="bending energy, the integral of kappa^2 ds along the path (1 / map unit); "
        "a circle arc's is its angle over its radius"
    )
    curvature_variation: MaybeFloat = Field(
        description="total variation of the curvature, the integral of |d kappa / ds| ds "
        "(1 / map unit): how much the curvature swings in all, 0 on a line or an arc"
    )
    sign_changes: int = Field(
        description="how often the path changes its turning direction (left to right or back); "
        "stretches that turn the heading by less than one degree are noise and not counted"
    )
    max_curvature: MaybeFloat = Field(description="max |kappa| (1 / map unit)")
    max_curvature_derivative: MaybeFloat = Field(description="max |d kappa / ds| (1 / map unit^2)")


class Path(BaseModel):
    """The sampled path: curve parameter, position, arc length and heading (radians)."""

    t: Floats
    x: Floats
    y: Floats
    s: Floats
    heading: Floats


class Violation(BaseModel):
    t_start: float
    t_end: float
    cell: int = Field(description="blocked cell number, -1 for the map edge")


class RosTime(BaseModel):
    """``builtin_interfaces/Time``."""

    sec: int
    nanosec: int


class RosHeader(BaseModel):
    """``std_msgs/Header``: the stamp is 0 (the latest transform), the frame the request's."""

    stamp: RosTime
    frame_id: str


class GeometryPose(BaseModel):
    """``geometry_msgs/Pose``."""

    position: RosPoint
    orientation: RosQuaternion


class PoseStamped(BaseModel):
    """``geometry_msgs/PoseStamped``."""

    header: RosHeader
    pose: GeometryPose


class NavMsgsPath(BaseModel):
    """``nav_msgs/Path``: poses along the curve every ``ros.path_resolution`` of arc length
    and at the goal, oriented along the path."""

    header: RosHeader
    poses: list[PoseStamped]

    @classmethod
    def of(cls, poses: ArrayLike, frame_id: str) -> NavMsgsPath:
        """The path of ``(x, y, yaw)`` poses in ``frame_id`` (stamps 0: the latest)."""
        array = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        header = RosHeader(stamp=RosTime(sec=0, nanosec=0), frame_id=frame_id)
        quaternions = yaw_quaternion(array[:, 2]).tolist()
        return cls(
            header=header,
            poses=[
                PoseStamped(
                    header=header,
                    pose=GeometryPose(
                        position=RosPoint(x=x, y=y, z=0.0),
                        orientation=RosQuaternion(x=qx, y=qy, z=qz, w=qw),
                    ),
                )
                for (x, y), (qx, qy, qz, qw) in zip(array[:, :2].tolist(), quaternions, strict=True)
            ],
        )


class Wheels(BaseModel):
    """Speeds along the path samples (map units per second, rad/s)."""

    speed: Floats
    angular_velocity: Floats
    left_wheel: Floats
    right_wheel: Floats
    reduced: list[bool]


class PlanResult(BaseModel):
    """A planned path. ``status`` is the planning outcome; ``feasible`` the exact verdict."""

    status: Literal["succeeded", "infeasible", "stopped", "time_budget_exhausted"]
    message: str
    feasible: bool
    control_points: list[list[float]]
    path: Path
    curvature: Floats
    curvature_derivative: list[float | None] = Field(
        description=f"d kappa / dt, aligned with path.t; {NOT_FINITE}"
    )
    curvature_derivative_ds: list[float | None] = Field(description=f"d kappa / ds; {NOT_FINITE}")
    cost: Cost
    violations: list[Violation]
    min_clearance: float | None = Field(description="distance to the nearest blocked cell")
    max_curvature: MaybeFloat
    within_curvature_limit: bool
    smoothness: Smoothness = Field(description="how smooth the returned path is")
    history: list[float | None] = Field(description=f"best search cost per iteration; {NOT_FINITE}")
    seed: int
    algorithm: str
    method: str
    iterations: int
    elapsed_s: float
    attempts: list[Attempt]  # type: ignore[valid-type]
    grid_path: list[int]
    segments: list[list[list[float]]] | None = None
    joint_curvature_jumps: Floats | None = None
    joint_curvature_derivative_jumps: Floats | None = Field(
        None, description="jumps of d kappa / ds at the joints (zero to rounding for composite)"
    )
    knots: list[float] | None = Field(None, description="the composite curve's knot vector")
    requested_method: str = Field(description="curve.method as requested (auto, ...)")
    grid_length: float = Field(description="length of the grid route (map units)")
    continued: bool = Field(
        False, description="the curve continues warm_start (no fresh plan was needed)"
    )
    reversals: list[float] = Field(
        default_factory=list,
        description="t where a curve with a start or goal heading turns back on itself (a "
        "cusp: the robot would stop and turn on the spot); such a result is infeasible",
    )
    nav_msgs_path: NavMsgsPath
    wheels: Wheels | None = None

    @classmethod
    def from_plan(
        cls, result: PlannedPath, kinematics: KinematicsOptions | None = None
    ) -> PlanResult:
        """The response of a planned path (with wheel speeds given ``kinematics``)."""
        wheels = None
        if kinematics is not None:
            k = kinematics
            profile = wheel_profile(result.curvature, k.wheel_base, k.speed, k.max_wheel_speed)
            wheels = Wheels(
                speed=_floats(profile.speed),
                angular_velocity=_floats(profile.angular_velocity),
                left_wheel=_floats(profile.left_wheel),
                right_wheel=_floats(profile.right_wheel),
                reduced=profile.reduced.tolist(),
            )
        return cls(
            status=result.status,
            message=result.message,
            feasible=result.feasible,
            control_points=result.control_points.tolist(),
            path=Path(
                t=_floats(result.t),
                x=_floats(result.x),
                y=_floats(result.y),
                s=_floats(result.s),
                heading=_floats(result.heading),
            ),
            curvature=_floats(result.curvature),
            curvature_derivative=_floats(result.curvature_derivative),
            curvature_derivative_ds=_floats(result.curvature_derivative_ds),
            cost=Cost(**json_safe(dict(result.cost))),
            violations=[Violation(t_start=a, t_end=b, cell=c) for a, b, c in result.violations],
            min_clearance=_finite(result.min_clearance),
            max_curvature=_finite(result.max_curvature),
            within_curvature_limit=result.within_curvature_limit,
            smoothness=Smoothness(**json_safe(result.smoothness.as_dict())),
            history=_floats(result.history),
            seed=result.seed,
            algorithm=result.algorithm,
            method=result.method,
            iterations=result.iterations,
            elapsed_s=result.elapsed_s,
            attempts=[json_safe(dataclasses.asdict(a)) for a in result.attempts],
            grid_path=result.grid_path,
            segments=None if result.segments is None else result.segments.tolist(),
            joint_curvature_jumps=_optional_floats(result.joint_curvature_jumps),
            joint_curvature_derivative_jumps=_optional_floats(
                result.joint_curvature_derivative_jumps
            ),
            knots=None if result.knots is None else result.knots.tolist(),
            requested_method=result.requested_method,
            grid_length=result.grid_length,
            continued=result.continued,
            reversals=list(result.reversals),
            nav_msgs_path=NavMsgsPath.of(result.poses, result.frame_id),
            wheels=wheels,
        )


def json_safe(value: Any) -> Any:
    """``value`` (dicts, lists, numbers) with every non-finite float replaced by None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: json_safe(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(item) for item in value]
    return value


def _floats(values: ArrayLike) -> list[float | None]:
    """The values as floats, None where not finite."""
    array = np.asarray(values, dtype=np.float64)
    listed: list[float | None] = array.tolist()
    for index in np.flatnonzero(~np.isfinite(array)).tolist():
        listed[index] = None
    return listed


def _optional_floats(values: ArrayLike | None) -> list[float | None] | None:
    return None if values is None else _floats(values)


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None
