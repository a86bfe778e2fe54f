"""pnlk.registration: the PointNetLK driver and the ICP baselines.

Synthetic shapes and seeded random weights give fast, numpy-only cases for the algorithm itself;
the pretrained model on real data is exercised by tests/test_examples.py.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from pnlk import InputError, PnlkError, backends, random_weights
from pnlk.data import ModelNet40, synthetic_shape
from pnlk.geometry import (
    exp_so3, make_transform, perturb, registration_errors, translation,
)
from pnlk.quant import FixedPoint
from pnlk.registration import PointNetLK, RegistrationResult, icp
from pnlk.registration.lk import PASSES_BEYOND_UPDATES, twist_resolution

WIDTHS = (3, 64, 128, 1024)


@pytest.fixture(scope="module")
def weights():
    return random_weights(WIDTHS, seed=0)


@pytest.fixture(scope="module")
def extractor(weights):
    with backends.create("float", weights) as be:
        yield be


@pytest.fixture(scope="module")
def shape():
    return synthetic_shape("union", 512, seed=1)


@pytest.mark.parametrize("angle", [10.0, 30.0])
def test_lk_converges_on_a_synthetic_shape(extractor, shape, angle):
    src, T_gt = perturb(shape, angle, 0.3, seed=2)
    calls_before = extractor.calls
    r = PointNetLK(extractor).register(shape, src)
    rot, trans = registration_errors(r.transform, T_gt)
    assert isinstance(r, RegistrationResult) and r.method == "pointnetlk-backward"
    assert r.converged and "converged" in r.reason
    assert rot < 1e-3 and trans < 1e-5
    # one extraction for phi(T), six for J, one per pass; the last pass found ||xi|| < xtol
    assert r.extractor_calls == 1 + 6 + r.iterations + 1 == extractor.calls - calls_before
    assert len(r.residuals) == r.iterations + 1 and r.residuals[-1] < 1e-3 * r.residuals[0]
    assert r.time_s == pytest.approx(r.time_features_s + r.time_other_s)
    assert 0 < r.time_features_s <= r.time_s
    np.testing.assert_allclose(r.apply(src), shape, atol=1e-5)


def test_lk_update_sign(extractor, shape):
    """One LK step from a small pure rotation recovers most of it: the update has the right sign."""
    R = exp_so3(np.radians(1.0) * np.array([0.6, 0.0, 0.8]))
    src = shape @ R.T                         # the shape is centred, so centring changes nothing
    T_gt = make_transform(R.T)
    one = PointNetLK(extractor, max_iter=1).register(shape, src)
    rot, _ = registration_errors(one.transform, T_gt)
    assert one.iterations == 1 and not one.converged and "max_iter" in one.reason
    assert rot < 0.1                          # from 1 degree; a wrong sign would give ~2 degrees
    assert one.extractor_calls == 1 + 6 + 1


def test_lk_folds_the_centring_back(extractor, shape):
    """The transform maps the original source onto the original template, far from the origin."""
    tmpl = shape + [3.0, -2.0, 1.0]
    src, T_gt = perturb(tmpl, 20, 0.3, seed=5)
    r = PointNetLK(extractor).register(tmpl, src)
    np.testing.assert_allclose(r.apply(src), tmpl, atol=1e-5)
    np.testing.assert_allclose(r.transform, T_gt, atol=1e-6)
    # without centring the same pair starts 3.7 units off, far outside the linearisation
    off = PointNetLK(extractor, center=False).register(tmpl, src)
    assert np.all(np.isfinite(off.transform))


def test_lk_central_difference(extractor, shape):
    src, T_gt = perturb(shape, 30, 0.3, seed=2)
    r = PointNetLK(extractor, jacobian="central").register(shape, src)
    assert r.method == "pointnetlk-central" and r.converged
    assert r.extractor_calls == 1 + 12 + r.iterations + 1
    assert registration_errors(r.transform, T_gt)[0] < 1e-3


def test_lk_fixed_w32_matches_float(weights, shape):
    src, T_gt = perturb(shape, 30, 0.3, seed=2)
    with backends.create("float", weights) as fb, backends.create("fixed", weights, bits=32) as xb:
        rf = PointNetLK(fb).register(shape, src)
        rx = PointNetLK(xb).register(shape, src)
    assert registration_errors(rx.transform, rf.transform)[0] < 0.1
    assert registration_errors(rx.transform, T_gt)[0] < 0.1


def test_lk_stopping_rules(extractor, shape):
    src, _ = perturb(shape, 30, 0.3, seed=2)
    r = PointNetLK(extractor, max_iter=3).register(shape, src)
    assert r.iterations == 3 and not r.converged and r.extractor_calls == 1 + 6 + 3
    r0 = PointNetLK(extractor, max_iter=0).register(shape, src)
    assert r0.iterations == 0 and r0.extractor_calls == 7
    # with no iterations, the transform is the centring alone: mean of source -> mean of template
    np.testing.assert_allclose(r0.transform, translation(shape.mean(0) - src.mean(0)))
    loose = PointNetLK(extractor, xtol=1e-2).register(shape, src)
    strict = PointNetLK(extractor, xtol=1e-9).register(shape, src)
    assert loose.converged and loose.iterations < strict.iterations


def test_lk_accepts_any_extractor(weights, shape):
    """The driver needs only features(points) -> (K,): later the rtl and pynq backends plug in."""

    class Counting:
        def __init__(self):
            self.net = backends.create("float", weights)
            self.calls = 0

        def features(self, points):
            self.calls += 1
            return self.net.features(points)

    ex = Counting()
    src, T_gt = perturb(shape, 10, 0.1, seed=4)
    r = PointNetLK(ex).register(shape, src)
    assert r.extractor_calls == ex.calls and registration_errors(r.transform, T_gt)[0] < 1e-3
    # a plain function works too
    r2 = PointNetLK(ex.net.features).register(shape, src)
    np.testing.assert_allclose(r2.transform, r.transform, atol=1e-12)
    with pytest.raises(PnlkError, match="non-finite"):
        PointNetLK(lambda p: np.full(8, np.nan)).register(shape, src)
    with pytest.raises(InputError, match="features"):
        PointNetLK(object()).register(shape, src)


def _degenerate_clouds(rng):
    t = rng.uniform(-0.5, 0.5, 256)
    d = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)
    phi = np.linspace(0, 2 * np.pi, 256, endpoint=False)
    return {
        "collinear along x": np.c_[t, 0 * t, 0 * t],
        "collinear, oblique": t[:, None] * d,
        "coincident": np.tile([[0.1, 0.2, 0.3]], (256, 1)),
        "planar": np.c_[rng.uniform(-0.5, 0.5, (256, 2)), np.zeros(256)],
        "planar disc": 0.5 * np.c_[np.cos(phi), np.sin(phi), np.zeros(256)],
    }


def test_degenerate_clouds_give_finite_transforms(extractor, rng, capsys):
    rows = []
    for name, cloud in _degenerate_clouds(rng).items():
        src, T_gt = perturb(cloud, 10, 0.1, seed=3)
        lk = PointNetLK(extractor).register(cloud, src)
        ic = icp(cloud, src, nn="brute")
        for r in (lk, ic):
            assert np.all(np.isfinite(r.transform)), (name, r.method)
            rows.append((name, r.method, r.converged, registration_errors(r.transform, T_gt)[0],
                         r.reason))
            if name.startswith(("collinear", "coincident")):
                # the rotation about the line (or every rotation) is undetermined: say so
                assert not r.converged and "degenerate input" in r.reason, (name, r.reason)
    by = {(n, m): (c, e) for n, m, c, e, _ in rows}
    # A generic planar cloud determines every motion: both methods register it exactly.
    assert by[("planar", "pointnetlk-backward")][0] and by[("planar", "pointnetlk-backward")][1] < 1e-3
    assert by[("planar", "icp-brute")][1] < 1e-6
    # A disc is symmetric about its axis: PointNetLK does not settle and reports that.
    assert not by[("planar disc", "pointnetlk-backward")][0]
    with capsys.disabled():
        print("\ndegenerate clouds (10 deg perturbation):")
        for n, m, c, e, why in rows:
            print(f"  {n:<19} {m:<20} converged={str(c):<5} rot err {e:8.3f} deg  {why[:70]}")


def test_bad_clouds_are_refused(extractor, shape):
    lk = PointNetLK(extractor)
    for bad, msg in ((shape[:2], "at least 3 points"), (np.zeros((0, 3)), "empty"),
                     (np.c_[shape[:, :2]], r"\(N, 3\)")):
        with pytest.raises(InputError, match=msg):
            lk.register(shape, bad)
        with pytest.raises(InputError, match=msg):
            icp(shape, bad)
    nan = shape.copy()
    nan[7, 1] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        lk.register(nan, shape)
    with pytest.raises(InputError, match="non-finite"):
        icp(shape, nan, nn="brute")
    with pytest.raises(InputError, match="jacobian"):
        PointNetLK(extractor, jacobian="forward")
    with pytest.raises(InputError, match="max_iter"):
        icp(shape, shape, max_iter=-1)
    with pytest.raises(InputError, match="correspondence"):
        icp(shape, shape, nn="octree")


@pytest.mark.data
def test_icp_brute_and_kdtree_agree_on_real_data(data_dir):
    pytest.importorskip("scipy.spatial", reason="kd-tree ICP needs scipy")
    sample = ModelNet40(num_points=1024)[0]          # airplane_0003, mesh vertices
    for angle, seed in ((10.0, 0), (30.0, 1)):
        src, T_gt = perturb(sample.points, angle, 0.3, seed=seed)
        brute = icp(sample.points, src, nn="brute", max_iter=50)
        tree = icp(sample.points, src, nn="kdtree", max_iter=50)
        assert brute.method == "icp-brute" and tree.method == "icp-kdtree"
        np.testing.assert_array_equal(brute.transform, tree.transform)
        assert brute.iterations == tree.iterations and brute.residuals == tree.residuals
        assert brute.extractor_calls == 0 and brute.converged == tree.converged
    # at 10 degrees ICP finds the exact alignment of the identical point sets
    src, T_gt = perturb(sample.points, 10, 0.3, seed=0)
    r = icp(sample.points, src, nn="kdtree", max_iter=50)
    assert r.converged and registration_errors(r.transform, T_gt)[0] < 1e-6


def test_registration_runs_with_numpy_alone(tmp_path):
    """pnlk.registration, pnlk.geometry and pnlk.data import and run with torch and scipy blocked."""
    code = textwrap.dedent("""
        import sys

        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("torch", "scipy", "matplotlib"):
                    raise ImportError(f"{name} is blocked in this test")
                return None

        sys.meta_path.insert(0, Block())
        import numpy as np
        from pnlk import backends, random_weights, InputError
        from pnlk.data import synthetic_shape
        from pnlk.geometry import perturb, registration_errors
        from pnlk.registration import PointNetLK, icp

        cloud = synthetic_shape("union", 512, seed=1)
        src, T_gt = perturb(cloud, 10, 0.3, seed=2)
        be = backends.create("float", random_weights((3, 64, 128, 1024), seed=0))
        r = PointNetLK(be).register(cloud, src)
        b = icp(cloud, src, nn="brute")
        try:
            icp(cloud, src, nn="kdtree")
            raise SystemExit("kd-tree ICP ran without scipy")
        except InputError as e:
            assert "scipy" in str(e)
        blocked = [m for m in ("torch", "scipy", "matplotlib") if m in sys.modules]
        assert not blocked, blocked
        print("ok", registration_errors(r.transform, T_gt)[0], registration_errors(b.transform, T_gt)[0])
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    tag, lk_err, icp_err = out.stdout.split()
    assert tag == "ok" and float(lk_err) < 1e-2 and float(icp_err) < 1e-2


