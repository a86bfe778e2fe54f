"""The `pnlk` command line: features bit for bit, and clear errors for bad input."""

from __future__ import annotations


import numpy as np
import pytest

from pnlk import FixedPoint, random_weights

from .helpers import assert_clean_error, pnlk
from .reference import reference_feature

PAPER = (3, 64, 64, 64, 128, 1024)


@pytest.fixture(scope="module")
def paper_npz(tmp_path_factory):
    return random_weights(PAPER, seed=11).save(tmp_path_factory.mktemp("w") / "paper.npz")


def _cloud_with_saturation(tmp_path, bits, n=6, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1, 1, (n, 3))
    pts[0] = [3 * FixedPoint(bits).max_real, -5 * FixedPoint(bits).max_real, 0.25]
    path = tmp_path / f"cloud{bits}.npy"
    np.save(path, pts)
    return path, pts


@pytest.mark.parametrize("bits", [16, 20, 24, 32])
def test_features_raw_bit_exact_paper_model(bits, paper_npz, tmp_path):
    cloud, pts = _cloud_with_saturation(tmp_path, bits)
    out = tmp_path / "phi.npy"
    r = pnlk("features", cloud, "--weights", paper_npz, "--backend", "fixed", "--bits", bits, "--raw", "-o", out)
    assert "feature integer words" in r.stdout
    got = np.load(out)
    assert got.dtype == np.int64
    from pnlk.model import load_weights

    ref = reference_feature(load_weights(paper_npz).fold(), pts, bits, FixedPoint(bits).frac)
    assert got.tolist() == ref


@pytest.mark.parametrize("bits", [16, 20, 24, 32])
def test_features_raw_bit_exact_imported_model(bits, pretrained, tmp_path):
    npz = pretrained.save(tmp_path / "imported.npz")
    cloud, pts = _cloud_with_saturation(tmp_path, bits, seed=bits)
    out = tmp_path / "phi.npy"
    pnlk("features", cloud, "--weights", npz, "--backend", "fixed", "-W", bits, "--raw", "-o", out)
    ref = reference_feature(pretrained.fold(), pts, bits, FixedPoint(bits).frac)
    assert np.load(out).tolist() == ref


@pytest.mark.parametrize("args,ref", [
    (["--act-bits", 27, "--act-frac", 15, "--weight-bits", 18], (27, 15, 18, None)),
    (["--act-bits", 20, "--weight-bits", 12, "--weight-frac", "9,10,11,12,13"],
     (20, 9, 12, (9, 10, 11, 12, 13))),
    (["--act-bits", 24, "--act-frac", 11, "--weight-bits", 16, "--weight-frac", "14"],
     (24, 11, 16, 14)),
], ids=["a27f15w18", "a20w12-list", "a24f11w16f14"])
def test_features_raw_bit_exact_mixed_formats(args, ref, paper_npz, tmp_path):
    cloud, pts = _cloud_with_saturation(tmp_path, ref[0])
    out = tmp_path / "phi.npy"
    r = pnlk("features", cloud, "--weights", paper_npz, "--backend", "fixed", *args, "--raw",
             "--stats", "-o", out)
    assert "W_a=" in r.stdout and "format a" in r.stdout
    from pnlk.model import load_weights

    assert np.load(out).tolist() == reference_feature(load_weights(paper_npz).fold(), pts, *ref)


def test_format_options_give_clear_errors(paper_npz, tmp_path):
    ok = tmp_path / "ok.npy"
    np.save(ok, np.zeros((4, 3)))
    out = tmp_path / "o.npy"
    base = ("features", ok, "--weights", paper_npz, "-o", out)
    assert_clean_error(pnlk(*base, "--backend", "fixed", "--bits", 20, "--weight-bits", 12,
                            check=False), "not both")
    assert_clean_error(pnlk(*base, "--backend", "fixed", "--act-bits", 27, "--weight-frac", "1,x",
                            check=False), "--weight-frac: expected integers")
    assert_clean_error(pnlk(*base, "--backend", "fixed", "--act-bits", 27, "--weight-frac", "1,2",
                            check=False), "2 weight fraction bits F_w,l given for a model of 5")
    assert_clean_error(pnlk(*base, "--backend", "fixed", "--weight-bits", 7, check=False),
                       "W_w=7 is out of range")
    assert_clean_error(pnlk(*base, "--backend", "float", "--weight-bits", 18, check=False),
                       "apply to integer backends")


