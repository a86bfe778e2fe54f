"""Validation of point clouds at public entry points."""

from __future__ import annotations

import numpy as np

from .errors import InputError


def as_cloud(points, name: str = "cloud", min_points: int = 1) -> np.ndarray:
    """Return ``points`` as a C-contiguous (N, 3) float64 array, or raise InputError.

    Rejects wrong shapes, non-numeric data, non-finite coordinates and clouds with fewer than
    ``min_points`` points.
    """
    try:
        a = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an (N, 3) array of numbers") from None
    if a.ndim != 2 or a.shape[1] != 3:
        raise InputError(f"{name}: expected an (N, 3) array of points, got shape {a.shape}")
    if a.shape[0] < min_points:
        if a.shape[0] == 0:
            raise InputError(f"{name}: the cloud is empty (0 points)")
        raise InputError(f"{name}: needs at least {min_points} points, got {a.shape[0]}")
    bad = ~np.isfinite(a)
    if bad.any():
        rows = np.flatnonzero(bad.any(axis=1))
        raise InputError(
            f"{name}: {rows.size} point(s) have non-finite coordinates (NaN or inf), "
            f"first at row {int(rows[0])}"
        )
    return np.ascontiguousarray(a)
