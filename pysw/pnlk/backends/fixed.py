"""``fixed``: the bit-exact integer model of the core (pnlk.quant), its number formats
configurable: the uniform (W, F), or activations (W_a, F_a) and weights W_w with F_w,l."""

from __future__ import annotations

import numpy as np

from ..quant import FixedPoint, QuantizedNet, SaturationStats
from .base import Backend


class FixedBackend(Backend):
    """``last_stats``: the saturation events of the last extraction; ``total_stats``: of all."""

    name = "fixed"
    integer = True

    def __init__(self, weights=None, bits: int = 32, frac: int | None = None,
                 weight_bits: int | None = None, weight_frac=None, **config):
        """``bits``, ``frac``: W_a, F_a (the uniform W, F); ``weight_bits``, ``weight_frac``:
        W_w and F_w,l (as :class:`pnlk.quant.FixedPoint`; ``fmt`` is then resolved)."""
        super().__init__(weights, **config)
        self.qnet = QuantizedNet(self.weights.fold(),
                                 FixedPoint(bits, frac, weight_bits, weight_frac))
        self.fmt = self.qnet.fmt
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
