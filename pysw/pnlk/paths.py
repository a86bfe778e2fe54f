"""Where pnlk finds the source tree, the shared datasets and its build cache.

* ``PNLK_DATA``: the datasets (default ``../shared/data`` beside the checkout).
* ``PNLK_MODELS``: pretrained checkpoints (default ``../shared/models``).
* ``PNLK_BUILD``: simulator builds, cached per configuration (default ``<checkout>/build``).
"""

from __future__ import annotations

import os
from pathlib import Path


def repo_root() -> Path:
    """The checkout holding rtl/, sim/, hls/ (pnlk is installed editable from it)."""
    return Path(__file__).resolve().parents[2]


def data_dir() -> Path:
    return Path(os.environ.get("PNLK_DATA", repo_root().parent / "shared" / "data")).resolve()


def models_dir() -> Path:
    return Path(os.environ.get("PNLK_MODELS", repo_root().parent / "shared" / "models")).resolve()


def build_dir() -> Path:
    return Path(os.environ.get("PNLK_BUILD", repo_root() / "build")).resolve()


def pretrained_checkpoint() -> Path:
    """The PointNetLK_Revisited ModelNet40 checkpoint (3-64-128-1024)."""
    return models_dir() / "pointnetlk_revisited_modelnet40.pth"
