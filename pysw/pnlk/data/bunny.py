"""The Stanford Bunny range scans (Stanford Computer Graphics Laboratory, 3D Scanning Repository).

``bun.conf`` gives each scan's pose as ``bmesh <file> tx ty tz qx qy qz qw``. With R built from
the unit quaternion (Hamilton convention, w last), a scan point p maps into the common frame as
``R^T p + t``; :func:`read_bun_conf` returns that map as a 4x4 ``T_scan_to_common``. (Checked
against the data: bun045 lands on bun000 with a median nearest-neighbour distance of about
0.3 mm; the test suite verifies it.) numpy only.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .. import paths
from ..errors import InputError
from ..geometry import invert


def quaternion_to_matrix(q) -> np.ndarray:
    """The (3, 3) rotation of a quaternion (qx, qy, qz, qw) (Hamilton, w last; normalised here)."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q)
    if q.shape != (4,) or not np.isfinite(n) or n < 1e-12:
        raise InputError(f"quaternion: expected 4 finite numbers, not all zero, got {q}")
    x, y, z, w = q / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def bunny_dir() -> Path:
    """``<PNLK_DATA>/bunny/data``: the range scans and bun.conf."""
    return paths.data_dir() / "bunny" / "data"


def read_bun_conf(path: str | os.PathLike | None = None) -> dict[str, np.ndarray]:
    """Scan name -> ``T_scan_to_common`` (4, 4), from a Stanford ``.conf`` file."""
    p = Path(path) if path is not None else bunny_dir() / "bun.conf"
    if not p.is_file():
        raise InputError(f"bunny pose file not found: {p}")
    poses: dict[str, np.ndarray] = {}
    for i, line in enumerate(p.read_text().splitlines(), start=1):
        tok = line.split()
        if not tok or tok[0] != "bmesh":
            continue  # 'camera' and blank lines
        if len(tok) != 9:
            raise InputError(f"{p.name}, line {i}: expected 'bmesh FILE tx ty tz qx qy qz qw'")
        try:
            vals = np.array([float(t) for t in tok[2:]])
        except ValueError:
            raise InputError(f"{p.name}, line {i}: a pose value is not a number") from None
        R = quaternion_to_matrix(vals[3:])
        T = np.eye(4)
        T[:3, :3] = R.T
        T[:3, 3] = vals[:3]
        poses[tok[1]] = T
    if not poses:
        raise InputError(f"{p.name}: no 'bmesh' lines")
    return poses


def bunny_ground_truth(source: str = "bun045.ply", template: str = "bun000.ply",
                       conf: str | os.PathLike | None = None) -> np.ndarray:
    """``T_src_to_tmpl`` (4, 4): maps points of scan ``source`` onto scan ``template``."""
    poses = read_bun_conf(conf)
    for name in (source, template):
        if name not in poses:
            raise InputError(f"scan {name!r} is not in bun.conf (it has {sorted(poses)})")
    return invert(poses[template]) @ poses[source]
