"""How smooth a path is, from its curvature profile along the arc length.

:func:`smoothness` measures a sampled path (arc length ``s``, signed curvature ``kappa`` and
``d kappa / ds`` at the same samples):

* ``bending_energy``: ``integral kappa^2 ds`` (trapezoid rule; 1 / map unit);
* ``curvature_variation``: the total variation of kappa, ``integral |d kappa / ds| ds``,
  measured as ``sum |kappa[i + 1] - kappa[i]|`` (exact on every stretch where kappa is
  monotone between samples, and it counts a jump at a G1 joint in full; 1 / map unit);
* ``max_curvature`` and ``max_curvature_derivative``: ``max |kappa|`` and
  ``max |d kappa / ds|``;
* ``sign_changes``: how often the path changes its turning direction, counted robustly
  (:func:`sign_changes`).

A curvature sign change is a place where the path stops turning one way and starts turning
the other. Numerically, straight stretches have a curvature of rounding noise (1e-12 with
either sign), so sign flips of kappa itself mean nothing. A *lobe* is a maximal stretch of
one sign; its turn is ``integral kappa ds`` over it. Lobes that turn the heading by less than
``SIGN_TURN`` (one degree) are noise and dropped, neighbouring lobes of the same sign that
remain are merged, and the sign changes are the remaining lobes minus one. A route that turns
left and then right needs one; a path that turns left twice with a straight between needs
none.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["SIGN_TURN", "Smoothness", "sign_changes", "smoothness", "turn_signs"]

FloatArray = NDArray[np.float64]

SIGN_TURN = math.radians(1.0)


@dataclass(frozen=True)
class Smoothness:
    """The smoothness figures of one path (module docstring)."""

    bending_energy: float
    curvature_variation: float
    sign_changes: int
    max_curvature: float
    max_curvature_derivative: float

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def smoothness(s: ArrayLike, kappa: ArrayLike, kappa_ds: ArrayLike) -> Smoothness:
    """The figures of a path sampled at arc lengths ``s`` (module docstring)."""
    arc = np.asarray(s, dtype=np.float64)
    curvature = np.asarray(kappa, dtype=np.float64)
    derivative = np.abs(np.asarray(kappa_ds, dtype=np.float64))
    steps = np.diff(arc)
    squared = curvature * curvature
    return Smoothness(
        bending_energy=float(0.5 * (squared[1:] + squared[:-1]) @ steps),
        curvature_variation=float(np.abs(np.diff(curvature)).sum()),
        sign_changes=sign_changes(arc, curvature),
        max_curvature=float(np.max(np.abs(curvature))),
        max_curvature_derivative=float(np.nanmax(derivative)) if derivative.size else 0.0,
    )


def sign_changes(s: ArrayLike, kappa: ArrayLike, threshold: float = SIGN_TURN) -> int:
    """Changes of turning direction of a path sampled at ``s`` (module docstring)."""
    arc = np.asarray(s, dtype=np.float64)
    curvature = np.asarray(kappa, dtype=np.float64)
    # turn of every interval between samples (trapezoid), assigned the sign of its midpoint
    turns = 0.5 * (curvature[1:] + curvature[:-1]) * np.diff(arc)
    return _changes(turns, threshold)


def turn_signs(headings: ArrayLike, threshold: float = SIGN_TURN) -> int:
    """Changes of turning direction of a polyline with the given leg headings (radians):
    its vertices' turns read as lobes, those below ``threshold`` dropped (the sign changes a
    route's own turns need)."""
    legs = np.asarray(headings, dtype=np.float64)
    turns = np.angle(np.exp(1j * np.diff(legs)))
    return _changes(turns, threshold)


def _changes(turns: FloatArray, threshold: float) -> int:
    """Sign changes of a sequence of signed turns, by lobes (module docstring)."""
    sign = np.sign(turns)
    nonzero = sign != 0
    if not nonzero.any():
        return 0
    values, signs = turns[nonzero], sign[nonzero]
    starts = np.flatnonzero(np.concatenate([[True], signs[1:] != signs[:-1]]))
    lobes = np.add.reduceat(values, starts)
    kept = np.sign(lobes[np.abs(lobes) >= threshold])
    if kept.size == 0:
        return 0
    return int(np.count_nonzero(kept[1:] != kept[:-1]))
