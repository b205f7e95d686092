"""The six velocity rules and their registry (``docs/design.md``, "The optimisers").

Each algorithm is a small object that only computes the new velocity (and keeps what little
state it needs, such as the fractional velocity history); the loop in
:mod:`planner_core.optimize.swarm` is shared. ``ALGORITHMS`` maps a name to the algorithm and
its default options. Common options, valid for all: ``velocity_clamp`` (ratio of the search
range, default 0.2, None for no clamp) and ``bound_handling`` (``"clip"`` or ``"reflect"``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from planner_core.optimize.swarm import Swarm, evolutionary_factor

__all__ = ["ALGORITHMS", "AlgorithmSpec", "fractional_coefficients", "linear_schedule"]

FloatArray = NDArray[np.float64]

COMMON_DEFAULTS: dict[str, Any] = {"velocity_clamp": 0.2, "bound_handling": "clip"}


class VelocityRule(Protocol):
    """What the shared loop asks of an algorithm.

    ``velocity`` returns the new velocity in an array the rule owns and that is not
    ``swarm.velocity``; the loop clamps it in place and makes it ``swarm.velocity``. ``record``
    runs after the pbest/gbest update of every iteration.
    """

    random_planes: int

    def initialise(self, swarm: Swarm, options: dict[str, Any], iterations: int) -> None: ...

    def velocity(
        self, swarm: Swarm, options: dict[str, Any], k: int, kmax: int, random: FloatArray
    ) -> FloatArray: ...

    def record(self, swarm: Swarm, k: int) -> None: ...


def linear_schedule(start: float, end: float, k: int, kmax: int) -> float:
    """Eqs. 15-16: ``(start - end) * (kmax - k) / kmax + end`` (start at k=0, end at kmax)."""
    return (start - end) * (kmax - k) / kmax + end


def fractional_coefficients(alpha: FloatArray, form: str = "exact") -> FloatArray:
    """Weights of ``v^k, v^(k-1), v^(k-2), v^(k-3)`` in Eq. 13, shape ``(4, ...)``.

    ``"exact"`` is the truncated Grunwald-Letnikov form printed in Eq. 13:
    ``a, a(1-a)/2, a(1-a)(2-a)/6, a(1-a)(2-a)(3-a)/24``. ``"shifted"`` is the form of the
    Pires/Couceiro FODPSO code (``docs/design.md``): ``a, a/2, a(1-a)/6, a(1-a)(2-a)/24``.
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
    out: FloatArray,
    pbest: FloatArray | None = None,
    gbest: FloatArray | None = None,
) -> FloatArray:
    """``c1 r1 (pbest - x) + c2 r2 (gbest - x)`` into ``out`` (the last two terms of Eqs. 11, 13).

    The operations are those of ``(r1 * (p - x)) * c1 + (c2 * r2) * (g - x)``, one at a time.
    """
    x = swarm.position
    personal = swarm.pbest_position if pbest is None else pbest
    social = swarm.gbest_position[:, None, :] if gbest is None else gbest
    np.subtract(personal, x, out=out)
    np.multiply(r1, out, out=out)
    np.multiply(out, c1, out=out)
    term = swarm.scratch.get("term", x.shape)
    difference = swarm.scratch.get("difference", x.shape)
    np.multiply(r2, c2, out=term)
    np.subtract(social, x, out=difference)
    np.multiply(term, difference, out=term)
    return np.add(out, term, out=out)


def _add_scaled(
    swarm: Swarm, out: FloatArray, weight: FloatArray | float, values: FloatArray
) -> None:
    """``out += weight * values`` through the scratch term buffer."""
    term = swarm.scratch.get("term", out.shape)
    np.multiply(values, weight, out=term)
    np.add(out, term, out=out)


def _exp(values: FloatArray) -> FloatArray:
    """``exp`` of each repetition's value by the C library (``math.exp``): numpy's float64
    ``exp`` has an AVX-512 kernel of its own whose last bit differs from the library's on some
    arguments, so the swarm would follow the CPU (BENCHMARKS.md, "Same numbers on every
    CPU")."""
    return np.fromiter((math.exp(v) for v in values.tolist()), np.float64, values.size)


def _per_repetition(values: NDArray[Any]) -> NDArray[Any]:
    return values[:, None, None]