# ---------------------------------------------------------------------------------------------
# the format-aware stopping rule and the reused template


def test_stop_rule_defaults_by_format(weights, shape):
    """Fixed point stops where its features stop resolving; float keeps xtol. Both report why."""
    src, T_gt = perturb(shape, 30, 0.3, seed=2)
    with backends.create("fixed", weights, bits=32) as xb, backends.create("float", weights) as fb:
        rx = PointNetLK(xb).register(shape, src)
        full = PointNetLK(xb, stop="xtol").register(shape, src)
        rf = PointNetLK(fb).register(shape, src)
        rf_res = PointNetLK(fb, stop="resolution").register(shape, src)
    assert rf.stop == "xtol" and rf.converged
    assert rx.stop in ("resolution", "predicted", "residual") and rx.converged, rx.reason
    assert full.stop == "max_iter" and not full.converged      # below the noise floor: never xtol
    assert rx.source_calls < full.source_calls == 20
    print(f"\nfixed W=32: stopped by {rx.stop} after {rx.source_calls} passes "
          f"({registration_errors(rx.transform, T_gt)[0]:.2e} deg) vs xtol: {full.source_calls} "
          f"passes ({registration_errors(full.transform, T_gt)[0]:.2e} deg)")
    assert registration_errors(rx.transform, T_gt)[0] < 0.01
    # the float format's resolution is its epsilon: the rule works there too (it stops later)
    assert rf_res.stop in ("resolution", "predicted", "residual") and rf_res.converged
    assert registration_errors(rf_res.transform, T_gt)[0] < 1e-4
    for r in (rx, full, rf, rf_res):
        assert r.source_calls == r.iterations + PASSES_BEYOND_UPDATES[r.stop]
        assert r.extractor_calls == r.template_calls + r.source_calls


