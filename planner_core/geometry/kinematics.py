"""Differential-drive kinematics along a path (paper Eqs. 6-8).

Convention chosen here: ``l`` is the distance between the two wheels (the track width) and

    ``omega = (v_r - v_l) / l``,   ``v = (v_l + v_r) / 2``   (Eq. 7),

the usual form. The paper's Eq. 6 prints ``omega = (v_r - v_l) / (l / 2)``, which is the same
law with ``l`` read as twice the track width; pass ``paper_eq6=True`` to use it as printed. On a
path the angular velocity is ``omega = v * kappa`` (Eq. 8 with ``d(theta)/ds = kappa``), so the
wheel speeds are ``v (1 -/+ kappa * l / 2)`` (``l / 4`` with ``paper_eq6``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["WheelProfile", "wheel_profile"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class WheelProfile:
    """Speeds along the path samples: linear, angular, and each wheel's."""

    speed: FloatArray
    angular_velocity: FloatArray
    left_wheel: FloatArray
    right_wheel: FloatArray
    reduced: NDArray[np.bool_]


def wheel_profile(
    curvature: ArrayLike,
    wheel_base: float,
    speed: float,
    max_wheel_speed: float | None = None,
    *,
    paper_eq6: bool = False,
) -> WheelProfile:
    """Wheel speeds for driving the path at ``speed``, slowed where a wheel would exceed its limit.

    Args:
        curvature: signed curvature at the path samples (1 / map unit).
        wheel_base: ``l``, distance between the wheels (map units).
        speed: requested linear speed (map units per second).
        max_wheel_speed: optional limit on either wheel's speed; the linear speed is reduced to
            ``max_wheel_speed / (1 + |kappa| * l / 2)`` where needed.
        paper_eq6: use Eq. 6 exactly as printed (``omega = (v_r - v_l) / (l / 2)``).
    """
    kappa = np.asarray(curvature, dtype=np.float64)
    if wheel_base <= 0 or speed < 0:
        raise ValueError("wheel_base must be > 0 and speed >= 0")
    half_track = wheel_base / 4.0 if paper_eq6 else wheel_base / 2.0
    linear = np.full_like(kappa, float(speed))
    reduced = np.zeros(kappa.shape, dtype=bool)
    if max_wheel_speed is not None:
        if max_wheel_speed <= 0:
            raise ValueError("max_wheel_speed must be > 0")
        limit = max_wheel_speed / (1.0 + np.abs(kappa) * half_track)
        reduced = limit < linear
        linear = np.minimum(linear, limit)
    omega = linear * kappa
    return WheelProfile(
        speed=linear,
        angular_velocity=omega,
        left_wheel=linear - omega * half_track,
        right_wheel=linear + omega * half_track,
        reduced=reduced,
    )
