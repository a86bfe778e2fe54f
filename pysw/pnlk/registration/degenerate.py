"""Which rigid motions a cloud leaves undetermined: coincident points (every rotation) or points on
one line (the rotation about it). A planar cloud determines every motion unless it is symmetric.
"""

from __future__ import annotations

import numpy as np

#: Principal extents below this fraction of the largest count as zero.
EXTENT_RTOL = 1e-6


def principal_extents(points: np.ndarray) -> np.ndarray:
    """Singular values (3,) of the centred cloud (N, 3), largest first (RMS extent * sqrt(N))."""
    q = points - points.mean(axis=0)
    return np.linalg.svd(q, compute_uv=False) if q.shape[0] >= 3 else np.zeros(3)


def degeneracy(points: np.ndarray, name: str, rtol: float = EXTENT_RTOL) -> str | None:
    """A sentence naming what ``points`` (N, 3) leave undetermined, or None if nothing."""
    span = float(np.ptp(points, axis=0).max())
    if span <= 1e-12 * float(np.abs(points).max()) or span == 0.0:
        return f"all {name} points coincide: no rotation is determined"
    s = principal_extents(points)
    if s[1] <= rtol * s[0]:
        return f"the {name} points are collinear: the rotation about their line is undetermined"
    return None
