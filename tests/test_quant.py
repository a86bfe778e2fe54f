"""pnlk.quant against the fixed-point contract: rounding, saturation, exact accumulation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fractions import Fraction

from pnlk import FixedPoint, InputError, random_weights
from pnlk.model import forward_float
from pnlk.model.weights import LayerParams, Weights, default_weights_path, load_weights
from pnlk.quant import QuantizedNet, SaturationStats, float_error_bound, quantize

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


# ---------------------------------------------------------------------------------------------
# the bound on |phi_fixed - phi_float| (float_error_bound)


def _fixed_real(w: Weights, fmt: FixedPoint, pts: np.ndarray) -> np.ndarray:
    return fmt.to_real(QuantizedNet(w.fold(), fmt).features(pts))


def _without_bn(w: Weights) -> Weights:
    """A wrong float reference: BatchNorm left out (the FC weights as they are, unfolded)."""
    return Weights(layers=[LayerParams(weight=p.weight, bias=p.bias) for p in w.layers], bn_eps=w.bn_eps)


def _drop_layer(w: Weights, i: int) -> Weights:
    """A wrong float reference: layer i (0-based) skipped; needs D_i = D_{i+1}."""
    return Weights(layers=[p for j, p in enumerate(w.layers) if j != i], bn_eps=w.bn_eps)


def _stress_cloud(rng, n: int, fmt: FixedPoint, scale: float) -> np.ndarray:
    """Coordinates of both signs, some exactly on rounding ties (k + 1/2) LSB and near them."""
    pts = rng.uniform(-scale, scale, (n, 3))
    ties = (np.round(pts[: n // 2] * fmt.scale) + 0.5) / fmt.scale
    pts[: n // 2] = ties
    pts[n // 2: 3 * n // 4] = ties[: n // 4] - rng.uniform(0, 1e-3, ties[: n // 4].shape) * fmt.lsb
    return pts


def _check_bound(w: Weights, fmt: FixedPoint, pts: np.ndarray, torch_too: bool = False) -> float:
    """Observed |fixed - float| <= bound for the numpy (and torch) float64 network; the ratio."""
    bound = float_error_bound(w, fmt, pts)
    assert bound.valid, "this case is meant not to saturate"
    got = _fixed_real(w, fmt, pts)
    refs = {"numpy": forward_float(w, pts)}
    if torch_too:
        torch = pytest.importorskip("torch")
        from pnlk.model.torch_net import PointNet

        with torch.no_grad():
            refs["torch"] = PointNet.from_weights(w, dtype=torch.float64)(torch.as_tensor(pts)).numpy()
    for name, ref in refs.items():
        err = got - ref
        bad = bound.violations(err)
        assert bad.size == 0, (
            f"{fmt}, {name}: feature {bad[0]} differs by {abs(err[bad[0]]):.4g} > bound "
            f"{bound.bound[bad[0]]:.4g}")
    # never looser than the plain interval propagation, and the float64 part is negligible
    plain = float_error_bound(w, fmt, pts, method="interval")
    assert np.all(bound.bound <= plain.bound * (1 + 1e-9))  # (blocks of points round alike)
    assert np.all(bound.float64 <= 1e-4 * np.maximum(bound.fixed, fmt.lsb))
    return bound.ratio(got - refs["numpy"])


@pytest.mark.parametrize("bits", range(16, 33))
def test_bound_holds_for_random_models_every_width(bits, rng):
    """W = 16..32: random models (with and without BatchNorm) and clouds stay under the bound."""
    fmt = FixedPoint(bits)
    for seed in range(4):
        w = random_weights(SMALL if seed % 2 else (3, 6, 12, 24, 12), seed=100 * bits + seed,
                           bn=seed != 3)
        _check_bound(w, fmt, _stress_cloud(rng, 24, fmt, 1.0))


@pytest.mark.parametrize("bits", [16, 20, 24, 28, 32])
def test_bound_holds_for_full_scale_models(bits, rng):
    """Parameters and coordinates near the top of the range (a single layer, so no saturation),
    and a deep model whose weights sit on rounding ties: the worst cases of dW and e."""
    fmt = FixedPoint(bits)
    big = fmt.max_real / 8
    one = Weights(layers=[LayerParams(weight=rng.uniform(-1, 1, (16, 3)) * big / 4,
                                      bias=rng.uniform(-1, 1, 16) * big)])
    _check_bound(one, fmt, rng.uniform(-1, 1, (32, 3)), torch_too=True)
    deep = random_weights((3, 16, 16, 16, 32), seed=bits, bn=False)
    for p in deep.layers:  # every weight and bias half an LSB off the grid
        p.weight = (np.round(p.weight * fmt.scale) + 0.5) / fmt.scale
        p.bias = (np.round(p.bias * fmt.scale) - 0.5) / fmt.scale
    _check_bound(deep, fmt, _stress_cloud(rng, 32, fmt, 2.0), torch_too=True)


@pytest.mark.parametrize("bits", [16, 24, 32])
def test_bound_holds_for_paper_models_against_torch(bits, rng):
    """The 5-layer widths: the packaged model (if installed) and a random one, torch and numpy."""
    fmt = FixedPoint(bits)
    models = [random_weights(PAPER, seed=bits)]
    if default_weights_path().is_file():
        models.append(load_weights(None))
    for w in models:
        ratio = _check_bound(w, fmt, rng.uniform(-0.5, 0.5, (12, 3)), torch_too=True)
        assert 0.05 < ratio <= 1.0, ratio  # tight enough to mean something


def test_bound_is_attained_by_a_worst_case_layer():
    """One layer where every rounding goes the same way and the floor loses 127/128 LSB: the
    error reaches 99% of the bound, so none of its terms can be dropped."""
    fmt = FixedPoint(16, 7)
    lsb, tie = fmt.lsb, 0.5 - 2.0 ** -20
    i, mm, k = np.array([5.0, 7.0, 9.0]), np.array([3.0, 4.0, 52.0]), 40.0
    assert int(i @ mm) % 128 == 127  # so the floor drops 127/128 LSB
    w = Weights(layers=[LayerParams(weight=((i + tie) * lsb)[None, :], bias=np.array([(k + tie) * lsb]))])
    pts = ((mm + tie) * lsb)[None, :]
    bound = float_error_bound(w, fmt, pts, method="interval")
    err = abs(_fixed_real(w, fmt, pts)[0] - forward_float(w, pts)[0])
    assert err <= bound.bound[0] and err >= 0.99 * bound.bound[0], (err, bound.bound[0])
    assert float_error_bound(w, fmt, pts).bound[0] == pytest.approx(bound.bound[0], rel=1e-9)


def _exact_forward(folded, pts) -> list[list[Fraction]]:
    """The real network R on the float64 folded parameters, in exact rational arithmetic."""
    out = []
    for p in pts:
        x = [Fraction(float(v)) for v in p]
        for w, b in zip(folded.weights, folded.biases):
            x = [max(Fraction(0), sum((Fraction(float(wij)) * xj for wij, xj in zip(row, x)),
                                      Fraction(float(bi)))) for row, bi in zip(w, b)]
        out.append(x)
    return [list(col) for col in zip(*out)]


@pytest.mark.parametrize("bits", [16, 24, 32])
def test_bound_parts_against_exact_arithmetic(bits, rng):
    """Each part on its own, against the exact network: |fixed - R| <= bound.fixed and
    |float64 - R| <= bound.float64 for numpy (folded) and torch (unfolded)."""
    torch = pytest.importorskip("torch")
    from pnlk.model.torch_net import PointNet

    w = random_weights(SMALL, seed=bits)
    fmt = FixedPoint(bits)
    pts = _stress_cloud(rng, 6, fmt, 1.0)
    exact = [max(col) for col in _exact_forward(w.fold(), pts)]
    bound = float_error_bound(w, fmt, pts)
    got = QuantizedNet(w.fold(), fmt).features(pts)
    with torch.no_grad():
        ref_t = PointNet.from_weights(w, dtype=torch.float64)(torch.as_tensor(pts)).numpy()
    ref_n = forward_float(w, pts)
    for k, r in enumerate(exact):
        assert abs(Fraction(int(got[k]), 1 << fmt.frac) - r) <= Fraction(float(bound.fixed[k]))
        for ref in (ref_t, ref_n):
            assert abs(Fraction(float(ref[k])) - r) <= Fraction(float(bound.float64[k]))
    assert bound.float64.max() < 1e-12  # the float64 part: rigorous, and negligible


@pytest.mark.parametrize("bits", [16, 20, 24, 32])
def test_wrong_float_reference_fails_the_check(bits, rng):
    """The check has teeth at every width: a reference with BatchNorm left out, or with a layer
    dropped, exceeds the bound on a quarter of the features or more."""
    fmt = FixedPoint(bits)
    models = [random_weights(PAPER, seed=3), random_weights(SMALL, seed=4)]
    if default_weights_path().is_file():
        models.append(load_weights(None))
    pts = rng.uniform(-0.5, 0.5, (8, 3))
    for w in models:
        bound = float_error_bound(w, fmt, pts)
        got = _fixed_real(w, fmt, pts)
        assert bound.violations(got - forward_float(w, pts)).size == 0
        wrong = [_without_bn(w)] + ([_drop_layer(w, 1)] if w.widths[1] == w.widths[2] else [])
        for ref in wrong:
            bad = bound.violations(got - forward_float(ref, pts))
            assert bad.size >= w.widths[-1] // 4, (w.widths, bits, bad.size)


def test_bound_is_invalid_when_outputs_saturate(rng):
    w = random_weights(SMALL, seed=3)
    w.layers[1].weight = w.layers[1].weight * 1e3  # layer 2 overflows W=16
    bound = float_error_bound(w, FixedPoint(16), rng.uniform(-1, 1, (8, 3)))
    assert not bound.valid and np.all(np.isinf(bound.bound))
    # saturated coordinates alone are covered (their rounding error is part of e)
    fmt = FixedPoint(16)
    pts = rng.uniform(-1, 1, (8, 3))
    pts[0, 0] = 2 * fmt.max_real
    w = Weights(layers=[LayerParams(weight=rng.uniform(-1, 1, (4, 3)) * 1e-4, bias=np.zeros(4))])
    _check_bound(w, fmt, pts)


def test_bound_rejects_bad_input():
    w = random_weights(SMALL, seed=0)
    with pytest.raises(InputError, match="N, 3"):
        float_error_bound(w, FixedPoint(), np.zeros((4, 2)))
    with pytest.raises(InputError, match="method"):
        float_error_bound(w, FixedPoint(), np.zeros((4, 3)), method="sigma")


# ---------------------------------------------------------------------------------------------
# mixed formats: activations (W_a, F_a), weights W_w bits with F_w,l per layer

from pnlk.quant import MAX_WEIGHT_FRAC, IntFormat, default_weight_frac, parse_format  # noqa: E402

from .reference import default_weight_frac as ref_default_weight_frac  # noqa: E402
from .reference import reference_run  # noqa: E402

MIXED = [(27, 15, 18, None), (24, 12, 18, None), (20, 9, 18, None), (16, 7, 8, None),
         (32, 15, 32, None), (20, 9, 12, (3, 9, 30)), (16, 14, 24, 2), (32, 0, 8, 31)]


def test_uniform_is_the_special_case():
    """(W, F) is W_a = W_w = W, F_a = F_w,l = F, however it is written."""
    assert FixedPoint(32) == FixedPoint(32, 15) == FixedPoint(32, 15, 32, 15) == \
        FixedPoint(32, 15, weight_frac=(15, 15, 15))
    assert FixedPoint(32).is_uniform and FixedPoint(20, 9, 20, 9).is_uniform
    assert str(FixedPoint(20)) == "W=20,F=9" and FixedPoint(20).spec == "20"
    fmt = FixedPoint(27, 15, weight_bits=18)
    assert not fmt.is_uniform and not fmt.resolved and fmt.spec == "a27f15w18"
    assert str(fmt) == "W_a=27,F_a=15,W_w=18,F_w=default"
    # a model's fractions resolve it; equal fractions collapse to one
    assert FixedPoint(27, 15, 18, (17, 17)).weight_frac == 17
    assert FixedPoint(27, 15, 18, (14, 17)).weight_fracs(2) == (14, 17)
    # W_w = W_a with the default rule is not uniform: its F_w,l follow the weights
    assert not FixedPoint(32, 15, weight_bits=32).is_uniform


@pytest.mark.parametrize("text,want", [
    ("32", FixedPoint(32)), ("20f8", FixedPoint(20, 8)), ("a27f15w18", FixedPoint(27, 15, 18)),
    ("a27w18", FixedPoint(27, None, 18)), ("a27f15/w18", FixedPoint(27, 15, 18)),
    ("a24f12w18f14-17-17", FixedPoint(24, 12, 18, (14, 17, 17))),
    ("a20f9w8f5", FixedPoint(20, 9, 8, 5)), ("a32f15w32f15", FixedPoint(32))])
def test_format_names_round_trip(text, want):
    fmt = parse_format(text)
    assert fmt == want and parse_format(fmt.spec) == fmt


@pytest.mark.parametrize("text", ["", "w18", "a27", "a27f15w", "27.15", "a27f15w18f", "x32"])
def test_format_names_rejected(text):
    with pytest.raises(InputError, match="not understood"):
        parse_format(text)


@pytest.mark.parametrize("kw,match", [
    ({"bits": 27, "weight_bits": 7}, "W_w=7 is out of range"),
    ({"bits": 27, "weight_bits": 33}, "W_w=33 is out of range"),
    ({"bits": 27, "weight_bits": 18, "weight_frac": MAX_WEIGHT_FRAC + 1}, "F_w,l=32 is out"),
    ({"bits": 27, "weight_bits": 18, "weight_frac": (3, -1)}, "F_w,l=-1 is out"),
    ({"bits": 27, "weight_bits": 18, "weight_frac": ()}, "got none"),
    ({"bits": 27, "weight_bits": 18.0}, "integer"),
    ({"bits": 15, "weight_bits": 18}, "W=15 is out of range")])
def test_mixed_format_out_of_range(kw, match):
    with pytest.raises(InputError, match=match):
        FixedPoint(**kw)


def test_weight_fractions_must_match_the_depth():
    w = random_weights(SMALL, seed=0).fold()
    with pytest.raises(InputError, match="2 weight fraction bits F_w,l given for a model of 3"):
        QuantizedNet(w, FixedPoint(27, 15, 18, (14, 17)))
    with pytest.raises(InputError, match="resolve the format"):
        FixedPoint(27, 15, 18).weight_fracs(3)


@pytest.mark.parametrize("top,bits,want", [
    (0.75, 8, 7),               # 0.75 * 2**7 = 96 <= 127, * 2**8 = 192 > 127
    (127.5 / 128, 8, 6),        # rint(127.5) = 128 > 127 at F = 7
    (126.5 / 128, 8, 7),        # rint(126.5) = 126 (half to even) <= 127
    (0.4770969533265078, 18, 18), (4.392514757361654, 18, 14),
    (0.0, 18, MAX_WEIGHT_FRAC),  # nothing to fit: the largest F
    (1e-12, 32, MAX_WEIGHT_FRAC), (300.0, 8, 0)])  # too large even at F = 0: saturates
def test_default_weight_fraction_rule(top, bits, want):
    w = np.array([[top, -top / 3], [0.0, top / 7]])
    assert default_weight_frac(w, bits) == want == ref_default_weight_frac(w, bits)


@pytest.mark.parametrize("wa,fa,ww,fw", MIXED, ids=lambda v: str(v))
@pytest.mark.parametrize("widths", [SMALL, PAPER], ids=["small", "paper"])
def test_mixed_bit_exact_against_reference(wa, fa, ww, fw, widths, rng):
    """pnlk.quant and the independent reference agree on every integer and every saturation
    count, for formats across the ranges (the limb and the single-product paths)."""
    w = random_weights(widths, seed=wa + ww).fold()
    if len(widths) != 4 and isinstance(fw, tuple):
        fw = fw[0]
    fmt = FixedPoint(wa, fa, ww, fw)
    pts = np.concatenate([rng.uniform(-1, 1, (4, 3)), _saturating_cloud(rng, 2, fmt)])
    stats = SaturationStats()
    q = QuantizedNet(w, fmt)
    got = q.features(pts, stats)
    want, ref = reference_run(w, pts, wa, fa, ww, fw)
    assert got.tolist() == want
    assert list(q.weight_fracs) == ref["fracs"]
    assert stats.inputs == ref["inputs"] > 0
    assert (stats.weights, stats.biases) == (ref["weights"], ref["biases"])
    assert (stats.outputs_high, stats.outputs_low) == (ref["high"], ref["low"])
    assert stats.fmt == q.fmt.spec


def test_mixed_saturation_of_weights_and_outputs_is_counted(rng):
    """Full-scale weights at 8 bits with a forced fraction saturate; so do wide outputs."""
    w = random_weights(SMALL, seed=5).fold()
    w.weights[0] = w.weights[0] * 40.0
    w.weights[1] = w.weights[1] * 1e3
    fmt = FixedPoint(16, 7, 8, (3, 2, 6))
    stats = SaturationStats()
    got = QuantizedNet(w, fmt).features(rng.uniform(-1, 1, (12, 3)), stats)
    want, ref = reference_run(w, rng.uniform(-1, 1, (0, 3)), 16, 7, 8, (3, 2, 6))
    assert stats.weights == ref["weights"] and stats.weights[0] > 0 and stats.weights[1] > 0
    assert sum(stats.outputs_high) > 0 and got.max() <= fmt.qmax
    report = stats.report()
    assert report.startswith("format a16f7w8f3-2-6:") and str(stats.weights[1]) in report


def test_mixed_extreme_values_exact(rng):
    """Sums far beyond 64 bits: 32-bit activations and weights at full scale, F_w,l = 31 (the
    bias then takes 63 bits), and W_w = 8 at F_w,l = 0."""
    w = random_weights(SMALL, seed=9).fold()
    w.weights = [np.clip(x * 2 ** 16, -2 ** 16, 2 ** 16) for x in w.weights]
    for fmt in (FixedPoint(32, 0, 32, (31, 0, 15)), FixedPoint(32, 30, 8, 0),
                FixedPoint(32, 15, 32)):
        pts = rng.uniform(-fmt.max_real, fmt.max_real, (5, 3))
        got = QuantizedNet(w, fmt).features(pts)
        assert got.tolist() == reference_run(w, pts, fmt.bits, fmt.frac, fmt.weight_bits,
                                             fmt.weight_frac)[0], fmt


def test_mixed_equal_to_uniform_when_formats_coincide(rng):
    w = random_weights(PAPER, seed=2).fold()
    pts = rng.uniform(-1, 1, (64, 3))
    a = QuantizedNet(w, FixedPoint(24)).features(pts)
    b = QuantizedNet(w, FixedPoint(24, 11, 24, (11,) * 5)).features(pts)
    assert np.array_equal(a, b)


def test_bias_is_in_the_activation_format():
    """docs/fixed_point.md: b is rounded to 2**-F_a and saturated to W_a bits, then shifted by
    F_w,l, so its step is the activation LSB, not the product's 2**-(F_a + F_w,l)."""
    from pnlk.model import FoldedWeights

    folded = FoldedWeights(weights=[np.array([[0.3, -0.71, 0.05]])], biases=[np.array([0.2])])
    q = QuantizedNet(folded, FixedPoint(16, 8, weight_bits=8))
    assert q.weight_fracs == (7,)
    assert q.weights[0].tolist() == [[38, -91, 6]] and q.biases[0].tolist() == [51]
    assert q.weight_format(0) == IntFormat(8, 7)


