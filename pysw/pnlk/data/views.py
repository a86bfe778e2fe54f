"""How a sensor sees a shape, for realistic evaluation and training: sensor noise, outliers and
a partial view. The same functions make the ``noisy`` and ``partial`` protocols of
``pnlk eval accuracy`` and the augmented pairs of ``pnlk train``. numpy only, seeded through
the ``rng`` each function is given.
"""

from __future__ import annotations

import math

import numpy as np

from ..cloud import as_cloud
from ..errors import InputError


def check_fraction(v, name: str, low_open: bool = False) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {v!r}") from None
    ok = (0.0 < f <= 1.0) if low_open else (0.0 <= f <= 1.0)
    if not (math.isfinite(f) and ok):
        raise InputError(f"{name} must be in {'(0, 1]' if low_open else '[0, 1]'}, got {v!r}")
    return f


def check_sigma(sigma) -> float:
    """A noise standard deviation: a finite number >= 0 (InputError otherwise)."""
    try:
        s = float(sigma)
    except (TypeError, ValueError):
        raise InputError(f"noise sigma must be a number, got {sigma!r}") from None
    if not (math.isfinite(s) and s >= 0.0):
        raise InputError(f"noise sigma must be a finite number >= 0, got {sigma!r}")
    return s


def add_noise(points, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """``points`` (N, 3) plus isotropic Gaussian noise of standard deviation ``sigma`` per axis
    (in the cloud's units)."""
    pts = as_cloud(points, "cloud")
    s = check_sigma(sigma)
    return pts + rng.normal(0.0, s, pts.shape) if s > 0 else pts.copy()


def add_outliers(points, rate: float, rng: np.random.Generator) -> np.ndarray:
    """Replace ``round(rate * N)`` random points of ``points`` (N, 3) by outliers drawn uniformly
    from the cloud's axis-aligned bounding box (a range sensor's stray returns near the object).
    The number of points stays N."""
    pts = as_cloud(points, "cloud").copy()
    r = check_fraction(rate, "outlier rate")
    k = int(round(r * pts.shape[0]))
    if k:
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        idx = rng.choice(pts.shape[0], k, replace=False)
        pts[idx] = rng.uniform(lo, hi, (k, 3))
    return pts


def view_direction(rng: np.random.Generator) -> np.ndarray:
    """A viewing direction (3,), uniform on the sphere."""
    while True:
        d = rng.standard_normal(3)
        n = float(np.linalg.norm(d))
        if n > 1e-8:
            return d / n


def pool_size(num_points: int, keep: float) -> int:
    """How many surface samples to draw so that a cut keeping the share ``keep`` leaves
    ``num_points``: ceil(num_points / keep)."""
    return int(math.ceil(int(num_points) / check_fraction(keep, "kept fraction", low_open=True) - 1e-9))


def partial_view(points, num_points: int, direction) -> np.ndarray:
    """The ``num_points`` of ``points`` (M, 3) that lie farthest along ``direction`` (3,): the
    side of the shape that faces a viewer far away in that direction, cut off by a plane
    perpendicular to it, as a range scan sees one side. With area-uniform samples, the kept
    share of the surface is ``num_points / M`` (draw M = :func:`pool_size` samples).

    The cut is a half-space, so on a non-convex shape it keeps some surface a real scan would
    not see (self-occlusion is not modelled).
    """
    pts = as_cloud(points, "cloud")
    n = int(num_points)
    if not 1 <= n <= pts.shape[0]:
        raise InputError(f"partial view: cannot keep {n} of {pts.shape[0]} points")
    d = np.asarray(direction, dtype=np.float64)
    h = pts @ d
    keep = np.argpartition(-h, n - 1)[:n]
    return pts[np.sort(keep)]


__all__ = ["add_noise", "add_outliers", "check_fraction", "check_sigma", "partial_view", "pool_size",
           "view_direction"]