class _Stateless:
    """Defaults for rules without extra state; the new velocity alternates between two buffers."""

    random_planes = 2

    def initialise(self, swarm: Swarm, options: dict[str, Any], iterations: int) -> None:
        return None

    def record(self, swarm: Swarm, k: int) -> None:
        return None

    @staticmethod
    def output(swarm: Swarm, k: int) -> FloatArray:
        """The buffer for iteration ``k``'s velocity (never the current ``swarm.velocity``)."""
        return swarm.scratch.get(("velocity_even", "velocity_odd")[k % 2], swarm.position.shape)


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
        out = _attraction(swarm, c1, c2, random[:, 0], random[:, 1], self.output(swarm, k))
        _add_scaled(swarm, out, w, swarm.velocity)
        return out


class FractionalPSO(_Stateless):
    """FOPSO (Pires et al. 2010) and the paper's improved PSO (Eqs. 13-19).

    The velocity keeps a four-deep history; the new velocity is the fractional sum of Eq. 13
    plus the attraction terms. With ``adaptive`` the order follows Eq. 17,
    ``alpha = alpha_start - sigmoid(E_f) * k / kmax`` with ``E_f`` from Eq. 18, and ``c1``,
    ``c2`` follow Eqs. 15-16; otherwise alpha, c1 and c2 are the constants of FOPSO.

    The history is a ring of five velocity buffers: iteration ``k`` reads ``v^k .. v^(k-3)``
    from slots ``k .. k-3`` (mod 5) and writes its velocity straight into slot ``k + 1``.
    """

    def __init__(self, adaptive: bool) -> None:
        self.adaptive = adaptive

    def initialise(self, swarm: Swarm, options: dict[str, Any], iterations: int) -> None:
        repetitions = swarm.position.shape[0]
        swarm.state["velocity_history"] = np.zeros((5, *swarm.position.shape))
        swarm.state["evolutionary_factor"] = np.full(repetitions, np.nan)
        if self.adaptive:
            swarm.state["alpha"] = np.full(repetitions, np.nan)
        else:
            alpha = np.full(repetitions, float(options["alpha"]))
            swarm.state["alpha"] = alpha
            weights = fractional_coefficients(alpha[:1], options["fractional_coefficients"])
            swarm.state["weights"] = [float(w) for w in weights[:, 0]]

    def velocity(
        self, swarm: Swarm, options: dict[str, Any], k: int, kmax: int, random: FloatArray
    ) -> FloatArray:
        history = swarm.state["velocity_history"]
        out = history[(k + 1) % 5]
        if self.adaptive:
            factor = evolutionary_factor(swarm.position, swarm.gbest_index, swarm.scratch)
            sigmoid = 1.0 / (1.0 + _exp(-factor))
            alpha = options["alpha_start"] - sigmoid * (k / kmax)
            c1 = linear_schedule(options["c1_start"], options["c1_end"], k, kmax)
            c2 = linear_schedule(options["c2_start"], options["c2_end"], k, kmax)
            swarm.state["evolutionary_factor"] = factor
            swarm.state["alpha"] = alpha
            weights = fractional_coefficients(alpha, options["fractional_coefficients"])
            _attraction(swarm, c1, c2, random[:, 0], random[:, 1], out)
            for lag in range(4):
                _add_scaled(swarm, out, _per_repetition(weights[lag]), history[(k - lag) % 5])
        else:
            _attraction(swarm, options["c1"], options["c2"], random[:, 0], random[:, 1], out)
            for lag, weight in enumerate(swarm.state["weights"]):
                _add_scaled(swarm, out, weight, history[(k - lag) % 5])
        return out


def _state_from_factor(factor: FloatArray) -> NDArray[np.int64]:
    """Evolutionary state by equal quarters of E_f: 1 convergence .. 4 jumping-out."""
    return np.minimum(np.floor(factor * 4.0).astype(np.int64), 3) + 1


# Indexed by the evolutionary state (1..4): exploitation (2) and jumping-out (4) delay pbest,
# exploration (3) and jumping-out (4) delay gbest.
_DELAYS_PBEST = np.array([False, False, True, False, True])
_DELAYS_GBEST = np.array([False, False, False, True, True])
Delayed = Callable[[Swarm, int, FloatArray, NDArray[np.intp]], FloatArray]
_NEGATIVE_ZERO = np.iinfo(np.int64).min  # the bits of -0.0 read as an int64: the smallest one


