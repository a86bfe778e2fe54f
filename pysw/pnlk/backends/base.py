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

    def _timed(self, fn, points) -> np.ndarray:
        pts = as_cloud(points)
        t0 = time.perf_counter()
        try:
            return fn(pts)
        finally:
            self.calls += 1
            self.time_s += time.perf_counter() - t0

    def features(self, points) -> np.ndarray:
        """Global feature (K,) float64 of a cloud (N, 3)."""
        return np.asarray(self._timed(self._features, points), dtype=np.float64)

    def features_raw(self, points) -> np.ndarray:
        """Integer feature words (K,) int64, exactly what the core returns (integer backends)."""
        if not self.integer:
            raise InputError(f"backend {self.name!r} is not an integer backend: it has no raw words")
        return self._timed(self._features_raw, points)

    def _features(self, points: np.ndarray) -> np.ndarray:
        if self.integer:
            return self.fmt.to_real(self._features_raw(points))
        raise NotImplementedError

    def _features_raw(self, points: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def describe(self) -> str:
        return self.name

    def close(self) -> None:
        """Release resources (simulators, devices). Idempotent."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
