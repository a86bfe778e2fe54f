"""``fixed``: the bit-exact integer model of the core (pnlk.quant), W and F configurable."""

from __future__ import annotations

import numpy as np

from ..cloud import as_cloud
from ..quant import FixedPoint, QuantizedNet, SaturationStats
from .base import Backend


class FixedBackend(Backend):
    name = "fixed"
    integer = True

    def __init__(self, weights=None, bits: int = 32, frac: int | None = None, **config):
        super().__init__(weights, **config)
        self.fmt = FixedPoint(bits, frac)
        self.qnet = QuantizedNet(self.weights.fold(), self.fmt)
        self.last_stats: SaturationStats | None = None

    def features_raw(self, points) -> np.ndarray:
        """Integer feature words (K,) int64: exactly what the core returns."""
        pts = as_cloud(points)
        stats = SaturationStats()
        phi = self.qnet.features(pts, stats)
        self.last_stats = stats
        return phi

    def _features(self, points):
        return self.fmt.to_real(self.features_raw(points))

    def describe(self) -> str:
        return f"fixed ({self.fmt})"
