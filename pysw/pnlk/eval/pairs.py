"""The evaluation pairs, the same for every method: the paper's protocol (Sugiura & Matsutani,
Sec. V-A) and three realistic ones.

A template is a ModelNet40 shape (Wu et al., CVPR 2015): the mesh vertices (``off``) or the
surface points of the ``normal_resampled`` release, put into the unit cube and resampled to N
points. The source is a cloud of the same shape rotated about a random axis by exactly theta and
translated by U[0, 0.3)^3 (:func:`pnlk.geometry.perturb`). Which cloud is the protocol's choice
(:class:`Protocol`):

* ``same``: the template's own points (the paper's protocol);
* ``resampled``: an independent sample of the shape's surface (a sensor never returns the
  same points twice); the template is a surface sample too;
* ``noisy``: ``resampled`` plus Gaussian noise of standard deviation ``sigma`` and a share
  ``outliers`` of the points replaced by stray points in the cloud's bounding box;
* ``partial``: an independent sample of the share ``keep`` of the surface that faces a random
  viewing direction (one side, as in a range scan), registered onto the whole template.

Pair (sample, theta, repeat) is seeded by (seed, sample index, theta[, repeat]), so it does not
depend on which other angles, methods or pairs are run, nor on the order they are run in; the
rigid perturbation of a pair is the same under every protocol. numpy only.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import paths
from ..data import ModelNet40, Normalization, read_cloud, read_mesh, resample, sample_surface
from ..data.modelnet import class_half
from ..data.views import (check_fraction, add_noise, add_outliers, check_sigma, partial_view, pool_size,
                          view_direction)
from ..errors import InputError
from ..geometry import perturb

#: The layouts under ``<data>/modelnet40``, in the order samples are taken.
LAYOUTS = ("off", "normal_resampled")
SPLITS = ("unseen", "seen")
#: The paper's angles (0..90 in 10 degree steps) plus 45, where the results are reported.
DEFAULT_ANGLES = (0, 10, 20, 30, 40, 45, 50, 60, 70, 80, 90)
MAX_TRANS = 0.3
PROTOCOLS = ("same", "resampled", "noisy", "partial")
#: Seed-key tags of the random draws of one pair (after seed, sample, theta[, repeat]).
_KEY_SOURCE, _KEY_NOISE, _KEY_VIEW, _KEY_TEMPLATE = 1, 2, 3, 4


class ShapeSurface:
    """Where independent samples of one shape come from, in its template's unit-cube frame: a
    mesh's surface (area-uniform, :func:`pnlk.data.sample_surface`) or the points of a dense
    cloud (random subsets). Read from the file on first use."""

    def __init__(self, path: Path, layout: str):
        self.path, self.layout = Path(path), layout
        self._pts: np.ndarray | None = None
        self._faces: np.ndarray | None = None

    def _load(self) -> None:
        if self._pts is None:
            if self.layout == "off":
                mesh = read_mesh(self.path)
                pts, self._faces = mesh.vertices, mesh.faces
            else:
                pts = read_cloud(self.path)
            # the normalisation ModelNet40 gives the template (pnlk.data.ModelNet40)
            self._pts = Normalization.unit_cube(pts).apply(pts)

    @property
    def points(self) -> np.ndarray:
        """The file's points (mesh vertices or cloud), normalised: (P, 3)."""
        self._load()
        return self._pts

    def sample(self, num_points: int, seed) -> np.ndarray:
        """``num_points`` (M, 3) independent samples of the surface, seeded."""
        self._load()
        if self._faces is not None and len(self._faces):
            return sample_surface(self._pts, self._faces, num_points, seed=seed)
        return resample(self._pts, num_points, seed=seed)


@dataclass
class EvalSample:
    """One shape: ``points`` (N, 3) float64 in the unit cube (the ``same`` protocol's template),
    and ``surface``, to draw independent samples of it from."""

    index: int
    name: str
    class_name: str
    layout: str
    points: np.ndarray
    surface: ShapeSurface | None = None