class _Delayed(_Stateless):
    """The pbest/gbest histories behind the delayed terms of SDPSO and MDPSO.

    A pbest changes only when its particle improves (2-23 % of the particles per iteration in
    the paper's protocol), so instead of a copy of every pbest at every iteration the rule keeps
    a log of pbest positions, appended to when one changes, and per iteration the log row of
    each particle's pbest (``pbest_rows``, ``(kmax + 1, R * S)``) and of each repetition's gbest
    (``gbest_rows``, ``(kmax + 1, R)``). ``p_i(t)`` is then ``log[pbest_rows[t, i]]``, the very
    position stored at the time, so the delayed terms see the same values as with full copies.
    The delayed positions are gathered only for the repetitions whose state uses them (the
    convergence state, most iterations, delays nothing).
    """

    def initialise(self, swarm: Swarm, options: dict[str, Any], iterations: int) -> None:
        repetitions, swarm_size, dimension = swarm.position.shape
        particles = repetitions * swarm_size
        log = np.empty((particles * min(iterations + 1, 8), dimension))
        log[:particles] = swarm.pbest_position.reshape(particles, dimension)
        row_type = np.int32 if particles * (iterations + 1) <= np.iinfo(np.int32).max else np.int64
        current = np.arange(particles, dtype=row_type)
        pbest_rows = np.empty((iterations + 1, particles), dtype=row_type)
        gbest_rows = np.empty((iterations + 1, repetitions), dtype=row_type)
        owners = np.arange(repetitions) * swarm_size
        pbest_rows[0] = current
        gbest_rows[0] = current[owners + swarm.gbest_index]
        swarm.state.update(
            pbest_log=log,
            pbest_log_size=particles,
            pbest_current=current,
            pbest_rows=pbest_rows,
            gbest_rows=gbest_rows,
            owners=owners,
            evolutionary_state=np.zeros(repetitions, dtype=np.int64),
        )

    @staticmethod
    def evolutionary_state(swarm: Swarm) -> tuple[FloatArray, NDArray[np.int64]]:
        """E_f (Eq. 18) and the state it selects, 1 convergence .. 4 jumping-out (recorded)."""
        factor = evolutionary_factor(swarm.position, swarm.gbest_index, swarm.scratch)
        state = _state_from_factor(factor)
        swarm.state["evolutionary_state"] = state
        return factor, state

    def record(self, swarm: Swarm, k: int) -> None:
        state = swarm.state
        log, size, current = state["pbest_log"], state["pbest_log_size"], state["pbest_current"]
        improved = swarm.improved
        end = size + improved.size
        if end > log.shape[0]:
            grown = np.empty((max(end, 2 * log.shape[0]), log.shape[1]))
            grown[:size] = log[:size]
            log = state["pbest_log"] = grown
        log[size:end] = swarm.pbest_position.reshape(-1, log.shape[1])[improved]
        current[improved] = np.arange(size, end)
        state["pbest_log_size"] = end
        state["pbest_rows"][k + 1] = current
        state["gbest_rows"][k + 1] = current[state["owners"] + swarm.gbest_index]

    @staticmethod
    def delayed_pbest(
        swarm: Swarm, k: int, uniform: FloatArray, reps: NDArray[np.intp]
    ) -> FloatArray:
        """``p_i(k - tau_i)`` for the repetitions ``reps``, shape ``(len(reps), S, D)``.

        ``tau_i`` is uniform on {0..k}, drawn from ``uniform[..., 0]`` of each particle.
        """
        swarm_size = swarm.position.shape[1]
        particles = swarm.state["owners"][reps][:, None] + np.arange(swarm_size)
        rows = swarm.state["pbest_rows"][_delayed_iteration(k, uniform[reps, :, 0]), particles]
        return swarm.state["pbest_log"][rows]

    @staticmethod
    def delayed_gbest(
        swarm: Swarm, k: int, uniform: FloatArray, reps: NDArray[np.intp]
    ) -> FloatArray:
        """``p_g(k - tau_g)`` for each particle of the repetitions ``reps``, ``(len(reps), S, D)``.

        ``tau_g`` is uniform on {0..k}, drawn from ``uniform[..., 1]`` of each particle.
        """
        when = _delayed_iteration(k, uniform[reps, :, 1])
        return swarm.state["pbest_log"][swarm.state["gbest_rows"][when, reps[:, None]]]


