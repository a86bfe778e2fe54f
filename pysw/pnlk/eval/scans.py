"""Real range scans as evaluation pairs: the Stanford Bunny scans (Stanford Computer Graphics
Laboratory, The Stanford 3D Scanning Repository) registered onto each other, with the poses of
``bun.conf`` as the ground truth (``pnlk eval scans``).

Each ordered pair (source scan, template scan) becomes an :class:`pnlk.eval.EvalPair`, so the
same :class:`pnlk.eval.Runner` registers it with every method. Both clouds are put into the
template's unit cube by one similarity (``Normalization.unit_cube(template)``, as
``pnlk register --normalize`` does), so the motion between them is kept; the runner's errors are
in those units, and :func:`scan_rows_mm` maps each estimate back to metres and adds the
translation error in millimetres. Each scan is resampled to
N points, seeded by (seed, scan, role[, repeat]): the two clouds of a pair are independent
samples of different, partly overlapping views. numpy only.
"""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..data import Normalization, read_bun_conf, read_cloud, resample
from ..data.bunny import bunny_dir
from ..errors import InputError
from ..geometry import invert, registration_errors, rotation_angle_deg
from .pairs import EvalPair, EvalSample

#: The scans used, in order (each needs its file and a bun.conf line).
BUNNY_SCANS = ("bun000.ply", "bun045.ply", "bun090.ply")


@dataclass
class ScanPair:
    """One registration between scans: the pair (in the template's unit cube), that
    normalisation and the ground truth ``T_src_to_tmpl`` in metres."""

    pair: EvalPair
    norm: Normalization
    T_gt_m: np.ndarray

    @property
    def initial_errors(self) -> tuple[float, float]:
        """(rotation [deg], translation [mm]) of the identity: how far apart the scans start."""
        rot, trans = registration_errors(np.eye(4), self.T_gt_m)
        return rot, 1e3 * trans


def scan_pairs(scan_dir: str | os.PathLike | None = None, num_points: int = 1024, seed: int = 0,
               scans: tuple[str, ...] = BUNNY_SCANS, repeats: int = 1) -> list[ScanPair]:
    """Every ordered pair of ``scans`` (source onto template), ``repeats`` samplings each."""
    d = Path(scan_dir) if scan_dir is not None else bunny_dir()
    if not d.is_dir():
        raise InputError(f"bunny scans not found: {d} is not a directory (set --data or PNLK_DATA)")
    if isinstance(num_points, bool) or not isinstance(num_points, int) or num_points < 3:
        raise InputError(f"the number of points must be an integer >= 3, got {num_points!r}")
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise InputError(f"repeats must be a positive integer, got {repeats!r}")
    poses = read_bun_conf(d / "bun.conf")
    missing = [s for s in scans if s not in poses or not (d / s).is_file()]
    if missing:
        raise InputError(f"bunny scans {missing} are missing in {d} (file or bun.conf line)")
    clouds = {s: read_cloud(d / s) for s in scans}
    out = []
    for k, (src_name, tmpl_name) in enumerate(itertools.permutations(scans, 2)):
        i_s, i_t = scans.index(src_name), scans.index(tmpl_name)
        T_gt = invert(poses[tmpl_name]) @ poses[src_name]          # T_src_to_tmpl, metres
        norm = Normalization.unit_cube(clouds[tmpl_name])
        T_n = norm.transform_to_normalized(T_gt)
        for r in range(repeats):
            tail = [r] if r else []
            tmpl = resample(norm.apply(clouds[tmpl_name]), num_points, seed=[seed, i_t, 0, *tail])
            src = resample(norm.apply(clouds[src_name]), num_points, seed=[seed, i_s, 1, i_t, *tail])
            name = f"{Path(src_name).stem}->{Path(tmpl_name).stem}"
            sample = EvalSample(k, name, "bunny", "range scan", tmpl)
            angle = round(rotation_angle_deg(T_gt[:3, :3]), 2)
            out.append(ScanPair(EvalPair(sample, angle, src, T_n, tmpl, "scan", r), norm, T_gt))
    return out


def scan_rows_mm(rows: list[dict], pairs: list[ScanPair]) -> list[dict]:
    """The rows with ``trans_err_mm``: each estimate mapped back to metres
    (``Normalization.transform_to_original``) and its translation error in millimetres."""
    by = {(p.pair.sample.name, p.pair.repeat): p for p in pairs}
    out = []
    for r in rows:
        p = by[(r["sample"], r["repeat"])]
        rot, trans = registration_errors(p.norm.transform_to_original(r["_transform"]), p.T_gt_m)
        out.append({**r, "rot_err_deg": rot, "trans_err_mm": 1e3 * trans})
    return out


__all__ = ["BUNNY_SCANS", "ScanPair", "scan_pairs", "scan_rows_mm"]
