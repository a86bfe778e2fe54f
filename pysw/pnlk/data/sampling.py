"""Resampling to exactly N points, unit-cube normalisation and surface sampling of meshes. numpy only."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..cloud import as_cloud
from ..errors import InputError


def _count(n, what: str = "number of points") -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"{what} must be a positive integer, got {n!r}")
    return int(n)


def resample(points, num_points: int, seed: int | None = 0) -> np.ndarray:
    """Exactly ``num_points`` points (M, 3) from a cloud (N, 3), seeded.

    M <= N: a random subset without repetition. M > N: every point once plus M - N random
    repeats, so the upsampled cloud still covers the whole input.
    """
    pts = as_cloud(points, "cloud")
    m = _count(num_points)
    n = pts.shape[0]
    rng = np.random.default_rng(seed)
    if m <= n:
        idx = rng.choice(n, m, replace=False)
    else:
        idx = np.concatenate([rng.permutation(n), rng.choice(n, m - n, replace=True)])
    return pts[idx]


@dataclass(frozen=True)
class Normalization:
    """A similarity ``x' = scale * (x - center)`` applied to clouds before registration.

    Registering two clouds in one normalised frame and mapping the result back keeps the
    rotation and gives the translation in the original units (:meth:`transform_to_original`).
    """

    center: np.ndarray   # (3,)
    scale: float

    @classmethod
    def unit_cube(cls, points) -> "Normalization":
        """Centre at the mean and scale so the largest side of the bounding box is 1.

        This is PointNetLK's ModelNet preprocessing (``OnUnitCube``). A cloud with no extent is
        refused.
        """
        pts = as_cloud(points, "cloud")
        side = float((pts.max(axis=0) - pts.min(axis=0)).max())
        if not side > 0.0:
            raise InputError("cloud: all points coincide, so it cannot be scaled to the unit cube")
        return cls(center=pts.mean(axis=0), scale=1.0 / side)

    def apply(self, points) -> np.ndarray:
        """Normalised points (N, 3)."""
        return (as_cloud(points, "cloud") - self.center) * self.scale

    def unapply(self, points) -> np.ndarray:
        """Points (N, 3) back in the original units."""
        return as_cloud(points, "cloud") / self.scale + self.center

    def transform_to_original(self, T_norm) -> np.ndarray:
        """A rigid (4, 4) transform between normalised clouds, expressed for the original clouds.

        With x' = s (x - c) for both clouds, T = N^-1 T' N keeps R and gets t = c + t'/s - R c.
        """
        T = np.array(T_norm, dtype=np.float64)
        R = T[:3, :3]
        out = np.eye(4)
        out[:3, :3] = R
        out[:3, 3] = self.center + T[:3, 3] / self.scale - R @ self.center
        return out

    def transform_to_normalized(self, T_orig) -> np.ndarray:
        """Inverse of :meth:`transform_to_original`: t' = s (t + R c - c)."""
        T = np.array(T_orig, dtype=np.float64)
        R = T[:3, :3]
        out = np.eye(4)
        out[:3, :3] = R
        out[:3, 3] = self.scale * (T[:3, 3] + R @ self.center - self.center)
        return out


def normalize_unit_cube(points) -> np.ndarray:
    """``Normalization.unit_cube(points).apply(points)``: the paper's unit-cube preprocessing."""
    return Normalization.unit_cube(points).apply(points)


def sample_surface(vertices, faces, num_points: int, seed: int | None = 0) -> np.ndarray:
    """``num_points`` points (M, 3) drawn uniformly by area from a triangle mesh, seeded.

    ``vertices``: (V, 3); ``faces``: (F, 3) int vertex indices.
    """
    v = as_cloud(vertices, "mesh vertices")
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3 or f.dtype.kind not in "iu":
        raise InputError(f"faces: expected an (F, 3) integer array, got {f.shape} {f.dtype}")
    if f.size and (f.min() < 0 or f.max() >= v.shape[0]):
        raise InputError("faces: a vertex index is out of range")
    m = _count(num_points)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    total = area.sum()
    if not total > 0.0:
        raise InputError("mesh: every face has zero area, so there is no surface to sample")
    rng = np.random.default_rng(seed)
    tri = rng.choice(len(f), m, p=area / total)
    # uniform barycentric coordinates by folding the unit square onto the triangle
    u, w = rng.random(m), rng.random(m)
    flip = u + w > 1.0
    u[flip], w[flip] = 1.0 - u[flip], 1.0 - w[flip]
    return a[tri] + u[:, None] * (b[tri] - a[tri]) + w[:, None] * (c[tri] - a[tri])