def test_weights_import_cli(tmp_path):
    from pnlk import paths

    ckpt = paths.pretrained_checkpoint()
    if not ckpt.is_file():
        pytest.skip(f"pretrained checkpoint not found at {ckpt}")
    out = tmp_path / "model.npz"
    r = pnlk("weights", "import", ckpt, "-o", out)
    assert "3-64-128-1024" in r.stdout and out.is_file()
    r = pnlk("weights", "info", out)
    assert "layer 3" in r.stdout


def test_features_float_and_torch_agree(paper_npz, tmp_path):
    cloud = tmp_path / "c.npy"
    np.save(cloud, np.random.default_rng(3).uniform(-1, 1, (64, 3)))
    pnlk("features", cloud, "--weights", paper_npz, "--backend", "float", "-o", tmp_path / "f.npy")
    pnlk("features", cloud, "--weights", paper_npz, "--backend", "torch", "-o", tmp_path / "t.npy")
    f, t = np.load(tmp_path / "f.npy"), np.load(tmp_path / "t.npy")
    assert np.abs(f - t).max() <= 1e-5 * np.abs(f).max()


def test_bad_inputs_give_clear_errors(paper_npz, tmp_path):
    out = tmp_path / "o.npy"
    nan = tmp_path / "nan.npy"
    np.save(nan, np.array([[0.0, 1.0, np.nan], [0.0, 0.0, 0.0]]))
    assert_clean_error(pnlk("features", nan, "--weights", paper_npz, "-o", out, check=False), "non-finite")
    shape = tmp_path / "shape.npy"
    np.save(shape, np.zeros((10, 2)))
    assert_clean_error(pnlk("features", shape, "--weights", paper_npz, "-o", out, check=False), "(N, 3)")
    empty = tmp_path / "empty.npy"
    np.save(empty, np.zeros((0, 3)))
    assert_clean_error(pnlk("features", empty, "--weights", paper_npz, "-o", out, check=False), "empty")
    ok = tmp_path / "ok.npy"
    np.save(ok, np.zeros((4, 3)))
    assert_clean_error(pnlk("features", ok, "--weights", paper_npz, "--backend", "gpu", "-o", out,
                            check=False), "unknown backend 'gpu'")
    assert_clean_error(pnlk("features", ok, "--weights", paper_npz, "--backend", "fixed", "--bits", 40,
                            "-o", out, check=False), "out of range")
    assert_clean_error(pnlk("features", ok, "--weights", paper_npz, "--backend", "fixed", "--bits", 20,
                            "--frac", 19, "-o", out, check=False), "out of range")
    # a weights file whose widths don't chain
    z = dict(np.load(paper_npz))
    z["l2.weight"] = np.zeros((64, 63))
    broken = tmp_path / "broken.npz"
    np.savez(broken, **z)
    assert_clean_error(pnlk("features", ok, "--weights", broken, "-o", out, check=False), "do not chain")
    assert_clean_error(pnlk("features", tmp_path / "missing.npy", "--weights", paper_npz, "-o", out,
                            check=False), "not found")


def test_unknown_checkpoint_layout_cli(tmp_path):
    torch = pytest.importorskip("torch")
    ckpt = tmp_path / "other.pth"
    torch.save({"encoder.conv1.weight": torch.zeros(4, 3, 1)}, ckpt)
    assert_clean_error(pnlk("weights", "import", ckpt, "-o", tmp_path / "m.npz", check=False),
                       "unknown checkpoint layout")


def test_corrupted_checkpoint_cli(tmp_path):
    pytest.importorskip("torch")
    ckpt = tmp_path / "garbage.pth"
    ckpt.write_bytes(b"not a checkpoint at all")
    assert_clean_error(pnlk("weights", "import", ckpt, "-o", tmp_path / "m.npz", check=False),
                       "not a readable PyTorch checkpoint")


def test_weights_info_prints_the_ack_of_an_upload(paper_npz):
    """`pnlk weights info --bits W` names the ack a correct upload of that model earns."""
    from pnlk.hw import protocol
    from pnlk.model import load_weights
    from pnlk.quant import QuantizedNet

    for bits in (16, 32):
        out = pnlk("weights", "info", paper_npz, "--bits", bits).stdout
        qnet = QuantizedNet(load_weights(paper_npz).fold(), FixedPoint(bits))
        words = protocol.pack_weights(qnet)
        assert (f"upload at {FixedPoint(bits)}: {len(words):,} words, "
                f"ack 0x{protocol.expected_ack(words):08X}") in out, out