def test_worked_example_of_the_docs():
    """The numbers of docs/fixed_point.md's worked example."""
    from pnlk.model import FoldedWeights

    folded = FoldedWeights(weights=[np.array([[0.3, -0.71, 0.05], [-0.6, 0.2, -0.1]])],
                           biases=[np.array([0.2, -0.05])])
    q = QuantizedNet(folded, FixedPoint(16, 8, weight_bits=8))
    pts = np.array([[0.5, -0.25, 1.0]])
    pq, _ = q.quantize_points(pts)
    assert pq.tolist() == [[128, -64, 256]]
    assert q.weights[0].tolist() == [[38, -91, 6], [-77, 26, -13]]
    assert q.biases[0].tolist() == [51, -13]
    # acc_0 = 38*128 + 91*64 + 6*256 + (51 << 7) = 18752 -> 18752 >> 7 = 146 (0.5703125)
    # acc_1 = -77*128 - 26*64 - 13*256 + (-13 << 7) = -16512 -> -129 -> ReLU 0
    assert q.features(pts).tolist() == [146, 0]
    assert reference_run(folded, pts, 16, 8, 8)[0] == [146, 0]
    doc = (Path(__file__).parents[1] / "docs" / "fixed_point.md").read_text()
    for text in ("[38, −91, 6]", "[−77, 26, −13]", "[51, −13]", "18752", "−16512", "146",
                 "(128, −64, 256)"):
        assert text in doc, text


