"""Training clouds: seeded synthetic shapes plus the ModelNet40 samples of the training class half,
and the registration pairs made from them (the source an independent sample of the template's
shape, with sensor noise, outliers and partial views: :class:`PairAugment`).

Every batch is drawn from a seed key (seed, stage, epoch, step), so a run is reproducible and a
resumed run sees exactly the batches it would have seen. numpy only.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import paths
from ..data import (SHAPES, ModelNet40, normalize_unit_cube, read_cloud, read_mesh, resample,
                    sample_surface, synthetic_shape)
from ..data.modelnet import class_half
from ..data.views import (add_noise, add_outliers, check_fraction, check_sigma, partial_view,
                          pool_size, view_direction)
from ..errors import InputError
from ..geometry import exp_se3

#: ModelNet40 layouts under ``<data>/modelnet40`` that training reads.
MODELNET_LAYOUTS = ("off", "normal_resampled")


@dataclass
class _Shape:
    """One ModelNet40 shape: unit-cube ``points`` (P, 3) and, for meshes, ``faces`` (F, 3)."""

    points: np.ndarray
    faces: np.ndarray | None
    label: int
    name: str


def load_modelnet_half(data_dir: str | os.PathLike | None, half: str) -> list[_Shape]:
    """Every ModelNet40 train shape of class half ``half`` found under ``<data_dir>/modelnet40``.

    Meshes (``off/``) keep their faces for surface sampling; ``normal_resampled/`` clouds keep
    their 10,000 points. Labels index the 20 classes of the half.
    """
    root = Path(data_dir) if data_dir is not None else paths.data_dir()
    mn = root / "modelnet40"
    if not mn.is_dir():
        raise InputError(f"ModelNet40 not found: {mn} is not a directory (set --data or PNLK_DATA)")
    classes = class_half(half, mn)
    shapes: list[_Shape] = []
    for layout in MODELNET_LAYOUTS:
        if not (mn / layout).is_dir():
            continue
        try:
            ds = ModelNet40(mn / layout, split="train", classes=classes, num_points=None,
                            normalize=False, layout=layout)
        except InputError:
            continue          # none of these classes in this layout
        for path, c in ds.files:
            if layout == "off":
                mesh = read_mesh(path)
                pts, faces = mesh.vertices, mesh.faces
            else:
                pts, faces = read_cloud(path), None
            shapes.append(_Shape(normalize_unit_cube(pts), faces, classes.index(c),
                                 f"{layout}/{path.stem}"))
    return shapes


@dataclass(frozen=True)
class PairAugment:
    """How the source of a training pair differs from its template (``pnlk train`` options).

    Per pair: with probability ``resample`` the source is an independent sample of the
    template's shape (else the template's own points); with probability ``partial`` it keeps
    only the share U[``keep_min``, 1) of the surface that faces a random viewing direction
    (:func:`pnlk.data.views.partial_view`); Gaussian noise of a standard deviation drawn from
    U[0, ``noise``) and a share U[0, ``outliers``) of outliers are added. All zero: the source
    is the template's points, as in PointNetLK's training.
    """

    resample: float = 0.0
    noise: float = 0.0
    outliers: float = 0.0
    partial: float = 0.0
    keep_min: float = 0.7

    def __post_init__(self):
        check_fraction(self.resample, "resample")
        check_sigma(self.noise)
        check_fraction(self.outliers, "outliers")
        check_fraction(self.partial, "partial")
        check_fraction(self.keep_min, "keep-min", low_open=True)

    @property
    def active(self) -> bool:
        return bool(self.resample or self.noise or self.outliers or self.partial)


class TrainingShapes:
    """A seeded source of training clouds (N, 3) in the unit cube, with class labels.

    A fraction ``modelnet_fraction`` of each batch comes from the ModelNet40 shapes (mesh
    vertices or surface samples, or a subset of a resampled cloud), the rest from the synthetic
    generator (:func:`pnlk.data.synthetic_shape`). Each cloud is stretched by a random factor in
    [1 - stretch, 1 + stretch] per axis and put back into the unit cube. Labels: the synthetic
    kinds first (:data:`pnlk.data.SHAPES`), then the 20 classes of the half.
    """

    def __init__(self, num_points: int, modelnet: list[_Shape], modelnet_fraction: float = 0.5,
                 stretch: float = 0.15, seed: int = 0):
        if not 0.0 <= modelnet_fraction <= 1.0:
            raise InputError(f"modelnet fraction must be in [0, 1], got {modelnet_fraction}")
        if modelnet_fraction > 0 and not modelnet:
            raise InputError("no ModelNet40 shapes to train on (use a modelnet fraction of 0 for "
                             "synthetic shapes alone)")
        self.num_points = int(num_points)
        self.modelnet = modelnet
        self.modelnet_fraction = float(modelnet_fraction)
        self.stretch = float(stretch)
        self.seed = int(seed)

    @property
    def num_classes(self) -> int:
        return len(SHAPES) + 20

    def _one(self, rng: np.random.Generator) -> tuple[np.ndarray, int]:
        n = self.num_points
        if self.modelnet and rng.random() < self.modelnet_fraction:
            s = self.modelnet[int(rng.integers(len(self.modelnet)))]
            if s.faces is not None and len(s.faces) and rng.random() < 0.5:
                pts = sample_surface(s.points, s.faces, n, seed=rng)
            else:
                pts = resample(s.points, n, seed=rng)
            label = len(SHAPES) + s.label
        else:
            k = int(rng.integers(len(SHAPES)))
            pts = synthetic_shape(SHAPES[k], n, seed=rng, normalize=False)
            label = k
        if self.stretch > 0:
            pts = pts * rng.uniform(1.0 - self.stretch, 1.0 + self.stretch, 3)
        return normalize_unit_cube(pts), label

    def batch(self, size: int, key: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """``size`` clouds (B, N, 3) float32 and labels (B,) int64, drawn from seed ``key``."""
        rng = np.random.default_rng([self.seed, *key])
        pts, labels = zip(*(self._one(rng) for _ in range(size)))
        return np.stack(pts).astype(np.float32), np.array(labels, dtype=np.int64)

    def _surface(self, rng: np.random.Generator, m: int) -> np.ndarray:
        """``m`` independent surface samples of one random shape (before stretching)."""
        if self.modelnet and rng.random() < self.modelnet_fraction:
            s = self.modelnet[int(rng.integers(len(self.modelnet)))]
            if s.faces is not None and len(s.faces):
                return sample_surface(s.points, s.faces, m, seed=rng)
            return resample(s.points, m, seed=rng)
        k = int(rng.integers(len(SHAPES)))
        return synthetic_shape(SHAPES[k], m, seed=rng, normalize=False)

    def _pair(self, rng: np.random.Generator, aug: PairAugment,
              noise_rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """One (template, source); the noise and outliers come from ``noise_rng``, so turning
        them on or off leaves the geometry of every pair of the batch as it was."""
        n = self.num_points
        resampled = rng.random() < aug.resample
        partial = rng.random() < aug.partial
        keep = rng.uniform(aug.keep_min, 1.0) if partial else 1.0
        if resampled:
            m = pool_size(n, keep) if partial else n
            pool = self._surface(rng, n + m)
            if self.stretch > 0:
                pool = pool * rng.uniform(1.0 - self.stretch, 1.0 + self.stretch, 3)
            pool = normalize_unit_cube(pool)           # one frame for template and source
            pool = pool[rng.permutation(len(pool))]    # two disjoint, independent samples
            tmpl, src = pool[:n], pool[n:]
        else:
            tmpl, _ = self._one(rng)
            src = tmpl
        if partial:
            src = partial_view(src, max(int(round(keep * len(src))), 8) if not resampled else n,
                               view_direction(rng))
            if len(src) < n:                           # same points: back to N, with repeats
                src = resample(src, n, seed=rng)
        if aug.noise > 0:
            src = add_noise(src, noise_rng.uniform(0.0, aug.noise), noise_rng)
        if aug.outliers > 0:
            src = add_outliers(src, noise_rng.uniform(0.0, aug.outliers), noise_rng)
        return tmpl, src

    def pair_batch(self, size: int, key: tuple[int, ...], aug: PairAugment
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Templates (B, N, 3) and their sources (B, N, 3), both float64 in the template's frame
        (not yet moved), drawn from seed ``key``. Without augmentation the sources are the
        templates, drawn exactly as :meth:`batch` draws them."""
        if not aug.active:
            tmpl, _ = self.batch(size, key)
            return tmpl.astype(np.float64), tmpl.astype(np.float64)
        rng = np.random.default_rng([self.seed, *key])
        noise_rng = np.random.default_rng([self.seed, *key, _NOISE_STREAM])
        tmpl, src = zip(*(self._pair(rng, aug, noise_rng) for _ in range(size)))
        return np.stack(tmpl), np.stack(src)


