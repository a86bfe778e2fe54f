"""The PointNet in torch and numpy, BatchNorm folding, the weights file and checkpoint import."""

from __future__ import annotations

import numpy as np
import pytest

from pnlk import WeightsError, random_weights
from pnlk.model import LayerParams, Weights, forward_float, forward_folded, load_weights

torch = pytest.importorskip("torch")

from pnlk.model import PointNet  # noqa: E402  (needs torch)
from pnlk.model.checkpoint import weights_from_state_dict  # noqa: E402


@pytest.mark.parametrize("widths", [(3, 64, 64, 64, 128, 1024), (3, 64, 128, 1024)])
def test_numpy_matches_torch_eval(widths, rng):
    w = random_weights(widths, seed=2)
    net = PointNet.from_weights(w, dtype=torch.float64)
    pts = rng.uniform(-1, 1, (700, 3))
    with torch.no_grad():
        ref = net(torch.as_tensor(pts)).numpy()
        ref32 = PointNet.from_weights(w)(torch.as_tensor(pts, dtype=torch.float32)).double().numpy()
    got = forward_float(w, pts)
    np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(forward_folded(w.fold(), pts), ref, rtol=1e-5, atol=1e-12)
    # the float32 network (the torch backend) agrees to float32 precision relative to the feature
    assert np.abs(got - ref32).max() <= 1e-5 * np.abs(got).max()


def test_default_widths_and_structure():
    net = PointNet()
    assert net.widths == (3, 64, 64, 64, 128, 1024)
    assert len(net.fcs) == len(net.bns) == 5


def test_torch_roundtrip_and_batched_forward(rng):
    w = random_weights((3, 8, 16), seed=4)
    net = PointNet.from_weights(w, dtype=torch.float64)
    w2 = net.to_weights()
    pts = rng.uniform(-1, 1, (2, 50, 3))
    with torch.no_grad():
        batched = net(torch.as_tensor(pts)).numpy()
    for b in range(2):
        np.testing.assert_allclose(batched[b], forward_float(w2, pts[b]), rtol=1e-12)


def test_fold_formula_exact(rng):
    w = random_weights((3, 5), seed=9)
    p = w.layers[0]
    s = p.bn_weight / np.sqrt(p.bn_var + w.bn_eps)
    f = w.fold()
    np.testing.assert_array_equal(f.weights[0], s[:, None] * p.weight)
    np.testing.assert_array_equal(f.biases[0], s * (p.bias - p.bn_mean) + p.bn_bias)


def test_weights_file_roundtrip(tmp_path):
    w = random_weights((3, 8, 16, 32), seed=5)
    w.layers[1] = LayerParams(weight=w.layers[1].weight, bias=w.layers[1].bias)  # a layer without BN
    path = w.save(tmp_path / "m.npz")
    w2 = load_weights(path)
    assert w2.widths == (3, 8, 16, 32) and not w2.layers[1].has_bn
    for a, b in zip(w.layers, w2.layers):
        np.testing.assert_array_equal(a.weight, b.weight)
    z = np.load(path)
    assert str(z["format"]) == "pnlk-weights-1" and z["widths"].tolist() == [3, 8, 16, 32]


def test_widths_that_do_not_chain():
    w = random_weights((3, 8, 16), seed=0)
    with pytest.raises(WeightsError, match="do not chain"):
        Weights(layers=[w.layers[0], LayerParams(weight=np.zeros((16, 9)), bias=np.zeros(16))])
    with pytest.raises(WeightsError, match="D_0 = 3"):
        Weights(layers=[LayerParams(weight=np.zeros((8, 4)), bias=np.zeros(8))])
    with pytest.raises(WeightsError, match="bias must have shape"):
        Weights(layers=[LayerParams(weight=np.zeros((8, 3)), bias=np.zeros(7))])
    with pytest.raises(WeightsError, match="non-finite"):
        Weights(layers=[LayerParams(weight=np.full((8, 3), np.nan), bias=np.zeros(8))])


def test_corrupt_weights_files(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(WeightsError, match="not a readable"):
        load_weights(bad)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3))
    with pytest.raises(WeightsError, match="not a pnlk weights file"):
        load_weights(other)
    with pytest.raises(WeightsError, match="not found"):
        load_weights(tmp_path / "missing.npz")
    with pytest.raises(WeightsError, match="pnlk weights import"):
        load_weights(tmp_path / "model.pth")


def test_unknown_checkpoint_layout():
    with pytest.raises(WeightsError, match="unknown checkpoint layout"):
        weights_from_state_dict({"encoder.conv1.weight": torch.zeros(4, 3, 1)}, "x.pth")


def test_import_pretrained(pretrained, rng):
    assert pretrained.widths == (3, 64, 128, 1024)
    assert pretrained.meta["layout"] == "pointnetlk_revisited"
    # the imported model runs in torch and numpy alike
    net = PointNet.from_weights(pretrained, dtype=torch.float64)
    pts = rng.uniform(-0.5, 0.5, (256, 3))
    with torch.no_grad():
        ref = net(torch.as_tensor(pts)).numpy()
    np.testing.assert_allclose(forward_float(pretrained, pts), ref, rtol=1e-5, atol=1e-12)