@dataclass(frozen=True)
class Protocol:
    """How a pair's source is made from the shape (see the module docstring). ``sigma`` and
    ``outliers`` are used by ``noisy``, ``keep`` by ``partial``; unit-cube units."""

    name: str = "same"
    sigma: float = 0.01
    outliers: float = 0.02
    keep: float = 0.7

    def __post_init__(self):
        if self.name not in PROTOCOLS:
            raise InputError(f"protocol must be one of {', '.join(PROTOCOLS)}, got {self.name!r}")
        check_sigma(self.sigma)
        check_fraction(self.outliers, "outlier rate")
        check_fraction(self.keep, "kept fraction (--keep)", low_open=True)

    def describe(self) -> str:
        return {
            "same": "same: the source is the template's own points, moved (the paper's protocol)",
            "resampled": "resampled: template and source are independent samples of the shape's surface",
            "noisy": (f"noisy: independent samples, Gaussian noise sigma = {self.sigma:g} per axis and "
                      f"{100 * self.outliers:g}% outliers in the source's bounding box"),
            "partial": (f"partial: the source is an independent sample of the {100 * self.keep:g}% of "
                        "the surface facing a random viewing direction; the template is the whole shape"),
        }[self.name]

    def settings(self) -> dict:
        """The parameters this protocol uses (for the JSON summary)."""
        return {"same": {}, "resampled": {}, "noisy": {"sigma": self.sigma, "outliers": self.outliers},
                "partial": {"keep": self.keep}}[self.name]


@dataclass
class EvalPair:
    """A template (N, 3), its perturbed source (M, 3) and the ground truth ``T_src_to_tmpl``."""

    sample: EvalSample
    angle: float
    source: np.ndarray
    T_gt: np.ndarray
    template: np.ndarray
    protocol: str = "same"
    repeat: int = 0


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
            samples.append(EvalSample(len(samples), s.path.stem, s.class_name, layout, s.points,
                                      ShapeSurface(s.path, layout)))
            if max_samples is not None and len(samples) >= max_samples:
                return samples
    if not samples:
        raise InputError(f"no ModelNet40 shapes of the {split} classes ({train_half} is the "
                         f"training half) under {mn}")
    return samples


def make_pair(sample: EvalSample, angle: float, seed: int = 0, protocol: Protocol | None = None,
              repeat: int = 0, max_trans: float = MAX_TRANS) -> EvalPair:
    """One pair, seeded by (seed, sample index, theta[, repeat]) alone: a pair made on its own,
    in any order or on another worker, is the same pair."""
    protocol = protocol or Protocol()
    n = sample.points.shape[0]
    tail = [repeat] if repeat else []
    key = [seed, sample.index, int(round(angle * 1000)), *tail]
    if protocol.name == "same":
        tmpl = sample.points if not repeat else resample(_surface(sample).points, n,
                                                         seed=[seed, sample.index, _KEY_TEMPLATE, repeat])
        cloud = tmpl
    else:
        surf = _surface(sample)
        # one template per (sample, repeat), shared by every theta, as in the paper's protocol
        tmpl = surf.sample(n, seed=[seed, sample.index, _KEY_TEMPLATE, *tail])
        if protocol.name == "partial":
            pool = surf.sample(pool_size(n, protocol.keep), seed=[*key, _KEY_SOURCE])
            cloud = partial_view(pool, n, view_direction(np.random.default_rng([*key, _KEY_VIEW])))
        else:
            cloud = surf.sample(n, seed=[*key, _KEY_SOURCE])
        if protocol.name == "noisy":
            rng = np.random.default_rng([*key, _KEY_NOISE])
            cloud = add_outliers(add_noise(cloud, protocol.sigma, rng), protocol.outliers, rng)
    src, T_gt = perturb(cloud, angle, max_trans, seed=key)
    return EvalPair(sample, float(angle), src, T_gt, tmpl, protocol.name, int(repeat))


def _surface(sample: EvalSample) -> ShapeSurface:
    if sample.surface is None:
        raise InputError(f"sample {sample.name}: no surface to draw independent samples from")
    return sample.surface


def make_pairs(samples: list[EvalSample], angles: list[float], seed: int = 0,
               max_trans: float = MAX_TRANS, protocol: Protocol | None = None,
               repeats: int = 1) -> list[EvalPair]:
    """Every (sample, angle, repeat) pair, sample-major; each seeded on its own (:func:`make_pair`)."""
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise InputError(f"repeats must be a positive integer, got {repeats!r}")
    return [make_pair(s, a, seed, protocol, r, max_trans)
            for s in samples for r in range(repeats) for a in angles]
