"""Point-to-point ICP (Besl & McKay) with the SVD (Kabsch) update: the paper's baseline.

Correspondences come from a brute-force O(N^2) nearest-neighbour search (numpy, as in the paper's
baseline) or from a kd-tree (scipy's cKDTree, imported only when asked for). Both searches find
the same neighbours, so both give the same result.
"""

from __future__ import annotations

import time

import numpy as np

from ..cloud import as_cloud
from ..errors import InputError
from ..geometry import as_transform, log_se3, make_transform
from .degenerate import degeneracy
from .result import DEFAULT_MAX_ITER, RegistrationResult

NN_METHODS = ("brute", "kdtree")
# Brute-force search: difference blocks of at most this many elements (c x N x 3 float64).
_BLOCK = 1 << 21


class _BruteNN:
    """Exact nearest neighbours by comparing every pair, in blocks of source points."""

    def __init__(self, template: np.ndarray):
        self.tmpl = template

    def query(self, pts: np.ndarray) -> np.ndarray:
        n = self.tmpl.shape[0]
        chunk = max(1, _BLOCK // (3 * n))
        idx = np.empty(pts.shape[0], dtype=np.int64)
        for a in range(0, pts.shape[0], chunk):
            diff = pts[a:a + chunk, None, :] - self.tmpl[None, :, :]
            idx[a:a + chunk] = np.argmin(np.einsum("ijk,ijk->ij", diff, diff), axis=1)
        return idx


class _KDTreeNN:
    def __init__(self, template: np.ndarray):
        try:
            from scipy.spatial import cKDTree
        except ImportError:
            raise InputError("kd-tree ICP needs scipy (pip install 'pnlk[eval]'); "
                             "use the brute-force search (nn='brute') without it") from None
        self.tree = cKDTree(template)

    def query(self, pts: np.ndarray) -> np.ndarray:
        return np.asarray(self.tree.query(pts, k=1)[1], dtype=np.int64)


def kabsch(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, int]:
    """Least-squares rigid (4, 4) ``T`` with ``T src ~ dst`` for paired points (N, 3), and the
    rank of their cross-covariance (below 2: the rotation about a line is undetermined)."""
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    H = (src - mu_s).T @ (dst - mu_d)
    U, sig, Vt = np.linalg.svd(H)
    d = 1.0 if np.linalg.det(Vt.T @ U.T) >= 0 else -1.0   # keep a rotation, never a reflection
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    rank = int(np.count_nonzero(sig > 1e-9 * sig[0])) if sig[0] > 0 else 0
    return make_transform(R, mu_d - R @ mu_s), rank


def icp(template, source, nn: str = "kdtree", max_iter: int = DEFAULT_MAX_ITER,
        xtol: float = 1e-7, init=None) -> RegistrationResult:
    """Align ``source`` (M, 3) onto ``template`` (N, 3) by point-to-point ICP.

    Each pass matches every transformed source point to its nearest template point (``nn``:
    ``"brute"`` or ``"kdtree"``), solves the rigid update by SVD and composes it. It stops after
    ``max_iter`` updates or when the update's twist norm falls below ``xtol``. ``init``: an
    initial (4, 4) ``T_src_to_tmpl`` (default identity). The result's ``residuals`` are the RMS
    nearest-neighbour distances before each update.
    """
    t_start = time.perf_counter()
    if nn not in NN_METHODS:
        raise InputError(f"ICP correspondence search must be one of {NN_METHODS}, got {nn!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
        raise InputError(f"max_iter must be a non-negative integer, got {max_iter!r}")
    if not (isinstance(xtol, (int, float, np.floating)) and np.isfinite(xtol) and xtol >= 0):
        raise InputError(f"xtol must be a finite number >= 0, got {xtol!r}")
    tmpl = as_cloud(template, "template", min_points=3)
    src = as_cloud(source, "source", min_points=3)
    g = np.eye(4) if init is None else as_transform(init, "init").copy()
    search = (_BruteNN if nn == "brute" else _KDTreeNN)(tmpl)

    residuals: list[float] = []
    iterations = 0
    converged = False
    degenerate = False
    step = float("nan")
    for _ in range(int(max_iter)):
        moved = src @ g[:3, :3].T + g[:3, 3]
        matched = tmpl[search.query(moved)]
        residuals.append(float(np.sqrt(np.mean(np.sum((moved - matched) ** 2, axis=1)))))
        delta, rank = kabsch(moved, matched)
        degenerate |= rank < 2
        step = float(np.linalg.norm(log_se3(delta)))
        if step < xtol:
            converged = True
            break
        g = delta @ g
        iterations += 1
    cloud_issue = degeneracy(tmpl, "template") or degeneracy(src, "source")
    stop = "xtol" if converged else "max_iter"
    if cloud_issue:
        converged = False
        reason = f"degenerate input: {cloud_issue}"
    elif degenerate:
        converged = False
        reason = ("degenerate correspondences: the matched points are collinear or coincide, so "
                  "the rotation about their line is undetermined")
    elif converged:
        reason = f"converged: ||xi|| = {step:.3g} < xtol = {xtol:g}"
    else:
        reason = f"reached max_iter = {max_iter} (last ||xi|| = {step:.3g})"
    total = time.perf_counter() - t_start
    return RegistrationResult(
        transform=g, iterations=iterations, converged=converged, reason=reason,
        method=f"icp-{nn}", extractor_calls=0, time_s=total, time_features_s=0.0,
        time_other_s=total, residuals=residuals, stop=stop,
    )
