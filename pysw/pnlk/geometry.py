"""Rigid motions: SE(3) exp/log, transforming points, registration errors and the paper's perturbation.

**Twist convention.** A twist is ``xi = (omega, v)`` of shape (6,): the first three elements
``omega`` are the rotation (axis times angle, radians), the last three ``v`` the translational
part, as in PointNetLK. ``exp_se3(xi)`` is the exponential map of the Lie algebra se(3), so
``exp_se3((omega, v))`` has rotation ``exp_so3(omega)`` and translation ``V(omega) @ v`` (equal
to ``v`` only when ``omega = 0``). Everything else in pnlk uses this convention.

Transforms are 4x4 homogeneous matrices acting on column vectors, ``p' = R @ p + t``, and are
named after the frames they map between, e.g. ``T_src_to_tmpl``. numpy only.
"""

from __future__ import annotations

import numpy as np

from .cloud import as_cloud
from .errors import InputError

# Below this angle (radians) the closed forms lose precision (t - sin t cancels) and Taylor
# series with terms up to t^4 take over; their truncation error there is below 1e-16.
_SMALL = 1e-2


def _vec(x, shape_tail: tuple[int, ...], name: str) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected numbers") from None
    if a.shape[a.ndim - len(shape_tail):] != shape_tail:
        raise InputError(f"{name}: expected shape (..., {', '.join(map(str, shape_tail))}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name}: has non-finite values")
    return a


