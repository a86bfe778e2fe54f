"""The PointNetLK driver (Aoki et al., CVPR 2019): inverse-compositional Lucas-Kanade on PointNet
global features. numpy only; the feature extractor is any pnlk backend (float, torch, fixed, rtl,
pynq) or any object with ``features(points (N, 3)) -> (K,)``.
"""

from __future__ import annotations

import time

import numpy as np

from ..cloud import as_cloud
from ..errors import InputError, PnlkError
from ..geometry import exp_se3, translation
from .degenerate import degeneracy
from .result import DEFAULT_MAX_ITER, RegistrationResult

JACOBIANS = ("backward", "central")


class _CountingExtractor:
    """Calls the extractor, counts the calls and times them (the paper's feature share)."""

    def __init__(self, extractor):
        fn = getattr(extractor, "features", None)
        if fn is None:
            if not callable(extractor):
                raise InputError("the extractor must have features(points) -> (K,) (a pnlk backend)")
            fn = extractor
        self._fn = fn
        self.calls = 0
        self.time_s = 0.0
        self.dim: int | None = None

    def __call__(self, points: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        try:
            phi = np.asarray(self._fn(points), dtype=np.float64)
        finally:
            self.calls += 1
            self.time_s += time.perf_counter() - t0
        if phi.ndim != 1 or (self.dim is not None and phi.shape[0] != self.dim):
            raise PnlkError(f"the feature extractor returned shape {phi.shape}, expected "
                            f"({self.dim if self.dim is not None else 'K'},)")
        if not np.all(np.isfinite(phi)):
            raise PnlkError("the feature extractor returned non-finite values")
        self.dim = phi.shape[0]
        return phi


class PointNetLK:
    """Register a source cloud onto a template by matching PointNet global features.

    Parameters
    ----------
    extractor
        A backend from :func:`pnlk.backends.create` (or anything with ``features``).
    max_iter
        Most LK updates (default 20, as the paper's driver).
    xtol
        Stop when ``||xi|| < xtol``: the update (a twist, rotation first) is negligible.
    delta
        Finite-difference step of the Jacobian, in radians and template units (default 1e-2).
    jacobian
        ``"backward"`` (6 perturbed templates, the reference PointNetLK) or ``"central"``
        (12, as in the authors' later PointLKCore).
    center
        Subtract each cloud's mean before registering, as the reference does; the centring is
        folded back into the returned transform.
    rank_rtol
        Singular values of J below ``rank_rtol * max`` count as zero: those directions are left
        out of the pseudo-inverse, and the result says J was rank-deficient.

    A template or source whose points coincide or lie on one line does not determine every
    rigid motion. The driver still aligns what is determined and returns a finite transform,
    but reports ``converged=False`` with the reason. (Finite differences do not always make
    J exactly rank-deficient for a line, so the clouds' principal extents are checked too.)

    The algorithm (inverse compositional). With the centred template T and source S:

    1. phi_T = phi(T); for each basis twist e_i, ``J_i = (phi(exp(-delta e_i) T) - phi_T) / delta``
       (backward) or ``(phi(exp(-delta e_i) T) - phi(exp(+delta e_i) T)) / (2 delta)`` (central).
       J is (K, 6); its pseudo-inverse J+ (6, K) is taken once, by SVD.
    2. Repeat: ``xi = J+ (phi(g S) - phi_T)``; stop if ``||xi|| < xtol``; else ``g <- exp(xi) g``.

    phi(g S) ~ phi(exp(-xi*) T) ~ phi_T + J xi* when exp(xi*) g S = T, so each step solves for
    the remaining motion. Extractor calls: 1 + 6 (or 12) + one per iteration checked.
    """

    def __init__(self, extractor, max_iter: int = DEFAULT_MAX_ITER, xtol: float = 1e-7,
                 delta: float = 1e-2, jacobian: str = "backward", center: bool = True,
                 rank_rtol: float = 1e-6):
        if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
            raise InputError(f"max_iter must be a non-negative integer, got {max_iter!r}")
        for nm, v in (("xtol", xtol), ("delta", delta), ("rank_rtol", rank_rtol)):
            if not (isinstance(v, (int, float, np.floating)) and np.isfinite(v) and v >= 0):
                raise InputError(f"{nm} must be a finite number >= 0, got {v!r}")
        if not delta > 0:
            raise InputError(f"delta must be > 0, got {delta!r}")
        if jacobian not in JACOBIANS:
            raise InputError(f"jacobian must be one of {JACOBIANS}, got {jacobian!r}")
        self.extractor = extractor
        self.max_iter = int(max_iter)
        self.xtol = float(xtol)
        self.delta = float(delta)
        self.jacobian = jacobian
        self.center = bool(center)
        self.rank_rtol = float(rank_rtol)
        #: after register(): J (K, 6) and its singular values (6,), for inspection
        self.last_jacobian: np.ndarray | None = None
        self.last_singular_values: np.ndarray | None = None

    def register(self, template, source) -> RegistrationResult:
        """Align ``source`` (M, 3) onto ``template`` (N, 3); returns ``T_src_to_tmpl`` and stats."""
        t_start = time.perf_counter()
        tmpl = as_cloud(template, "template", min_points=3)
        src = as_cloud(source, "source", min_points=3)
        phi = _CountingExtractor(self.extractor)

        m_tmpl = tmpl.mean(axis=0) if self.center else np.zeros(3)
        m_src = src.mean(axis=0) if self.center else np.zeros(3)
        q_tmpl = tmpl - m_tmpl
        q_src = src - m_src

        phi_t = phi(q_tmpl)
        J = self._jacobian(phi, q_tmpl, phi_t)
        U, s, Vt = np.linalg.svd(J, full_matrices=False)
        self.last_jacobian, self.last_singular_values = J, s
        rank = int(np.count_nonzero(s > self.rank_rtol * s[0])) if s[0] > 0 else 0
        J_pinv = (Vt[:rank].T / s[:rank]) @ U[:, :rank].T          # (6, K), once

        g = np.eye(4)          # maps the centred source onto the centred template
        residuals: list[float] = []
        iterations = 0
        converged = False
        step = float("nan")
        if rank > 0:
            # As the reference: each pass extracts phi(g S) once; no extraction follows the
            # last update, so a run that hits max_iter makes exactly 1 + 6 + max_iter calls.
            for _ in range(self.max_iter):
                r = phi(q_src @ g[:3, :3].T + g[:3, 3]) - phi_t
                residuals.append(float(np.linalg.norm(r)))
                xi = J_pinv @ r
                step = float(np.linalg.norm(xi))
                if step < self.xtol:
                    converged = True
                    break
                g = exp_se3(xi) @ g
                iterations += 1
        degenerate = degeneracy(tmpl, "template") or degeneracy(src, "source")
        if degenerate:
            converged = False
            reason = f"degenerate input: {degenerate}"
        elif rank < 6:
            converged = False
            reason = (f"J is rank-deficient (rank {rank} of 6, singular values "
                      f"{np.array2string(s, precision=3)}): the template does not determine every "
                      "rigid motion (collinear, planar-symmetric or coincident points?)")
        elif converged:
            reason = f"converged: ||xi|| = {step:.3g} < xtol = {self.xtol:g}"
        else:
            reason = f"reached max_iter = {self.max_iter} (last ||xi|| = {step:.3g})"

        T = translation(m_tmpl) @ g @ translation(-m_src)
        total = time.perf_counter() - t_start
        return RegistrationResult(
            transform=T, iterations=iterations, converged=converged, reason=reason,
            method=f"pointnetlk-{self.jacobian}", extractor_calls=phi.calls, time_s=total,
            time_features_s=phi.time_s, time_other_s=total - phi.time_s, residuals=residuals,
        )

    def _jacobian(self, phi, q_tmpl: np.ndarray, phi_t: np.ndarray) -> np.ndarray:
        """(K, 6) derivative of phi(exp(-x) T) at x = 0, by finite differences."""
        d = self.delta
        minus = exp_se3(-d * np.eye(6))                          # (6, 4, 4)
        f_minus = np.stack([phi(q_tmpl @ D[:3, :3].T + D[:3, 3]) for D in minus], axis=1)
        if self.jacobian == "backward":
            return (f_minus - phi_t[:, None]) / d
        plus = exp_se3(d * np.eye(6))
        f_plus = np.stack([phi(q_tmpl @ D[:3, :3].T + D[:3, 3]) for D in plus], axis=1)
        return (f_minus - f_plus) / (2.0 * d)


def pointnetlk(template, source, extractor, **options) -> RegistrationResult:
    """One-shot :class:`PointNetLK` registration; ``options`` are its parameters."""
    return PointNetLK(extractor, **options).register(template, source)
