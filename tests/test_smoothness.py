"""Smoothness figures of a path against profiles whose figures are known exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner_core.geometry.curves import Curve
from planner_core.geometry.smoothness import SIGN_TURN, sign_changes, smoothness, turn_signs

QUARTER = 4.0 / 3.0 * (math.sqrt(2.0) - 1.0)  # cubic Bezier handle of a quarter circle


def test_a_circle_arcs_bending_energy_is_its_angle_over_its_radius() -> None:
    radius, angle = 2.5, 1.3
    s = np.linspace(0.0, radius * angle, 501)
    figures = smoothness(s, np.full_like(s, 1.0 / radius), np.zeros_like(s))
    assert figures.bending_energy == pytest.approx(angle / radius, rel=1e-12)
    assert figures.curvature_variation == 0.0
    assert figures.sign_changes == 0
    assert figures.max_curvature == pytest.approx(1.0 / radius, rel=1e-12)
    assert figures.max_curvature_derivative == 0.0


def test_a_bezier_quarter_circle_has_the_arcs_figures() -> None:
    radius = 3.0
    points = radius * np.array([[1.0, 0.0], [1.0, QUARTER], [QUARTER, 1.0], [0.0, 1.0]])
    profile = Curve.of("bezier", points).encoding().profile(points, 2001)
    figures = smoothness(profile.s, profile.curvature, profile.curvature_derivative_ds)
    assert figures.bending_energy == pytest.approx(0.5 * math.pi / radius, rel=2e-4)
    assert figures.max_curvature == pytest.approx(1.0 / radius, rel=1.5e-2)  # 1 % off a circle
    assert figures.sign_changes == 0


def test_an_s_curve_changes_its_turning_direction_once() -> None:
    points = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, -1.0], [3.0, 0.0]])
    profile = Curve.of("bezier", points).encoding().profile(points, 1001)
    figures = smoothness(profile.s, profile.curvature, profile.curvature_derivative_ds)
    assert figures.sign_changes == 1
    curvature = profile.curvature
    assert curvature[0] < 0 < curvature[-1]  # right, then left
    assert figures.max_curvature == pytest.approx(np.abs(curvature).max())
    assert figures.max_curvature_derivative == pytest.approx(
        np.abs(profile.curvature_derivative_ds).max()
    )


def test_rounding_noise_on_a_straight_line_is_no_sign_change() -> None:
    rng = np.random.default_rng(3)
    s = np.linspace(0.0, 50.0, 5001)
    noise = rng.normal(0.0, 1e-12, s.size)  # kappa of a straight line, to rounding
    assert np.count_nonzero(np.diff(np.sign(noise))) > 1000
    assert sign_changes(s, noise) == 0
    assert smoothness(s, noise, np.zeros_like(s)).sign_changes == 0


def test_lobes_turning_less_than_a_degree_are_ignored() -> None:
    """A left turn with a dip to the right in its middle: the dip counts only when it turns
    the heading by at least one degree (``SIGN_TURN``)."""
    s = np.linspace(0.0, 3.0, 3001)
    left = np.where(s < 1.0, 0.5, 0.0) + np.where(s >= 2.0, 0.5, 0.0)  # 0.5 rad each side
    dip = (s >= 1.25) & (s < 1.75)  # half a unit long

    def dipped(turn: float) -> np.ndarray:
        return np.where(dip, -turn / 0.5, left)

    assert sign_changes(s, dipped(0.5 * SIGN_TURN)) == 0
    assert sign_changes(s, dipped(2.0 * SIGN_TURN)) == 2
    assert sign_changes(s, left) == 0  # two left turns with a straight between need none


def test_total_variation_of_a_sine_profile_is_four_per_period() -> None:
    s = np.linspace(0.0, 2.0 * math.pi, 4001)  # the extrema are samples
    figures = smoothness(s, np.sin(s), np.cos(s))
    assert figures.curvature_variation == pytest.approx(4.0, rel=1e-12)
    assert figures.bending_energy == pytest.approx(math.pi, rel=1e-6)  # integral sin^2
    assert figures.sign_changes == 1
    assert figures.max_curvature == pytest.approx(1.0)
    assert figures.max_curvature_derivative == pytest.approx(1.0)


def test_turn_signs_counts_a_polylines_own_changes_of_direction() -> None:
    assert turn_signs([0.0, 0.5, 0.5, -0.2]) == 1  # left 0.5, straight, right 0.7
    assert turn_signs([0.0, 0.3, 0.6, 0.9]) == 0
    assert turn_signs([0.0, 0.5, 0.5 - 0.5 * SIGN_TURN, 1.0]) == 0  # a tiny jog ignored
    assert turn_signs([0.0, 0.5, -0.5, 0.5]) == 2
    assert turn_signs([3.1, -3.1, 3.1]) == 1  # across +-pi: left 0.083, then right
    assert turn_signs([1.0]) == 0
