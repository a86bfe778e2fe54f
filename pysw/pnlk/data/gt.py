"""Ground-truth files (``SOURCE.gt.json``) written by ``pnlk perturb`` and read by ``pnlk register --gt``.

::

    {"format": "pnlk-gt-1",
     "transform": [[...4x4...]],          # T_src_to_tmpl: maps the source back onto the template
     "twist": [wx, wy, wz, vx, vy, vz],   # log of "transform", rotation first (pnlk.geometry)
     ...}                                 # the perturbation's parameters, for the record
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..geometry import as_transform, log_se3

GT_FORMAT = "pnlk-gt-1"


def gt_path_for(source: str | os.PathLike) -> Path:
    """``SOURCE.gt.json`` beside ``SOURCE.npy``."""
    p = Path(source)
    return p.with_name(p.stem + ".gt.json")


def write_ground_truth(path: str | os.PathLike, T_src_to_tmpl, **record) -> Path:
    """Write a ground-truth file: the (4, 4) transform, its twist and the ``record`` fields."""
    T = as_transform(T_src_to_tmpl, "ground truth")
    doc = {"format": GT_FORMAT, "transform": T.tolist(), "twist": log_se3(T).tolist(),
           "twist_convention": "xi = (omega, v): rotation first; transform = exp(xi)"}
    doc.update(record)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(doc, indent=2) + "\n")
    return p


def read_ground_truth(path: str | os.PathLike) -> np.ndarray:
    """The (4, 4) ``T_src_to_tmpl`` of a ground-truth file (or of any JSON with a 4x4 ``transform``)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"ground-truth file not found: {p}")
    try:
        doc = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"{p.name}: not a JSON ground-truth file ({e})") from None
    if not isinstance(doc, dict) or "transform" not in doc:
        raise InputError(f"{p.name}: expected a JSON object with a 4x4 'transform'")
    try:
        T = np.array(doc["transform"], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{p.name}: 'transform' is not a 4x4 array of numbers") from None
    return as_transform(T, f"{p.name}: transform")
