"""``fixed``: the bit-exact integer model of the core (pnlk.quant), W and F configurable."""

from __future__ import annotations

import numpy as np

from ..quant import FixedPoint, QuantizedNet, SaturationStats
from .base import Backend


class FixedBackend(Backend):
    """``last_stats``: the saturation events of the last extraction; ``total_stats``: of all."""

    name = "fixed"
    integer = True

    def __init__(self, weights=None, bits: int = 32, frac: int | None = None, **config):
        super().__init__(weights, **config)
        self.fmt = FixedPoint(bits, frac)
        self.qnet = QuantizedNet(self.weights.fold(), self.fmt)
        self.last_stats: SaturationStats | None = None
        self.total_stats = SaturationStats()

    def _features_raw(self, points) -> np.ndarray:
        stats = SaturationStats()
        phi = self.qnet.features(points, stats)
        self.last_stats = stats
        self.total_stats.add(stats)
        return phi

    def _features_raw_argmax(self, points):
        stats = SaturationStats()
        phi, idx = self.qnet.features_argmax(points, stats)
        self.last_stats = stats
        self.total_stats.add(stats)
        return phi, idx

    def describe(self) -> str:
        return f"fixed ({self.fmt})"