def _delayed_iteration(k: int, uniform: FloatArray) -> NDArray[np.int64]:
    """``k - tau`` with ``tau = min(floor(u (k + 1)), k)``, uniform on {0..k}."""
    return k - np.minimum(np.floor(uniform * (k + 1)), k).astype(np.int64)


class SwitchingDelayedPSO(_Delayed):
    """SDPSO, reconstructed (``docs/design.md``; labelled "reconstructed" in outputs).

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
        w = _per_repetition(1.0 / (1.0 + 1.5 * _exp(-2.6 * factor)))
        pbest = gbest = None
        reps = np.flatnonzero(_DELAYS_PBEST[state])
        if reps.size:
            pbest = swarm.scratch.get("selected_pbest", swarm.position.shape)
            np.copyto(pbest, swarm.pbest_position)
            pbest[reps] = self.delayed_pbest(swarm, k, random[:, 2], reps)
        reps = np.flatnonzero(_DELAYS_GBEST[state])
        if reps.size:
            gbest = swarm.scratch.get("selected_gbest", swarm.position.shape)
            np.copyto(gbest, swarm.gbest_position[:, None, :])
            gbest[reps] = self.delayed_gbest(swarm, k, random[:, 2], reps)
        out = self.output(swarm, k)
        _attraction(swarm, c1, c2, random[:, 0], random[:, 1], out, pbest, gbest)
        _add_scaled(swarm, out, w, swarm.velocity)
        return out


class MultimodalDelayedPSO(_Delayed):
    """MDPSO (Song, Wang & Zou 2017), as in ``docs/design.md``.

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
        m_i = np.where(_DELAYS_PBEST[state], factor, 0.0)
        m_g = np.where(_DELAYS_GBEST[state], factor, 0.0)
        out = _attraction(swarm, c1, c2, random[:, 0], random[:, 1], self.output(swarm, k))
        _add_scaled(swarm, out, w, swarm.velocity)
        # Where m is zero a delayed term is a signed zero (positions are finite), which leaves
        # the velocity unchanged unless it holds -0.0 (-0.0 + 0.0 = +0.0): only then does every
        # repetition get both terms. A sum is -0.0 only if both addends are, so the first term
        # cannot bring a -0.0 in for the second.
        everywhere = bool(out.view(np.int64).min() == _NEGATIVE_ZERO)
        delays = random[:, 4]
        self.add_delayed(
            swarm, out, k, m_i * c1, random[:, 2], self.delayed_pbest, delays, everywhere
        )
        self.add_delayed(
            swarm, out, k, m_g * c2, random[:, 3], self.delayed_gbest, delays, everywhere
        )
        return out

    @staticmethod
    def add_delayed(
        swarm: Swarm,
        out: FloatArray,
        k: int,
        scale: FloatArray,
        uniform: FloatArray,
        delayed: Delayed,
        delays: FloatArray,
        everywhere: bool,
    ) -> None:
        """``out += scale * r * (p(k - tau) - x)`` where ``scale`` is not zero (or everywhere)."""
        repetitions = out.shape[0]
        reps = np.arange(repetitions) if everywhere else np.flatnonzero(scale)
        if reps.size == 0:
            return
        x = swarm.position[reps]
        term = _per_repetition(scale[reps]) * uniform[reps]
        term *= delayed(swarm, k, delays, reps) - x
        out[reps] += term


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
            "Song, Wang & Zou, Eqs. 13-19; c1/c2 schedule from the TVAC lineage (docs/design.md)",
        ),
        AlgorithmSpec(
            "fopso",
            "FOPSO (fractional-order velocity)",
            FractionalPSO(adaptive=False),
            {"alpha": 0.74, "c1": 2.0, "c2": 2.0, "fractional_coefficients": "exact"},
            "Pires et al. 2010; alpha = 0.74 calibrated to the paper's Table II (docs/design.md)",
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
            "Zeng et al. 2016; reconstructed from the abstract and lineage (docs/design.md)",
            reconstructed=True,
        ),
        AlgorithmSpec(
            "mdpso",
            "MDPSO (multimodal delayed PSO)",
            MultimodalDelayedPSO(),
            {"w_start": 0.9, "w_end": 0.4, **_TVAC},
            "Song, Wang & Zou 2017; equations as in two public implementations (docs/design.md)",
        ),
    )
}
