"""ModelNet40 (Princeton ModelNet; Wu et al., "3D ShapeNets", CVPR 2015): a directory loader.

Two layouts are read:

* ``off``: the original release, ``<root>/<class>/{train,test}/<class>_XXXX.off``;
* ``normal_resampled``: PointNet++'s ``modelnet40_normal_resampled`` release, either as
  ``<root>/<class>/<class>_XXXX.txt`` with the lists ``modelnet40_{train,test}.txt`` in the root,
  or split into ``<root>/<class>/{train,test}/*.txt`` like the ``off`` layout.

PointNetLK's 20/20 split of the classes (train on one half, test generalisation on the other)
is read from ``modelnet40_half1.txt`` / ``modelnet40_half2.txt``, and the label order from
``modelnet40_shape_names.txt``; both are looked up in the root, its parent and
``<PNLK_DATA>/modelnet40``. numpy only.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import paths
from ..errors import InputError
from .readers import read_cloud, read_mesh
from .sampling import Normalization, resample, sample_surface

SPLITS = ("train", "test")
LAYOUTS = ("off", "normal_resampled")


@dataclass
class ModelNetSample:
    """One shape: ``points`` (N, 3) float64, its class, label and file."""

    points: np.ndarray
    label: int
    class_name: str
    path: Path


def _meta_file(root: Path | None, name: str) -> Path | None:
    dirs = [] if root is None else [root, root.parent]
    dirs.append(paths.data_dir() / "modelnet40")
    for d in dirs:
        if (d / name).is_file():
            return d / name
    return None


def _read_names(path: Path) -> list[str]:
    return [ln.strip() for ln in path.read_text().splitlines() if ln.strip()]


def shape_names(root: str | os.PathLike | None = None) -> list[str]:
    """The 40 class names in label order (``modelnet40_shape_names.txt``)."""
    f = _meta_file(Path(root) if root else None, "modelnet40_shape_names.txt")
    if f is None:
        raise InputError("modelnet40_shape_names.txt not found (looked beside the data and in "
                         f"{paths.data_dir() / 'modelnet40'}; set PNLK_DATA)")
    return _read_names(f)


def class_half(half: int | str, root: str | os.PathLike | None = None) -> list[str]:
    """The 20 classes of PointNetLK's half 1 or 2 (``1``, ``2``, ``"half1"`` or ``"half2"``)."""
    key = str(half).removeprefix("half")
    if key not in ("1", "2"):
        raise InputError(f"ModelNet40 class half must be 1 or 2 ('half1', 'half2'), got {half!r}")
    f = _meta_file(Path(root) if root else None, f"modelnet40_half{key}.txt")
    if f is None:
        raise InputError(f"modelnet40_half{key}.txt not found (looked beside the data and in "
                         f"{paths.data_dir() / 'modelnet40'}; set PNLK_DATA)")
    return _read_names(f)


class ModelNet40:
    """The shapes of one split, as (N, 3) clouds prepared the way the paper does.

    Each item is read (mesh vertices alone for ``.off``, the paper's protocol, or area-weighted
    surface samples with ``surface=True``), normalised into the unit cube if ``normalize``, and
    resampled to exactly ``num_points`` (None keeps every point). Item i is seeded by
    ``(seed, i)``.

    ``classes``: None (all found), ``"half1"``/``"half2"`` (PointNetLK's split) or a list of names.
    """

    def __init__(self, root: str | os.PathLike | None = None, split: str = "train",
                 classes: str | list[str] | None = None, num_points: int | None = 1024,
                 normalize: bool = True, surface: bool = False, seed: int = 0,
                 layout: str = "auto"):
        if root is None:
            root = paths.data_dir() / "modelnet40" / "off"
        self.root = Path(root)
        if not self.root.is_dir():
            raise InputError(f"ModelNet40 directory not found: {self.root}")
        if split not in SPLITS:
            raise InputError(f"ModelNet40 split must be one of {SPLITS}, got {split!r}")
        if layout not in LAYOUTS + ("auto",):
            raise InputError(f"ModelNet40 layout must be one of {LAYOUTS} or 'auto', got {layout!r}")
        self.split = split
        self.num_points = num_points
        self.normalize = normalize
        self.surface = surface
        self.seed = int(seed)
        if isinstance(classes, str):
            classes = class_half(classes, self.root)
        try:
            names = shape_names(self.root)
        except InputError:
            names = sorted(d.name for d in self.root.iterdir() if d.is_dir())
        self.shape_names = names
        if classes is not None:
            unknown = [c for c in classes if c not in names]
            if unknown:
                raise InputError(f"unknown ModelNet40 class(es): {unknown}")
        self.classes = list(classes) if classes is not None else names
        self.layout, self.files = self._scan(layout)
        if surface and self.layout != "off":
            raise InputError("surface sampling needs meshes: use the 'off' layout")
        if not self.files:
            raise InputError(f"no ModelNet40 {split} shapes of the chosen classes under {self.root}")

    def _scan(self, layout: str) -> tuple[str, list[tuple[Path, str]]]:
        found: dict[str, list[tuple[Path, str]]] = {"off": [], "normal_resampled": []}
        listing = self.root / f"modelnet40_{self.split}.txt"
        for c in self.classes:
            d = self.root / c / self.split
            if d.is_dir():
                found["off"] += [(f, c) for f in sorted(d.glob("*.off"))]
                found["normal_resampled"] += [(f, c) for f in sorted(d.glob("*.txt"))]
        if listing.is_file() and not found["normal_resampled"]:
            wanted = set(self.classes)
            for name in _read_names(listing):
                c = name.rsplit("_", 1)[0]
                if c in wanted:
                    found["normal_resampled"].append((self.root / c / f"{name}.txt", c))
        if layout == "auto":
            layout = "off" if found["off"] else "normal_resampled"
        return layout, found[layout]

    def __len__(self) -> int:
        return len(self.files)

    def __getitem__(self, i: int) -> ModelNetSample:
        if not -len(self) <= i < len(self):
            raise IndexError(i)
        i %= len(self)
        path, c = self.files[i]
        rng_seed = [self.seed, i]
        if self.surface:
            mesh = read_mesh(path)
            n = self.num_points or mesh.vertices.shape[0]
            pts = sample_surface(mesh.vertices, mesh.faces, n, seed=rng_seed)
        else:
            pts = read_cloud(path)
        if self.normalize:
            pts = Normalization.unit_cube(pts).apply(pts)
        if self.num_points is not None and not self.surface:
            pts = resample(pts, self.num_points, seed=rng_seed)
        return ModelNetSample(pts, self.shape_names.index(c), c, path)