def as_transform(T, name: str = "transform") -> np.ndarray:
    """Check a rigid 4x4 transform: returns it as a (4, 4) float64 array, or raises InputError."""
    a = _vec(T, (4, 4), name)
    if a.shape != (4, 4):
        raise InputError(f"{name}: expected a single (4, 4) transform, got {a.shape}")
    if not np.allclose(a[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise InputError(f"{name}: the last row of a rigid transform must be [0, 0, 0, 1]")
    R = a[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise InputError(f"{name}: the upper-left 3x3 block is not a rotation matrix")
    return a


def hat(omega) -> np.ndarray:
    """Skew matrix: (..., 3) -> (..., 3, 3) with ``hat(w) @ p == cross(w, p)``."""
    w = np.asarray(omega, dtype=np.float64)
    z = np.zeros(w.shape[:-1])
    return np.stack([
        np.stack([z, -w[..., 2], w[..., 1]], axis=-1),
        np.stack([w[..., 2], z, -w[..., 0]], axis=-1),
        np.stack([-w[..., 1], w[..., 0], z], axis=-1),
    ], axis=-2)


def vee(W) -> np.ndarray:
    """Inverse of :func:`hat` on the skew part: (..., 3, 3) -> (..., 3)."""
    W = np.asarray(W, dtype=np.float64)
    return 0.5 * np.stack([W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0],
                           W[..., 1, 0] - W[..., 0, 1]], axis=-1)


def _exp_coeffs(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A = sin t / t, B = (1 - cos t) / t^2, C = (t - sin t) / t^3, with series near 0."""
    t2 = theta * theta
    small = theta < _SMALL
    safe = np.where(small, 1.0, theta)
    t4 = t2 * t2
    A = np.where(small, 1.0 - t2 / 6.0 + t4 / 120.0, np.sin(safe) / safe)
    # 1 - cos t = 2 sin^2(t/2) without the cancellation
    half = np.sin(safe / 2.0) / (safe / 2.0)
    B = np.where(small, 0.5 - t2 / 24.0 + t4 / 720.0, 0.5 * half * half)
    C = np.where(small, 1.0 / 6.0 - t2 / 120.0 + t4 / 5040.0, (safe - np.sin(safe)) / (safe ** 3))
    return A, B, C


def exp_so3(omega) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3) (Rodrigues' formula)."""
    w = _vec(omega, (3,), "omega")
    theta = np.linalg.norm(w, axis=-1)
    A, B, _ = _exp_coeffs(theta)
    K = hat(w)
    return np.eye(3) + A[..., None, None] * K + B[..., None, None] * (K @ K)


def log_so3(R) -> np.ndarray:
    """Rotation vectors (..., 3), angle in [0, pi], of rotation matrices (..., 3, 3)."""
    R = _vec(R, (3, 3), "R")
    cos_t = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    s = vee(R)                                   # sin(theta) * axis
    sin_t = np.linalg.norm(s, axis=-1)
    theta = np.arctan2(sin_t, cos_t)
    small = theta < _SMALL
    t2 = theta * theta
    factor = np.where(small, 1.0 + t2 / 6.0 + 7.0 * t2 * t2 / 360.0,
                      theta / np.where(small, 1.0, np.sin(theta)))
    out = factor[..., None] * s
    # Near pi, sin(theta) vanishes and s carries no axis: read it from the symmetric part
    # R + I = 2 (1 - ...) a a^T, taking the largest column and fixing its sign with s.
    near_pi = theta > np.pi - 1e-3
    if np.any(near_pi):
        Rn = R[near_pi]
        M = (Rn + np.swapaxes(Rn, -1, -2)) / 2.0 - cos_t[near_pi][..., None, None] * np.eye(3)
        idx = np.argmax(np.diagonal(M, axis1=-2, axis2=-1), axis=-1)
        col = np.take_along_axis(M, idx[..., None, None].repeat(3, axis=-2), axis=-1)[..., 0]
        axis = col / np.linalg.norm(col, axis=-1, keepdims=True)
        sign = np.where(np.sum(axis * s[near_pi], axis=-1) < 0, -1.0, 1.0)
        out[near_pi] = (sign * theta[near_pi])[..., None] * axis
    return out


def exp_se3(xi) -> np.ndarray:
    """Rigid transforms (..., 4, 4) of twists xi = (omega, v) of shape (..., 6)."""
    xi = _vec(xi, (6,), "twist")
    w, v = xi[..., :3], xi[..., 3:]
    theta = np.linalg.norm(w, axis=-1)
    A, B, C = _exp_coeffs(theta)
    K = hat(w)
    K2 = K @ K
    eye = np.eye(3)
    R = eye + A[..., None, None] * K + B[..., None, None] * K2
    V = eye + B[..., None, None] * K + C[..., None, None] * K2
    T = np.zeros(xi.shape[:-1] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = np.einsum("...ij,...j->...i", V, v)
    T[..., 3, 3] = 1.0
    return T


def log_se3(T) -> np.ndarray:
    """Twists (..., 6) = (omega, v) of rigid transforms (..., 4, 4); inverse of :func:`exp_se3`."""
    T = _vec(T, (4, 4), "transform")
    w = log_so3(T[..., :3, :3])
    theta = np.linalg.norm(w, axis=-1)
    K = hat(w)
    # V^-1 = I - K/2 + D K^2 with D = (1 - A / (2B)) / theta^2, by its series near 0.
    small = theta < _SMALL
    safe = np.where(small, 1.0, theta)
    t2 = theta * theta
    # A / (2B) = (t/2) cot(t/2)
    D = np.where(small, 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0,
                 (1.0 - (safe / 2.0) / np.tan(safe / 2.0)) / (safe * safe))
    Vinv = np.eye(3) - 0.5 * K + D[..., None, None] * (K @ K)
    v = np.einsum("...ij,...j->...i", Vinv, T[..., :3, 3])
    return np.concatenate([w, v], axis=-1)


def make_transform(R=None, t=None) -> np.ndarray:
    """The (4, 4) transform p -> R p + t from a (3, 3) rotation and a (3,) translation."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = _vec(R, (3, 3), "R")
    if t is not None:
        T[:3, 3] = _vec(t, (3,), "t")
    return T


def translation(t) -> np.ndarray:
    """The (4, 4) pure translation by t (3,)."""
    return make_transform(t=t)


def invert(T) -> np.ndarray:
    """Inverse of a rigid (4, 4) transform: (R, t) -> (R^T, -R^T t)."""
    T = _vec(T, (4, 4), "transform")
    R, t = T[:3, :3], T[:3, 3]
    return make_transform(R.T, -R.T @ t)


def transform_points(T, points) -> np.ndarray:
    """Apply a (4, 4) transform to points (N, 3): returns ``points @ R.T + t`` (N, 3)."""
    T = _vec(T, (4, 4), "transform")
    p = as_cloud(points, "points")
    return p @ T[:3, :3].T + T[:3, 3]


def rotation_angle_deg(R) -> float:
    """The rotation angle of a (3, 3) rotation matrix, in degrees, in [0, 180]."""
    return float(np.degrees(np.linalg.norm(log_so3(R))))


def rotation_error_deg(R_est, R_gt) -> float:
    """Angle (degrees) of ``R_est @ R_gt.T``: 0 when the rotations agree."""
    R_est = _vec(R_est, (3, 3), "R_est")
    R_gt = _vec(R_gt, (3, 3), "R_gt")
    return rotation_angle_deg(R_est @ R_gt.T)


def translation_error(t_est, t_gt) -> float:
    """``||t_est - t_gt||`` in the clouds' units."""
    return float(np.linalg.norm(_vec(t_est, (3,), "t_est") - _vec(t_gt, (3,), "t_gt")))


def registration_errors(T_est, T_gt) -> tuple[float, float]:
    """(rotation error in degrees, translation error) between two (4, 4) transforms."""
    T_est = as_transform(T_est, "estimated transform")
    T_gt = as_transform(T_gt, "ground-truth transform")
    return (rotation_error_deg(T_est[:3, :3], T_gt[:3, :3]),
            translation_error(T_est[:3, 3], T_gt[:3, 3]))


def random_axis(rng: np.random.Generator) -> np.ndarray:
    """A unit vector (3,) uniformly distributed on the sphere."""
    while True:
        a = rng.standard_normal(3)
        n = np.linalg.norm(a)
        if n > 1e-8:
            return a / n


def random_perturbation(angle_deg: float, max_trans: float = 0.3, seed: int | None = 0) -> np.ndarray:
    """The paper's perturbation, as a (4, 4) ``T_tmpl_to_src``.

    Rotate about a uniformly random axis by exactly ``angle_deg``, then translate by a vector
    whose elements are each drawn from U[0, max_trans). Seeded: the same seed gives the same
    transform.
    """
    try:
        angle = float(angle_deg)
        max_t = float(max_trans)
    except (TypeError, ValueError):
        raise InputError("the perturbation angle and max translation must be numbers") from None
    if not (np.isfinite(angle) and 0.0 <= angle <= 180.0):
        raise InputError(f"perturbation angle must be in [0, 180] degrees, got {angle_deg}")
    if not (np.isfinite(max_t) and max_t >= 0.0):
        raise InputError(f"max translation must be >= 0, got {max_trans}")
    rng = np.random.default_rng(seed)
    axis = random_axis(rng)
    t = rng.uniform(0.0, max_t, 3) if max_t > 0 else np.zeros(3)
    return make_transform(exp_so3(np.radians(angle) * axis), t)


def perturb(points, angle_deg: float, max_trans: float = 0.3,
            seed: int | None = 0) -> tuple[np.ndarray, np.ndarray]:
    """Perturb a template cloud (N, 3) by :func:`random_perturbation`.

    Returns ``(source (N, 3), T_src_to_tmpl (4, 4))``: the ground truth that maps the source back
    onto the template.
    """
    tmpl = as_cloud(points, "template")
    T_tmpl_to_src = random_perturbation(angle_deg, max_trans, seed)
    return transform_points(T_tmpl_to_src, tmpl), invert(T_tmpl_to_src)


__all__ = [
    "as_transform",
    "exp_se3",
    "exp_so3",
    "hat",
    "invert",
    "log_se3",
    "log_so3",
    "make_transform",
    "perturb",
    "random_axis",
    "random_perturbation",
    "registration_errors",
    "rotation_angle_deg",
    "rotation_error_deg",
    "transform_points",
    "translation",
    "translation_error",
    "vee",
]
