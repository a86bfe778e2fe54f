"""The interface every backend implements."""

from __future__ import annotations

import time

import numpy as np

from ..cloud import as_cloud
from ..errors import InputError
from ..model import load_weights


class Backend:
    """Loads the weights once; then ``features(points)`` returns the (K,) float64 global feature.

    Integer backends (``integer = True``) also return the raw integer words with
    ``features_raw(points)``. ``calls`` and ``time_s`` count the extractions and their wall time.
    """

    name = "base"
    integer = False

    def __init__(self, weights=None, **config):
        if config:
            raise InputError(f"backend {self.name!r} takes no option(s) {sorted(config)}")
        self.weights = load_weights(weights)
        self.calls = 0
        self.time_s = 0.0

    @property
    def widths(self) -> tuple[int, ...]:
        return self.weights.widths

    @property
    def feature_dim(self) -> int:
        return self.weights.feature_dim

    def features(self, points) -> np.ndarray:
        pts = as_cloud(points)
        t0 = time.perf_counter()
        try:
            return np.asarray(self._features(pts), dtype=np.float64)
        finally:
            self.calls += 1
            self.time_s += time.perf_counter() - t0

    def features_raw(self, points) -> np.ndarray:
        raise InputError(f"backend {self.name!r} is not an integer backend: it has no raw words")

    def _features(self, points: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def describe(self) -> str:
        return self.name

    def close(self) -> None:
        """Release resources (simulators, devices). Idempotent."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
