"""pnlk.geometry: SE(3) exp/log, the twist convention, errors and the paper's perturbation."""

from __future__ import annotations

import numpy as np
import pytest

from pnlk import InputError
from pnlk.geometry import (
    exp_se3, exp_so3, hat, invert, log_se3, log_so3, make_transform, perturb,
    random_perturbation, registration_errors, rotation_angle_deg, rotation_error_deg,
    transform_points, vee,
)


def _twists(rng, n=300):
    """Twists with rotation angles spread over (0, pi), including the series regions."""
    angles = np.concatenate([[0.0, 1e-12, 1e-7, 1e-4, 9.9e-3, 1.01e-2, 0.5, 3.0, np.pi - 1e-3],
                             rng.uniform(0, np.pi - 1e-3, n)])
    axes = rng.standard_normal((angles.size, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return np.concatenate([angles[:, None] * axes, rng.normal(0, 1, (angles.size, 3))], axis=1)


def test_exp_log_roundtrip(rng):
    xi = _twists(rng)
    T = exp_se3(xi)
    R = T[:, :3, :3]
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)
    np.testing.assert_allclose(T[:, 3], np.broadcast_to([0, 0, 0, 1.0], (len(xi), 4)))
    np.testing.assert_allclose(log_se3(T), xi, atol=1e-11)
    np.testing.assert_allclose(exp_se3(log_se3(T)), T, atol=1e-12)


def test_rotation_comes_first_in_the_twist():
    # xi = (omega, v): a pure rotation of 90 deg about z, then a pure translation along x
    T = exp_se3([0, 0, np.pi / 2, 0, 0, 0])
    np.testing.assert_allclose(transform_points(T, [[1.0, 0, 0]]), [[0, 1.0, 0]], atol=1e-15)
    np.testing.assert_allclose(exp_se3([0, 0, 0, 0.3, 0, 0])[:3, 3], [0.3, 0, 0])
    # with rotation the translation is V(omega) v, not v: the se(3) exponential, not (R, v)
    T = exp_se3([0, 0, np.pi, 1.0, 0, 0])
    np.testing.assert_allclose(T[:3, 3], [0, 2 / np.pi, 0], atol=1e-15)


def test_exp_so3_matches_the_matrix_exponential(rng):
    expm = pytest.importorskip("scipy.linalg", reason="the reference expm is scipy's").expm

    for w in rng.normal(0, 1.5, (20, 3)):
        np.testing.assert_allclose(exp_so3(w), expm(hat(w)), atol=1e-13)
        xi = np.concatenate([w, rng.normal(size=3)])
        M = np.zeros((4, 4))
        M[:3, :3], M[:3, 3] = hat(w), xi[3:]
        np.testing.assert_allclose(exp_se3(xi), expm(M), atol=1e-12)


def test_log_so3_near_pi_and_hat_vee(rng):
    for axis in ([1.0, 0, 0], [0, 0, 1.0], [1.0, 2.0, -2.0]):
        a = np.array(axis) / np.linalg.norm(axis)
        for theta in (np.pi, np.pi - 1e-9, np.pi - 1e-5):
            w = log_so3(exp_so3(theta * a))
            assert np.linalg.norm(w) == pytest.approx(theta, abs=1e-9)
            np.testing.assert_allclose(exp_so3(w), exp_so3(theta * a), atol=1e-9)
    w = rng.normal(size=3)
    np.testing.assert_allclose(vee(hat(w)), w)
    np.testing.assert_allclose(hat(w) @ [1.0, 2, 3], np.cross(w, [1.0, 2, 3]))


def test_errors_and_inverse(rng):
    R = exp_so3(np.radians(30) * np.array([0, 1.0, 0]))
    assert rotation_error_deg(R, np.eye(3)) == pytest.approx(30.0, abs=1e-12)
    assert rotation_angle_deg(R.T @ R) == pytest.approx(0.0, abs=1e-12)
    T_gt = make_transform(R, [0.1, 0.2, 0.3])
    T_est = make_transform(exp_so3([0, 0, np.radians(2)]) @ R, [0.1, 0.2, 0.35])
    rot, trans = registration_errors(T_est, T_gt)
    assert rot == pytest.approx(2.0, abs=1e-10) and trans == pytest.approx(0.05, abs=1e-14)
    T = exp_se3(_twists(rng, 5)[-1])
    np.testing.assert_allclose(invert(T) @ T, np.eye(4), atol=1e-14)
    pts = rng.normal(size=(10, 3))
    np.testing.assert_allclose(transform_points(invert(T), transform_points(T, pts)), pts, atol=1e-13)


def test_paper_perturbation_is_seeded_and_exact(rng):
    for angle in (0.0, 10.0, 45.0, 90.0, 180.0):
        for seed in range(20):
            T = random_perturbation(angle, 0.3, seed=seed)
            assert rotation_angle_deg(T[:3, :3]) == pytest.approx(angle, abs=1e-9)
            assert np.all(T[:3, 3] >= 0.0) and np.all(T[:3, 3] < 0.3)
    np.testing.assert_array_equal(random_perturbation(30, seed=7), random_perturbation(30, seed=7))
    assert not np.allclose(random_perturbation(30, seed=7), random_perturbation(30, seed=8))
    # the translation is applied after the rotation: source = R template + t
    tmpl = rng.normal(size=(50, 3))
    src, T_src_to_tmpl = perturb(tmpl, 30, 0.3, seed=3)
    T = random_perturbation(30, 0.3, seed=3)
    np.testing.assert_allclose(src, tmpl @ T[:3, :3].T + T[:3, 3])
    np.testing.assert_allclose(transform_points(T_src_to_tmpl, src), tmpl, atol=1e-14)
    # translation elements cover [0, 0.3): their spread over many seeds is that of U[0, 0.3)
    t = np.array([random_perturbation(10, 0.3, seed=s)[:3, 3] for s in range(2000)])
    assert t.min() < 0.01 and 0.29 < t.max() < 0.3 and abs(t.mean() - 0.15) < 0.01


def test_bad_geometry_input():
    with pytest.raises(InputError, match="angle"):
        random_perturbation(190)
    with pytest.raises(InputError, match="max translation"):
        random_perturbation(10, -1)
    with pytest.raises(InputError, match="non-finite"):
        exp_se3([np.nan, 0, 0, 0, 0, 0])
    with pytest.raises(InputError, match="shape"):
        exp_se3([0, 0, 0])
    bad = np.eye(4)
    bad[0, 0] = -1.0  # a reflection
    with pytest.raises(InputError, match="not a rotation"):
        registration_errors(bad, np.eye(4))