#: Seed tag of the noise and outlier draws of a batch (a stream apart from the geometry's).
_NOISE_STREAM = 0x6E6F6973


def random_twists(size: int, max_norm: float, rng: np.random.Generator) -> np.ndarray:
    """Twists (B, 6) as in PointNetLK's training: a random direction, norm U[0, max_norm)."""
    x = rng.standard_normal((size, 6))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return x * rng.uniform(0.0, max_norm, (size, 1))


def perturbed_pairs(clouds: np.ndarray, twists: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sources exp(xi) C (B, N, 3) float32 of clouds C in the template frame (the templates
    themselves, or their sources from :meth:`TrainingShapes.pair_batch`), and the ground truths
    ``T_src_to_tmpl`` (B, 4, 4)."""
    G = exp_se3(twists)                                        # template -> source
    src = np.einsum("bij,bnj->bni", G[:, :3, :3], clouds) + G[:, None, :3, 3]
    Rt = np.swapaxes(G[:, :3, :3], 1, 2)
    T_gt = np.zeros_like(G)
    T_gt[:, :3, :3] = Rt
    T_gt[:, :3, 3] = -np.einsum("bij,bj->bi", Rt, G[:, :3, 3])
    T_gt[:, 3, 3] = 1.0
    return src.astype(np.float32), T_gt
