"""pnlk.quant against the fixed-point contract: rounding, saturation, exact accumulation."""

from __future__ import annotations

import numpy as np
import pytest

from pnlk import FixedPoint, InputError, random_weights
from pnlk.model import forward_float
from pnlk.quant import QuantizedNet, SaturationStats, quantize

from .reference import reference_feature

SMALL = (3, 8, 16, 32)
PAPER = (3, 64, 64, 64, 128, 1024)


def test_default_format_is_paper_convention():
    assert (FixedPoint().bits, FixedPoint().frac) == (32, 15)
    assert FixedPoint(20).frac == 9 and FixedPoint(16).frac == 7 and FixedPoint(24).frac == 11


def test_round_half_to_even_and_saturation():
    fmt = FixedPoint(16, 0)
    q, n = quantize(np.array([0.5, 1.5, 2.5, -0.5, -1.5, -2.5, 0.49, 0.51]), fmt)
    assert q.tolist() == [0, 2, 2, 0, -2, -2, 0, 1] and n == 0
    q, n = quantize(np.array([32767.4, 32767.5, 32768.0, -32768.0, -32768.6, 1e30, -1e30]), fmt)
    assert q.tolist() == [32767, 32767, 32767, -32768, -32768, 32767, -32768]
    # 32767.5 rounds to 32768 (even) and saturates, as do 32768.0, -32768.6 (-> -32769) and +-1e30
    assert n == 5


def test_quantize_rejects_non_finite():
    with pytest.raises(InputError, match="non-finite"):
        quantize(np.array([0.0, np.nan]), FixedPoint())


@pytest.mark.parametrize("bits,frac", [(15, None), (33, None), (8, 3), (32, 31), (20, -1), (16, 15)])
def test_format_out_of_range(bits, frac):
    with pytest.raises(InputError, match="out of range"):
        FixedPoint(bits, frac)


def test_format_rejects_non_integers():
    with pytest.raises(InputError, match="integer"):
        FixedPoint(20.5)
    with pytest.raises(InputError, match="integer"):
        FixedPoint(20, 4.0)


def _saturating_cloud(rng, n, fmt):
    """Points of which some coordinates lie beyond the W-bit range."""
    pts = rng.uniform(-0.6, 0.6, size=(n, 3))
    pts[: max(1, n // 4)] *= 4 * fmt.max_real
    return pts


@pytest.mark.parametrize("bits", [16, 20, 24, 28, 32])
@pytest.mark.parametrize("widths", [SMALL, PAPER], ids=["small", "paper"])
def test_bit_exact_against_reference(bits, widths, rng):
    w = random_weights(widths, seed=bits).fold()
    fmt = FixedPoint(bits)
    pts = np.concatenate([rng.uniform(-1, 1, (5, 3)), _saturating_cloud(rng, 3, fmt)])
    got = QuantizedNet(w, fmt).features(pts)
    assert got.tolist() == reference_feature(w, pts, bits, fmt.frac)


@pytest.mark.parametrize("bits,frac", [(16, 0), (16, 14), (32, 0), (32, 30), (24, 20), (20, 3)])
def test_bit_exact_extreme_fractions(bits, frac, rng):
    """Exactness holds across F, including sums far beyond 64 bits (large weights, W=32)."""
    w = random_weights(SMALL, seed=frac).fold()
    scale = 2.0 ** (bits - 1 - frac)  # weights near full scale: products near 2**(2W-2)
    w.weights = [np.clip(x * scale, -scale, scale) for x in w.weights]
    fmt = FixedPoint(bits, frac)
    pts = rng.uniform(-scale, scale, (6, 3))
    got = QuantizedNet(w, fmt).features(pts)
    assert got.tolist() == reference_feature(w, pts, bits, frac)


def test_bit_exact_pretrained_three_layer(pretrained, rng):
    folded = pretrained.fold()
    for bits in (16, 20, 24, 32):
        fmt = FixedPoint(bits)
        pts = np.concatenate([rng.uniform(-1, 1, (4, 3)), _saturating_cloud(rng, 2, fmt)])
        got = QuantizedNet(folded, fmt).features(pts)
        assert got.tolist() == reference_feature(folded, pts, bits, fmt.frac), bits


def test_saturation_is_counted_per_layer(rng):
    w = random_weights(SMALL, seed=3).fold()
    w.weights[1] = w.weights[1] * 1e3  # layer 2 overflows W=16
    fmt = FixedPoint(16)
    stats = SaturationStats()
    QuantizedNet(w, fmt).features(_saturating_cloud(rng, 16, fmt), stats)
    assert stats.inputs > 0 and stats.input_count == 48
    assert stats.outputs_high[1] > 0
    assert stats.outputs == [16 * 8, 16 * 16, 16 * 32]
    report = stats.report()
    print(report)
    assert "layer" in report and str(stats.outputs_high[1]) in report


def test_relative_error_shrinks_with_width(rng, capsys):
    """Fixed vs float relative feature error for W = 16..32, printed; it must shrink as W grows."""
    w = random_weights(PAPER, seed=7)
    pts = rng.uniform(-0.5, 0.5, (512, 3))
    ref = forward_float(w, pts)
    errs = {}
    for bits in range(16, 33, 2):
        phi = QuantizedNet(w.fold(), FixedPoint(bits)).features(pts)
        errs[bits] = float(np.linalg.norm(FixedPoint(bits).to_real(phi) - ref) / np.linalg.norm(ref))
    with capsys.disabled():
        print("\nfixed vs float relative feature error (5-layer, 512 points):")
        for bits, e in errs.items():
            print(f"  W={bits:2d} F={FixedPoint(bits).frac:2d}: {e:.3e}")
    values = list(errs.values())
    assert all(b < a for a, b in zip(values, values[1:])), errs
    assert errs[32] < 1e-3


def test_chunked_points_match_single_pass(rng):
    """Clouds longer than one internal chunk give the max over all points."""
    w = random_weights(SMALL, seed=1).fold()
    q = QuantizedNet(w, FixedPoint(20))
    pts = rng.uniform(-1, 1, (9000, 3))
    whole = q.features(pts)
    parts = np.max([q.features(pts[i:i + 1000]) for i in range(0, 9000, 1000)], axis=0)
    assert np.array_equal(whole, parts)
