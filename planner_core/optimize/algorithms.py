"""The six velocity rules and their registry (``shared/spec/pso-variants.md`` sections 1-2).

Each algorithm is a small object that only computes the new velocity (and keeps what little
state it needs, such as the fractional velocity history); the loop in
:mod:`planner_core.optimize.swarm` is shared. ``ALGORITHMS`` maps a name to the algorithm and
its default options. Common options, valid for all: ``velocity_clamp`` (ratio of the search
range, default 0.2, None for no clamp) and ``bound_handling`` (``"clip"`` or ``"reflect"``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from planner_core.optimize.swarm import Swarm, evolutionary_factor

__all__ = ["ALGORITHMS", "AlgorithmSpec", "fractional_coefficients", "linear_schedule"]

FloatArray = NDArray[np.float64]

COMMON_DEFAULTS: dict[str, Any] = {"velocity_clamp": 0.2, "bound_handling": "clip"}


class VelocityRule(Protocol):
    """What the shared loop asks of an algorithm."""

    random_planes: int

    def initialise(self, swarm: Swarm, options: dict[str, Any], iterations: int) -> None: ...

    def velocity(
        self, swarm: Swarm, options: dict[str, Any], k: int, kmax: int, random: FloatArray
    ) -> FloatArray: ...

    def commit_velocity(self, swarm: Swarm, velocity: FloatArray, k: int) -> None: ...

    def record(self, swarm: Swarm, k: int) -> None: ...


def linear_schedule(start: float, end: float, k: int, kmax: int) -> float:
    """Eqs. 15-16: ``(start - end) * (kmax - k) / kmax + end`` (start at k=0, end at kmax)."""
    return (start - end) * (kmax - k) / kmax + end


def fractional_coefficients(alpha: FloatArray, form: str = "exact") -> FloatArray:
    """Weights of ``v^k, v^(k-1), v^(k-2), v^(k-3)`` in Eq. 13, shape ``(4, ...)``.

    ``"exact"`` is the truncated Grunwald-Letnikov form printed in Eq. 13:
    ``a, a(1-a)/2, a(1-a)(2-a)/6, a(1-a)(2-a)(3-a)/24``. ``"shifted"`` is the form of the
    Pires/Couceiro FODPSO code (spec Q2): ``a, a/2, a(1-a)/6, a(1-a)(2-a)/24``.
    """
    a = np.asarray(alpha, dtype=np.float64)
    if form == "exact":
        return np.stack(
            [a, a * (1 - a) / 2, a * (1 - a) * (2 - a) / 6, a * (1 - a) * (2 - a) * (3 - a) / 24]
        )
    if form == "shifted":
        return np.stack([a, a / 2, a * (1 - a) / 6, a * (1 - a) * (2 - a) / 24])
    raise ValueError(f"fractional_coefficients must be 'exact' or 'shifted', got {form!r}")


def _attraction(
    swarm: Swarm,
    c1: FloatArray | float,
    c2: FloatArray | float,
    r1: FloatArray,
    r2: FloatArray,
    pbest: FloatArray | None = None,
    gbest: FloatArray | None = None,
) -> FloatArray:
    """``c1 r1 (pbest - x) + c2 r2 (gbest - x)`` (the last two terms of Eqs. 11 and 13)."""
    x = swarm.position
    personal = swarm.pbest_position if pbest is None else pbest
    social = swarm.gbest_position[:, None, :] if gbest is None else gbest
    out = r1 * (personal - x)
    out *= c1
    out += c2 * r2 * (social - x)
    return out


def _per_repetition(values: NDArray[Any]) -> NDArray[Any]:
    return values[:, None, None]


class _Stateless:
    """Defaults for rules without extra state."""

    random_planes = 2

    def initialise(self, swarm: Swarm, options: dict[str, Any], iterations: int) -> None:
        return None

    def commit_velocity(self, swarm: Swarm, velocity: FloatArray, k: int) -> None:
        return None

    def record(self, swarm: Swarm, k: int) -> None:
        return None


class InertiaPSO(_Stateless):
    """PSO-LDIW (Shi & Eberhart) and PSO-TVAC (Ratnaweera et al.), Eq. 11.

    ``w`` falls linearly from ``w_start`` to ``w_end``; ``c1`` and ``c2`` follow the linear
    schedule of Eqs. 15-16 (constant when start equals end, as in LDIW).
    """

    def velocity(
        self, swarm: Swarm, options: dict[str, Any], k: int, kmax: int, random: FloatArray
    ) -> FloatArray:
        w = linear_schedule(options["w_start"], options["w_end"], k, kmax)
        c1 = linear_schedule(options["c1_start"], options["c1_end"], k, kmax)
        c2 = linear_schedule(options["c2_start"], options["c2_end"], k, kmax)
        out = _attraction(swarm, c1, c2, random[:, 0], random[:, 1])
        out += w * swarm.velocity
        return out


class FractionalPSO(_Stateless):
    """FOPSO (Pires et al. 2010) and the paper's improved PSO (Eqs. 13-19).

    The velocity keeps a four-deep history; the new velocity is the fractional sum of Eq. 13
    plus the attraction terms. With ``adaptive`` the order follows Eq. 17,
    ``alpha = alpha_start - sigmoid(E_f) * k / kmax`` with ``E_f`` from Eq. 18, and ``c1``,
    ``c2`` follow Eqs. 15-16; otherwise alpha, c1 and c2 are the constants of FOPSO.
    """

    def __init__(self, adaptive: bool) -> None:
        self.adaptive = adaptive

    def initialise(self, swarm: Swarm, options: dict[str, Any], iterations: int) -> None:
        swarm.state["velocity_history"] = np.zeros((4, *swarm.position.shape))
        swarm.state["alpha"] = np.full(swarm.position.shape[0], np.nan)
        swarm.state["evolutionary_factor"] = np.full(swarm.position.shape[0], np.nan)

    def velocity(
        self, swarm: Swarm, options: dict[str, Any], k: int, kmax: int, random: FloatArray
    ) -> FloatArray:
        repetitions = swarm.position.shape[0]
        if self.adaptive:
            factor = evolutionary_factor(swarm.position, swarm.gbest_index)
            sigmoid = 1.0 / (1.0 + np.exp(-factor))
            alpha = options["alpha_start"] - sigmoid * (k / kmax)
            c1 = linear_schedule(options["c1_start"], options["c1_end"], k, kmax)
            c2 = linear_schedule(options["c2_start"], options["c2_end"], k, kmax)
            swarm.state["evolutionary_factor"] = factor
        else:
            alpha = np.full(repetitions, float(options["alpha"]))
            c1, c2 = options["c1"], options["c2"]
        swarm.state["alpha"] = alpha
        weights = fractional_coefficients(alpha, options["fractional_coefficients"])
        history = swarm.state["velocity_history"]
        out = _attraction(swarm, c1, c2, random[:, 0], random[:, 1])
        for lag in range(4):
            out += _per_repetition(weights[lag]) * history[(k - lag) % 4]
        return out

    def commit_velocity(self, swarm: Swarm, velocity: FloatArray, k: int) -> None:
        swarm.state["velocity_history"][(k + 1) % 4] = velocity


def _state_from_factor(factor: FloatArray) -> NDArray[np.int64]:
    """Evolutionary state by equal quarters of E_f: 1 convergence .. 4 jumping-out."""
    return np.minimum(np.floor(factor * 4.0).astype(np.int64), 3) + 1


class _Delayed(_Stateless):
    """Stores every iteration's pbest and gbest, for the delayed terms of SDPSO and MDPSO."""

    def initialise(self, swarm: Swarm, options: dict[str, Any], iterations: int) -> None:
        repetitions, swarm_size, dimension = swarm.position.shape
        pbest = np.empty((iterations + 1, repetitions, swarm_size, dimension))
        gbest = np.empty((iterations + 1, repetitions, dimension))
        pbest[0] = swarm.pbest_position
        gbest[0] = swarm.gbest_position
        swarm.state.update(pbest_history=pbest, gbest_history=gbest)
        swarm.state["evolutionary_state"] = np.zeros(repetitions, dtype=np.int64)

    @staticmethod
    def evolutionary_state(swarm: Swarm) -> tuple[FloatArray, NDArray[np.int64]]:
        """E_f (Eq. 18) and the state it selects, 1 convergence .. 4 jumping-out (recorded)."""
        factor = evolutionary_factor(swarm.position, swarm.gbest_index)
        state = _state_from_factor(factor)
        swarm.state["evolutionary_state"] = state
        return factor, state

    def record(self, swarm: Swarm, k: int) -> None:
        swarm.state["pbest_history"][k + 1] = swarm.pbest_position
        swarm.state["gbest_history"][k + 1] = swarm.gbest_position

    @staticmethod
    def delayed(swarm: Swarm, k: int, uniform: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``p_i(k - tau_i)`` and ``p_g(k - tau_g)`` with tau uniform on {0..k} per particle."""
        repetitions, swarm_size, _ = swarm.position.shape
        tau_i = np.minimum(np.floor(uniform[..., 0] * (k + 1)), k).astype(np.int64)
        tau_g = np.minimum(np.floor(uniform[..., 1] * (k + 1)), k).astype(np.int64)
        rows = np.arange(repetitions)[:, None]
        particles = np.arange(swarm_size)[None, :]
        pbest = swarm.state["pbest_history"][k - tau_i, rows, particles]
        gbest = swarm.state["gbest_history"][k - tau_g, rows]
        return pbest, gbest


class SwitchingDelayedPSO(_Delayed):
    """SDPSO, the spec's section 2.4 reconstruction (labelled "reconstructed" in outputs).

    ``w = 1 / (1 + 1.5 exp(-2.6 E_f))``; the state (E_f by quarters) selects ``c1, c2`` from
    ``state_coefficients`` and whether pbest and/or gbest are replaced by delayed copies:
    exploitation delays pbest, exploration delays gbest, jumping-out delays both.
    """

    random_planes = 3

    def velocity(
        self, swarm: Swarm, options: dict[str, Any], k: int, kmax: int, random: FloatArray
    ) -> FloatArray:
        factor, state = self.evolutionary_state(swarm)
        table = np.asarray(options["state_coefficients"], dtype=np.float64)
        c1 = _per_repetition(table[state - 1, 0])
        c2 = _per_repetition(table[state - 1, 1])
        w = _per_repetition(1.0 / (1.0 + 1.5 * np.exp(-2.6 * factor)))
        delayed_pbest, delayed_gbest = self.delayed(swarm, k, random[:, 2])
        use_p = _per_repetition(np.isin(state, (2, 4)))
        use_g = _per_repetition(np.isin(state, (3, 4)))
        pbest = np.where(use_p, delayed_pbest, swarm.pbest_position)
        gbest = np.where(use_g, delayed_gbest, swarm.gbest_position[:, None, :])
        out = _attraction(swarm, c1, c2, random[:, 0], random[:, 1], pbest, gbest)
        out += w * swarm.velocity
        return out


class MultimodalDelayedPSO(_Delayed):
    """MDPSO (Song, Wang & Zou 2017), spec section 2.5.

    ``v = w v + c1 r1 (p_i - x) + c2 r2 (p_g - x) + m_i c3 r3 (p_i(k-tau_i) - x)
    + m_g c4 r4 (p_g(k-tau_g) - x)`` with linear ``w``, TVAC ``c1, c2``, ``c3 = c1``,
    ``c4 = c2``, and intensities ``m_i, m_g`` from the state (E_f by quarters, Table I).
    """

    random_planes = 5

    def velocity(
        self, swarm: Swarm, options: dict[str, Any], k: int, kmax: int, random: FloatArray
    ) -> FloatArray:
        factor, state = self.evolutionary_state(swarm)
        w = linear_schedule(options["w_start"], options["w_end"], k, kmax)
        c1 = linear_schedule(options["c1_start"], options["c1_end"], k, kmax)
        c2 = linear_schedule(options["c2_start"], options["c2_end"], k, kmax)
        m_i = _per_repetition(np.where(np.isin(state, (2, 4)), factor, 0.0))
        m_g = _per_repetition(np.where(np.isin(state, (3, 4)), factor, 0.0))
        delayed_pbest, delayed_gbest = self.delayed(swarm, k, random[:, 4])
        out = _attraction(swarm, c1, c2, random[:, 0], random[:, 1])
        out += w * swarm.velocity
        x = swarm.position
        out += m_i * c1 * random[:, 2] * (delayed_pbest - x)
        out += m_g * c2 * random[:, 3] * (delayed_gbest - x)
        return out


@dataclass(frozen=True)
class AlgorithmSpec:
    """A registry entry: the rule, its default options, and a note on where they come from."""

    name: str
    title: str
    rule: VelocityRule
    defaults: dict[str, Any]
    reference: str
    reconstructed: bool = False

    def options(self, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
        """Defaults (common and own) updated with ``overrides``; unknown names are an error."""
        merged = {**COMMON_DEFAULTS, **self.defaults}
        unknown = set(overrides or {}) - set(merged)
        if unknown:
            raise ValueError(
                f"unknown option(s) {sorted(unknown)} for {self.name}; valid: {sorted(merged)}"
            )
        merged.update(overrides or {})
        if merged["bound_handling"] not in ("clip", "reflect"):
            raise ValueError("bound_handling must be 'clip' or 'reflect'")
        return merged


_TVAC = {"c1_start": 2.5, "c1_end": 0.5, "c2_start": 0.5, "c2_end": 2.5}

ALGORITHMS: dict[str, AlgorithmSpec] = {
    spec.name: spec
    for spec in (
        AlgorithmSpec(
            "improved_pso",
            "Improved PSO (adaptive fractional-order velocity)",
            FractionalPSO(adaptive=True),
            {"alpha_start": 0.9, **_TVAC, "fractional_coefficients": "exact"},
            "Song, Wang & Zou, Eqs. 13-19; c1/c2 schedule from the TVAC lineage (spec Q1)",
        ),
        AlgorithmSpec(
            "fopso",
            "FOPSO (fractional-order velocity)",
            FractionalPSO(adaptive=False),
            {"alpha": 0.74, "c1": 2.0, "c2": 2.0, "fractional_coefficients": "exact"},
            "Pires et al. 2010; alpha = 0.74 calibrated to the paper's Table II (spec Q10)",
        ),
        AlgorithmSpec(
            "pso_ldiw",
            "PSO-LDIW (linearly decreasing inertia weight)",
            InertiaPSO(),
            {"w_start": 0.9, "w_end": 0.4, "c1_start": 2.0, "c1_end": 2.0}
            | {"c2_start": 2.0, "c2_end": 2.0},
            "Shi & Eberhart 1998/1999: w 0.9 -> 0.4, c1 = c2 = 2",
        ),
        AlgorithmSpec(
            "pso_tvac",
            "PSO-TVAC (time-varying acceleration coefficients)",
            InertiaPSO(),
            {"w_start": 0.9, "w_end": 0.4, **_TVAC},
            "Ratnaweera, Halgamuge & Watson 2004",
        ),
        AlgorithmSpec(
            "sdpso",
            "SDPSO (switching delayed PSO, reconstructed)",
            SwitchingDelayedPSO(),
            {"state_coefficients": [[2.0, 2.0], [2.1, 1.9], [2.2, 1.8], [1.8, 2.2]]},
            "Zeng et al. 2016; reconstructed from the abstract and lineage (spec 2.4, Q9)",
            reconstructed=True,
        ),
        AlgorithmSpec(
            "mdpso",
            "MDPSO (multimodal delayed PSO)",
            MultimodalDelayedPSO(),
            {"w_start": 0.9, "w_end": 0.4, **_TVAC},
            "Song, Wang & Zou 2017; equations as in two public implementations (spec 2.5)",
        ),
    )
}