def test_a27w18_close_to_w32(rng, capsys):
    """Fixed vs float relative feature error of the mixed formats beside the uniform ones
    (printed); a27f15w18 keeps W=32's activation LSB, so it must beat W=24 and W=28."""
    w = random_weights(PAPER, seed=7)
    pts = rng.uniform(-0.5, 0.5, (512, 3))
    ref = forward_float(w, pts)
    errs = {}
    for spec in ("20", "24", "28", "32", "a20f9w18", "a24f12w18", "a27f15w18"):
        fmt = parse_format(spec)
        phi = QuantizedNet(w.fold(), fmt).features(pts)
        errs[spec] = float(np.linalg.norm(fmt.to_real(phi) - ref) / np.linalg.norm(ref))
    with capsys.disabled():
        print("\nfixed vs float relative feature error (5-layer, 512 points):")
        for spec, e in errs.items():
            print(f"  {spec:>10}: {e:.3e}")
    assert errs["a27f15w18"] < errs["28"] < errs["24"]
    assert errs["a20f9w18"] < errs["20"]


@pytest.mark.parametrize("spec", ["a27f15w18", "a24f12w18", "a20f9w18", "a28f14w32"])
def test_bound_holds_in_mixed_formats(spec, rng):
    """The guaranteed bound in mixed formats: the weights' own W_w bits at F_w,l enter dW, the
    floor shift costs one activation LSB; the torch reference of the paper widths stays inside."""
    w = random_weights(PAPER, seed=11)
    pts = rng.uniform(-0.5, 0.5, (64, 3))
    ratio = _check_bound(w, parse_format(spec), pts, torch_too=True)
    assert 0.0 < ratio <= 1.0
