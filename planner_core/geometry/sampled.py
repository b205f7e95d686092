"""A curve family at fixed parameters, as the cost sees it, and its basis as banded blocks.

:class:`SampledCurve` stacks the basis rows of the position and its first three derivatives
at the cost's ``M`` samples. A sample of a B-spline of degree ``p`` sees only the ``p + 1``
control points of its knot span, so the composite curve's matrix ``(4 M, K)`` is banded: the
dense product with ``K`` control points does about ``K / (p + 1)`` times the needed work.
:class:`BandedBasis` cuts the samples (in order) into groups of ``GROUP_SAMPLES``
consecutive ones; a group's rows are zero outside a window of ``width`` consecutive control
points, so the product is one batched matrix product of every group's block
``(4, n, width)`` with its window of the control points. The last group is padded with
copies of the last sample, so every group is full and a padded row equals a real one.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["GROUP_SAMPLES", "BandedBasis", "SampledCurve"]

FloatArray = NDArray[np.float64]

GROUP_SAMPLES = 32
"""Samples per block: 16, 32 and 64 took within 15 % of each other on composite curves of
K = 25-100 at 183-1500 samples (BLAS single-threaded), the product 2.3x faster than the dense
one at K = 53 and 4.5x at K = 100; at K = 25 the two are even."""


@dataclass(frozen=True)
class BandedBasis:
    """``blocks[o, g] @ Q[windows[g]]`` is the ``o``-th derivative at the samples of group
    ``g`` (``rows`` in all, the first ``samples`` of them real)."""

    blocks: NDArray[Any]
    windows: NDArray[np.intp]
    samples: int

    @classmethod
    def of(cls, matrix: FloatArray, samples: int) -> BandedBasis | None:
        """The blocks of a stacked basis ``(4 samples, K)``; None when they would do more
        than half the dense product's work (a single Bezier curve's basis is dense)."""
        count = matrix.shape[1]
        groups = -(-samples // GROUP_SAMPLES)
        rows = np.minimum(np.arange(groups * GROUP_SAMPLES), samples - 1)
        padded = matrix.reshape(4, samples, count)[:, rows].reshape(4, groups, -1, count)
        used = (padded != 0).any(axis=(0, 2))
        first = np.argmax(used, axis=1)
        width = int((count - np.argmax(used[:, ::-1], axis=1) - first).max())
        if 2 * width > count:
            return None
        windows = np.minimum(first, count - width)[:, None] + np.arange(width)
        blocks = np.take_along_axis(padded, windows[None, :, None, :], axis=3)
        return cls(np.ascontiguousarray(blocks), windows.astype(np.intp), samples)

    @property
    def rows(self) -> int:
        """Rows of each derivative: the samples padded to whole groups."""
        return int(self.blocks.shape[1] * self.blocks.shape[2])

    def astype(self, dtype: np.dtype[Any]) -> BandedBasis:
        """The same blocks in another precision."""
        return BandedBasis(self.blocks.astype(dtype), self.windows, self.samples)

    def apply(self, points: NDArray[Any], out: NDArray[Any] | None = None) -> NDArray[Any]:
        """``(C, 4, rows, N)``: the derivatives of ``C`` coordinates of ``N`` curves, given
        their control points ``(C, K, N)``, in one batched product (into ``out``)."""
        shape = (points.shape[0], 4, self.rows, points.shape[2])
        if out is None:
            out = np.empty(shape, dtype=np.result_type(self.blocks, points))
        grouped = out.reshape(*shape[:2], *self.blocks.shape[1:3], shape[3])
        np.matmul(self.blocks, points[:, None, self.windows], out=grouped)
        return out


@dataclass(frozen=True)
class SampledCurve:
    """A curve family at fixed parameters: ``matrix @ Q`` stacks ``P, P', P'', P'''``.

    ``matrix`` has shape ``(4 M, K)``, rows ``k M .. (k + 1) M`` giving the k-th derivative
    with respect to ``t`` at the ``M`` parameters ``t``; ``weights`` are quadrature weights of
    ``integral dt`` over those parameters (trapezoid rule, piece by piece).
    """

    t: FloatArray
    matrix: FloatArray
    weights: FloatArray

    @property
    def samples(self) -> int:
        return int(self.t.size)

    @cached_property
    def banded(self) -> BandedBasis | None:
        """``matrix`` as banded blocks, when they are cheaper than the dense product."""
        return BandedBasis.of(self.matrix, self.samples)
