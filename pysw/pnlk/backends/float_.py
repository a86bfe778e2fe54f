"""``float``: numpy float64 forward pass with BatchNorm folded."""

from __future__ import annotations

from ..model import forward_folded
from .base import Backend


class FloatBackend(Backend):
    name = "float"

    def __init__(self, weights=None, **config):
        super().__init__(weights, **config)
        self.folded = self.weights.fold()

    def _features(self, points):
        return forward_folded(self.folded, points)
