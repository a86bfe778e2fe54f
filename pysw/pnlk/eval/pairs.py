"""The paper's evaluation pairs (Sugiura & Matsutani, Sec. V-A), the same for every method.

A template is a ModelNet40 shape (Wu et al., CVPR 2015): the mesh vertices (``off``) or the
surface points of the ``normal_resampled`` release, put into the unit cube and resampled to N
points. The source is the template rotated about a random axis by exactly theta and translated
by U[0, 0.3)^3 (:func:`pnlk.geometry.perturb`). Pair (sample, theta) is seeded by
(seed, sample index, theta), so it does not depend on which other angles or methods are run.
numpy only.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import paths
from ..data import ModelNet40
from ..data.modelnet import class_half
from ..errors import InputError
from ..geometry import perturb

#: The layouts under ``<data>/modelnet40``, in the order samples are taken.
LAYOUTS = ("off", "normal_resampled")
SPLITS = ("unseen", "seen")
#: The paper's angles (0..90 in 10 degree steps) plus 45, where the results are reported.
DEFAULT_ANGLES = (0, 10, 20, 30, 40, 45, 50, 60, 70, 80, 90)
MAX_TRANS = 0.3


@dataclass
class EvalSample:
    """One template: ``points`` (N, 3) float64 in the unit cube."""

    index: int
    name: str
    class_name: str
    layout: str
    points: np.ndarray


@dataclass
class EvalPair:
    """A template, its perturbed source (N, 3) and the ground truth ``T_src_to_tmpl`` (4, 4)."""

    sample: EvalSample
    angle: float
    source: np.ndarray
    T_gt: np.ndarray

    @property
    def template(self) -> np.ndarray:
        return self.sample.points


def parse_angles(text: str) -> list[float]:
    """``"0,10,30"`` -> [0.0, 10.0, 30.0]; each angle in [0, 180], no repeats."""
    try:
        angles = [float(a) for a in str(text).split(",") if a.strip()]
    except ValueError:
        raise InputError(f"angles: expected comma-separated numbers of degrees, got {text!r}") from None
    if not angles:
        raise InputError(f"angles: no angle given in {text!r}")
    bad = [a for a in angles if not (np.isfinite(a) and 0.0 <= a <= 180.0)]
    if bad:
        raise InputError(f"angles must be in [0, 180] degrees, got {bad}")
    if len(set(angles)) != len(angles):
        raise InputError(f"angles: repeated values in {text!r}")
    return angles


def split_classes(split: str, train_half: str, root: Path) -> list[str]:
    """The classes of ``split``: ``seen`` is the training half, ``unseen`` the other one."""
    if split not in SPLITS:
        raise InputError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
    if train_half not in ("half1", "half2"):
        raise InputError(f"the training half must be 'half1' or 'half2', got {train_half!r}")
    other = "half2" if train_half == "half1" else "half1"
    return class_half(train_half if split == "seen" else other, root)


def load_samples(split: str = "unseen", train_half: str = "half1",
                 data_dir: str | os.PathLike | None = None, num_points: int = 1024,
                 max_samples: int | None = None, layouts: tuple[str, ...] = LAYOUTS,
                 seed: int = 0) -> list[EvalSample]:
    """The ModelNet40 templates of one split, meshes (vertices) first.

    ``max_samples`` keeps the first ones. Raises InputError when the data directory or the
    split's shapes are missing.
    """
    root = Path(data_dir) if data_dir is not None else paths.data_dir()
    mn = root / "modelnet40"
    if not mn.is_dir():
        raise InputError(f"ModelNet40 not found: {mn} is not a directory (set --data or PNLK_DATA)")
    bad = [l for l in layouts if l not in LAYOUTS]
    if bad or not layouts:
        raise InputError(f"unknown ModelNet40 layout(s) {bad}; choose from {', '.join(LAYOUTS)}")
    if max_samples is not None and max_samples < 1:
        raise InputError(f"the number of samples must be at least 1, got {max_samples}")
    classes = split_classes(split, train_half, mn)
    samples: list[EvalSample] = []
    for layout in layouts:
        if not (mn / layout).is_dir():
            continue
        try:
            ds = ModelNet40(mn / layout, split="train", classes=classes, num_points=num_points,
                            normalize=True, layout=layout, seed=seed)
        except InputError:
            continue
        for i in range(len(ds)):
            s = ds[i]
            samples.append(EvalSample(len(samples), s.path.stem, s.class_name, layout, s.points))
            if max_samples is not None and len(samples) >= max_samples:
                return samples
    if not samples:
        raise InputError(f"no ModelNet40 shapes of the {split} classes ({train_half} is the "
                         f"training half) under {mn}")
    return samples


def make_pairs(samples: list[EvalSample], angles: list[float], seed: int = 0,
               max_trans: float = MAX_TRANS) -> list[EvalPair]:
    """Every (sample, angle) pair, sample-major; seeded per pair."""
    pairs = []
    for s in samples:
        for a in angles:
            src, T_gt = perturb(s.points, a, max_trans, seed=[seed, s.index, int(round(a * 1000))])
            pairs.append(EvalPair(s, float(a), src, T_gt))
    return pairs
