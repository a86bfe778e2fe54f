"""Seeded synthetic shapes for training and tests: surface samples of boxes, cylinders, cones,
spheres, tori and unions of them. numpy only; the same seed always gives the same cloud.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..errors import InputError
from ..geometry import exp_so3, random_axis
from .sampling import _count, normalize_unit_cube

#: The shape kinds, in label order.
SHAPES = ("box", "cylinder", "cone", "sphere", "torus", "union")


def _box(rng: np.random.Generator, n: int) -> tuple[np.ndarray, float]:
    size = rng.uniform(0.3, 1.0, 3)
    areas = np.array([size[1] * size[2], size[0] * size[2], size[0] * size[1]]).repeat(2)
    face = rng.choice(6, n, p=areas / areas.sum())
    pts = rng.uniform(-0.5, 0.5, (n, 3)) * size
    axis = face // 2
    pts[np.arange(n), axis] = np.where(face % 2 == 0, -0.5, 0.5) * size[axis]
    return pts, float(areas.sum())


def _sphere(rng: np.random.Generator, n: int) -> tuple[np.ndarray, float]:
    r = rng.uniform(0.3, 0.6)
    d = rng.standard_normal((n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return r * d, float(4 * np.pi * r * r)


def _cylinder(rng: np.random.Generator, n: int) -> tuple[np.ndarray, float]:
    r, h = rng.uniform(0.15, 0.5), rng.uniform(0.3, 1.0)
    side, cap = 2 * np.pi * r * h, np.pi * r * r
    part = rng.choice(3, n, p=np.array([side, cap, cap]) / (side + 2 * cap))
    phi = rng.uniform(0, 2 * np.pi, n)
    rad = np.where(part == 0, r, r * np.sqrt(rng.random(n)))   # uniform on the discs
    z = np.where(part == 0, rng.uniform(-h / 2, h / 2, n), np.where(part == 1, -h / 2, h / 2))
    return np.stack([rad * np.cos(phi), rad * np.sin(phi), z], axis=1), float(side + 2 * cap)


def _cone(rng: np.random.Generator, n: int) -> tuple[np.ndarray, float]:
    r, h = rng.uniform(0.2, 0.5), rng.uniform(0.3, 1.0)
    slant = np.hypot(r, h)
    lateral, base = np.pi * r * slant, np.pi * r * r
    on_side = rng.random(n) < lateral / (lateral + base)
    phi = rng.uniform(0, 2 * np.pi, n)
    frac = np.sqrt(rng.random(n))          # area grows linearly with the distance from the apex
    rad = r * frac
    z = np.where(on_side, h / 2 - h * frac, -h / 2)
    return np.stack([rad * np.cos(phi), rad * np.sin(phi), z], axis=1), float(lateral + base)


def _torus(rng: np.random.Generator, n: int) -> tuple[np.ndarray, float]:
    big = rng.uniform(0.3, 0.5)
    small = rng.uniform(0.05, 0.6) * big
    # the area element is proportional to (R + r cos v): sample v by rejection
    v = np.empty(0)
    while v.size < n:
        cand = rng.uniform(0, 2 * np.pi, 2 * n)
        keep = rng.random(2 * n) < (big + small * np.cos(cand)) / (big + small)
        v = np.concatenate([v, cand[keep]])
    v = v[:n]
    u = rng.uniform(0, 2 * np.pi, n)
    ring = big + small * np.cos(v)
    pts = np.stack([ring * np.cos(u), ring * np.sin(u), small * np.sin(v)], axis=1)
    return pts, float(4 * np.pi ** 2 * big * small)


_PRIMITIVES: dict[str, Callable[[np.random.Generator, int], tuple[np.ndarray, float]]] = {
    "box": _box, "cylinder": _cylinder, "cone": _cone, "sphere": _sphere, "torus": _torus,
}


def _placed(rng: np.random.Generator, kind: str, n: int) -> tuple[np.ndarray, float]:
    pts, area = _PRIMITIVES[kind](rng, n)
    R = exp_so3(rng.uniform(0, np.pi) * random_axis(rng))
    return pts @ R.T, area


def _union(rng: np.random.Generator, n: int) -> np.ndarray:
    kinds = [str(k) for k in rng.choice(list(_PRIMITIVES), int(rng.integers(2, 4)))]
    # first draw each part densely, then split the n points in proportion to the parts' areas
    parts = [_placed(rng, k, n) for k in kinds]
    areas = np.array([a for _, a in parts])
    counts = rng.multinomial(n, areas / areas.sum())
    offsets = rng.uniform(-0.4, 0.4, (len(parts), 3))
    return np.concatenate([p[:c] + o for (p, _), c, o in zip(parts, counts, offsets)])


def synthetic_shape(kind: str = "union", num_points: int = 1024, seed: int | None = 0,
                    normalize: bool = True) -> np.ndarray:
    """A seeded (num_points, 3) surface sample of one synthetic shape.

    ``kind``: one of :data:`SHAPES`. Each shape gets random dimensions and a random orientation;
    a ``union`` joins 2-3 random primitives at random offsets. ``normalize`` puts the result in
    the unit cube (:func:`pnlk.data.normalize_unit_cube`).
    """
    if kind not in SHAPES:
        raise InputError(f"unknown synthetic shape {kind!r}; choose from {', '.join(SHAPES)}")
    n = _count(num_points)
    rng = np.random.default_rng(seed)
    pts = _union(rng, n) if kind == "union" else _placed(rng, kind, n)[0]
    return normalize_unit_cube(pts) if normalize else pts


class SyntheticShapes:
    """A seeded, indexable set of synthetic shapes: item i is ``(points (N, 3), label)``.

    Labels index :data:`SHAPES` (or ``kinds``); item i has kind ``kinds[i % len(kinds)]`` and is
    generated from the seed pair (seed, i), so items do not depend on each other or on order.
    """

    def __init__(self, size: int, num_points: int = 1024, kinds: tuple[str, ...] = SHAPES,
                 seed: int = 0, normalize: bool = True):
        self.size = _count(size, "size")
        self.num_points = _count(num_points)
        bad = [k for k in kinds if k not in SHAPES]
        if bad or not kinds:
            raise InputError(f"unknown synthetic shape(s) {bad}; choose from {', '.join(SHAPES)}")
        self.kinds = tuple(kinds)
        self.seed = int(seed)
        self.normalize = normalize

    def __len__(self) -> int:
        return self.size

    def __getitem__(self, i: int) -> tuple[np.ndarray, int]:
        if not -self.size <= i < self.size:
            raise IndexError(i)
        i %= self.size
        kind = self.kinds[i % len(self.kinds)]
        pts = synthetic_shape(kind, self.num_points, seed=[self.seed, i], normalize=self.normalize)
        return pts, SHAPES.index(kind)
