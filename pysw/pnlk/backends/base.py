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
    ``features_raw(points)``. ``features_argmax(points)`` also returns, per feature, the index
    of the point the max-pool selected (the first point that reaches the maximum), which the
    analytic Jacobian needs (:mod:`pnlk.registration.jacobian`); ``has_argmax`` says whether
    this backend can. ``calls`` and ``time_s`` count the extractions and their wall time.
    """

    name = "base"
    integer = False
    #: the float type of a float backend's features (its resolution is this type's epsilon)
    feature_dtype = np.float64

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
    def folded(self):
        """The float network with BatchNorm folded (computed once)."""
        f = self.__dict__.get("_folded")
        if f is None:
            f = self.__dict__["_folded"] = self.weights.fold()
        return f

    @property
    def has_argmax(self) -> bool:
        """Whether :meth:`features_argmax` works here (a core must be built with the index reply)."""
        return True

    @property
    def feature_lsb(self) -> float | None:
        """The resolution of one feature value: one LSB, 2**-F, for integer backends; None for
        float ones (whose resolution is relative to the value)."""
        fmt = getattr(self, "fmt", None)
        return fmt.lsb if fmt is not None else None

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

    def features_argmax(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Global feature (K,) float64 and the selected point of each feature (K,) int64."""
        if not self.has_argmax:
            raise InputError(f"{self.describe()} has no arg-max reply")
        phi, idx = self._timed(self._features_argmax, points)
        return np.asarray(phi, dtype=np.float64), np.asarray(idx, dtype=np.int64)

    def features_raw_argmax(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Integer feature words (K,) and arg-max (K,), int64 (integer backends)."""
        if not self.integer:
            raise InputError(f"backend {self.name!r} is not an integer backend: it has no raw words")
        if not self.has_argmax:
            raise InputError(f"{self.describe()} has no arg-max reply")
        return self._timed(self._features_raw_argmax, points)

    def _features_argmax(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.integer:
            phi, idx = self._features_raw_argmax(points)
            return self.fmt.to_real(phi), idx
        raise NotImplementedError

    def _features_raw_argmax(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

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