def test_resolution_is_one_lsb_through_the_pseudo_inverse(weights, shape):
    """twist_resolution is the exact worst case of one LSB in every feature, per component."""
    with backends.create("fixed", weights, bits=20) as xb:
        lk = PointNetLK(xb)
        st = lk.prepare(shape)
    lsb = FixedPoint(20).lsb
    assert st.lsb == lsb and st.resolution.shape == (6,)
    worst = lsb * np.sign(st.J_pinv)                        # the attaining feature change
    np.testing.assert_allclose(np.abs(np.einsum("ik,ik->i", st.J_pinv, worst)), st.resolution)
    rng = np.random.default_rng(0)
    for _ in range(20):                                     # nothing within one LSB does more
        d = rng.uniform(-lsb, lsb, st.J_pinv.shape[1])
        assert np.all(np.abs(st.J_pinv @ d) <= st.resolution * (1 + 1e-12))
    np.testing.assert_allclose(twist_resolution(st.J_pinv, 2 * lsb), 2 * st.resolution)


def test_residual_rule_keeps_the_better_pose(weights, shape):
    """The residual test: a residual that does not drop after an update below the features'
    resolution ends the loop at the better pose; after a large update (an overshoot, as at large
    angles) it does not. Scripted features against a real template's J, with the resolution
    test switched off, isolate the rule."""
    import dataclasses

    base = PointNetLK(backends.create("float", weights)).prepare(shape)
    st = dataclasses.replace(base, lsb=1.0, resolution=np.zeros(6))
    k = len(st.phi)

    def scripted(offsets):
        it = iter(offsets)
        return lambda pts: st.phi + next(it)

    small = 1e-3 * st.J[:, 0]                   # ||J xi|| = ||small|| << LSB * sqrt(K) = 32
    assert np.linalg.norm(small) < np.sqrt(k)
    r = PointNetLK(scripted([small, 1.01 * small]), stop="resolution", lsb=1.0).register(st, shape)
    assert r.stop == "residual" and r.iterations == 0 and r.source_calls == 2
    np.testing.assert_allclose(r.transform, np.eye(4), atol=1e-12)   # the pose before the update
    assert "kept the pose before" in r.reason
    big = 50.0 * st.J[:, 0]                      # an update the features resolve: keep going
    r = PointNetLK(scripted([big] + [1.01 * big] * 3), stop="resolution", lsb=1.0,
                   max_iter=3).register(st, shape)
    assert r.stop == "max_iter" and r.iterations == 3


