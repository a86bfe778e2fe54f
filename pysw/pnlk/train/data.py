"""Training clouds: seeded synthetic shapes plus the ModelNet40 samples of the training class half.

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


def random_twists(size: int, max_norm: float, rng: np.random.Generator) -> np.ndarray:
    """Twists (B, 6) as in PointNetLK's training: a random direction, norm U[0, max_norm)."""
    x = rng.standard_normal((size, 6))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return x * rng.uniform(0.0, max_norm, (size, 1))


def perturbed_pairs(templates: np.ndarray, twists: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sources exp(xi) T (B, N, 3) float32 and the ground truths ``T_src_to_tmpl`` (B, 4, 4)."""
    G = exp_se3(twists)                                        # template -> source
    src = np.einsum("bij,bnj->bni", G[:, :3, :3], templates) + G[:, None, :3, 3]
    Rt = np.swapaxes(G[:, :3, :3], 1, 2)
    T_gt = np.zeros_like(G)
    T_gt[:, :3, :3] = Rt
    T_gt[:, :3, 3] = -np.einsum("bij,bj->bi", Rt, G[:, :3, 3])
    T_gt[:, 3, 3] = 1.0
    return src.astype(np.float32), T_gt