def test_template_is_reused(weights, shape):
    """The same template array: its feature and Jacobian are kept, the result is identical."""
    src1, T1 = perturb(shape, 20, 0.2, seed=7)
    src2, T2 = perturb(shape, 25, 0.2, seed=8)
    with backends.create("fixed", weights, bits=32) as xb:
        lk = PointNetLK(xb, jacobian="analytic")
        first = lk.register(shape, src1)
        calls = xb.calls
        second = lk.register(shape.copy(), src2)            # equal bytes: reused
        assert xb.calls - calls == second.source_calls
        fresh = PointNetLK(xb, jacobian="analytic").register(shape, src2)
        state = lk.prepare(shape)                           # explicit, for a session
        third = lk.register(state, src1)
        other = lk.register(shape + 1e-3, src1)             # a changed template: prepared anew
    assert not first.template_reused and first.template_calls == 1
    assert second.template_reused and second.template_calls == 0
    assert second.template_time_s == 0.0 and first.template_time_s > first.template_features_s
    np.testing.assert_array_equal(second.transform, fresh.transform)
    assert third.template_reused and np.array_equal(third.transform, first.transform)
    assert not other.template_reused and other.template_calls == 1
    off = PointNetLK(backends.create("float", weights), reuse_template=False)
    off.register(shape, src1)
    assert not off.register(shape, src1).template_reused


@pytest.mark.data
def test_vase_with_a_resampled_source_registers(data_dir):
    """ModelNet40 vase_0029 (unseen classes), the source an independent sample of the surface:
    the analytic Jacobian registers it in float and on the core's fixed-point format."""
    from pnlk.data import Normalization, read_cloud, resample

    path = data_dir / "modelnet40" / "normal_resampled" / "vase" / "train" / "vase_0029.txt"
    cloud = read_cloud(path)
    cloud = Normalization.unit_cube(cloud).apply(cloud)
    tmpl = resample(cloud, 1024, seed=12)
    src, T_gt = perturb(resample(cloud, 1024, seed=13), 10, 0.3, seed=12)
    out = {}
    for name, kw in (("float", {}), ("fixed", {"bits": 32})):
        with backends.create(name, None, **kw) as be:
            for jac, delta in (("analytic", 1e-2), ("backward", 1e-2), ("backward", 1e-4)):
                r = PointNetLK(be, jacobian=jac, delta=delta).register(tmpl, src)
                out[(name, jac, delta)] = (registration_errors(r.transform, T_gt)[0], r)
    print("\nvase_0029, resampled source, 10 deg: " + "; ".join(
        f"{n} {j} {d:g}: {e:.2f} deg ({r.extractor_calls} calls)" for (n, j, d), (e, r) in out.items()))
    for name in ("float", "fixed"):
        err, r = out[(name, "analytic", 1e-2)]
        assert err < 2.0 and r.template_calls == 1, (name, err)
        # analytic is the small-step limit of the finite differences
        assert abs(err - out[(name, "backward", 1e-4)][0]) < 0.1
