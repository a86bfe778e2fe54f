"""Bit-exact integer model of the core's datapath (the fixed-point contract of docs/fixed_point.md).

A value is a signed W-bit two's-complement integer q, read as q / 2**F.

* quantize:  q = clip(round_half_even(v * 2**F), -2**(W-1), 2**(W-1) - 1)
* one layer: acc = sum_j Wq[i, j] * xq[j] + (bq[i] << F)   (exact, no intermediate rounding)
             y   = max(clip(acc >> F), 0)                   (>> is a floor shift)
* feature:   phi = max over points of the last layer's y, starting from 0

The RTL and HLS cores must return exactly these integers. The sums are computed exactly with
float64 BLAS matrix products over 16-bit limbs (every partial sum stays below 2**53), so the model
is both exact and fast; narrow words (where every sum stays below 2**53) need only one product.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .hw.regmap import regmap

#: Word widths the cores and this model support (regmap.json's limits).
MIN_BITS, MAX_BITS = regmap().limit("min_bits"), regmap().limit("max_bits")
#: Widest layer of a core, which the exact limb arithmetic is sized for (partial sums < 2**53).
MAX_LAYER_WIDTH = regmap().limit("max_dim")
_LIMB = 16
_LIMB_MASK = (1 << _LIMB) - 1
_POINT_CHUNK = 4096


def default_frac(bits: int) -> int:
    """The paper's 2n-bit convention: one sign bit, n integer bits, n - 1 fraction bits."""
    return bits // 2 - 1


@dataclass(frozen=True)
class FixedPoint:
    """A fixed-point format: W-bit words with F fraction bits.

    ``FixedPoint()`` is the default W=32, F=15; ``FixedPoint(20)`` gives F=9 by the paper's rule.
    """

    bits: int = 32
    frac: int | None = None

    def __post_init__(self) -> None:
        bits = self.bits
        if isinstance(bits, bool) or not isinstance(bits, (int, np.integer)):
            raise InputError(f"bit width W must be an integer, got {bits!r}")
        if not MIN_BITS <= bits <= MAX_BITS:
            raise InputError(f"bit width W={bits} is out of range: {MIN_BITS} <= W <= {MAX_BITS}")
        frac = default_frac(int(bits)) if self.frac is None else self.frac
        if isinstance(frac, bool) or not isinstance(frac, (int, np.integer)):
            raise InputError(f"fraction bits F must be an integer, got {frac!r}")
        if not 0 <= frac <= bits - 2:
            raise InputError(
                f"fraction bits F={frac} is out of range for W={bits}: 0 <= F <= W-2 = {bits - 2}"
            )
        object.__setattr__(self, "bits", int(bits))
        object.__setattr__(self, "frac", int(frac))

    @property
    def qmin(self) -> int:
        return -(1 << (self.bits - 1))

    @property
    def qmax(self) -> int:
        return (1 << (self.bits - 1)) - 1

    @property
    def scale(self) -> float:
        """2**F: the integer that represents 1.0."""
        return float(1 << self.frac)

    @property
    def lsb(self) -> float:
        """The real value of one LSB, 2**-F."""
        return 1.0 / self.scale

    @property
    def max_real(self) -> float:
        """Largest representable real value."""
        return self.qmax / self.scale

    def quantize(self, values: np.ndarray) -> tuple[np.ndarray, int]:
        """Round half to even and saturate; returns (int64 array, number of saturated values)."""
        return quantize(values, self)

    def to_real(self, q: np.ndarray) -> np.ndarray:
        """Read integers as reals, q / 2**F."""
        return np.asarray(q, dtype=np.float64) / self.scale

    def __str__(self) -> str:
        return f"W={self.bits},F={self.frac}"


def quantize(values: np.ndarray, fmt: FixedPoint) -> tuple[np.ndarray, int]:
    """Quantize reals to W-bit integers: clip(round_half_even(v * 2**F)).

    Returns the int64 array (same shape) and how many elements saturated.
    """
    v = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(v)):
        raise InputError("cannot quantize non-finite values (NaN or inf)")
    scaled = np.rint(v * fmt.scale)  # np.rint rounds half to even
    n_sat = int(np.count_nonzero(scaled > fmt.qmax) + np.count_nonzero(scaled < fmt.qmin))
    return np.clip(scaled, fmt.qmin, fmt.qmax).astype(np.int64), n_sat


def _split(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split int64 values of at most 32 bits into a signed high and an unsigned low 16-bit limb."""
    return (a >> _LIMB).astype(np.float64), (a & _LIMB_MASK).astype(np.float64)


def _exact_matmul_floor(
    x: np.ndarray, w_hi_lo: tuple[np.ndarray, np.ndarray], bias_shift: np.ndarray, frac: int
) -> np.ndarray:
    """floor((x @ w.T + bias_shift) / 2**frac), exactly, for W <= 32-bit integer operands.

    ``x``: (N, D_in) int64; ``w_hi_lo``: limbs of w (D_out, D_in); ``bias_shift``: (D_out,) int64
    equal to bq << F. The result is int64; values far beyond 32 bits are clamped, which keeps
    their sign and their saturation.
    """
    w_hi, w_lo = w_hi_lo
    x_hi, x_lo = _split(x)
    # Four exact products: each |term| < 2**32 and each row has <= 4096 terms, so < 2**53.
    p_hh = (x_hi @ w_hi.T).astype(np.int64)
    p_mid = (x_hi @ w_lo.T).astype(np.int64) + (x_lo @ w_hi.T).astype(np.int64)
    p_ll = (x_lo @ w_lo.T).astype(np.int64)
    # acc = p_hh * 2**32 + p_mid * 2**16 + p_ll + bias_shift  ==  high * 2**16 + low, 0 <= low < 2**16
    high = (p_hh << _LIMB) + p_mid + (p_ll >> _LIMB) + (bias_shift >> _LIMB)
    low = (p_ll & _LIMB_MASK) + (bias_shift & _LIMB_MASK)
    high += low >> _LIMB
    low &= _LIMB_MASK
    if frac >= _LIMB:
        return high >> (frac - _LIMB)
    # |high| <= 2**46 keeps high * 2**16 in int64; anything larger saturates either way.
    high = np.clip(high, -(1 << 46), 1 << 46)
    return (high << (_LIMB - frac)) + (low >> frac)


@dataclass
class SaturationStats:
    """Saturation events of one fixed-point run, per layer.

    ``inputs``: point coordinates that saturated when quantized. ``weights[l]``/``biases[l]``:
    parameters of layer l+1 that saturated. ``outputs_high[l]``/``outputs_low[l]``: layer outputs
    (before ReLU) clipped at the top / bottom of the W-bit range, and ``outputs[l]`` how many
    outputs layer l+1 produced in total.
    """

    inputs: int = 0
    input_count: int = 0
    weights: list[int] = field(default_factory=list)
    biases: list[int] = field(default_factory=list)
    outputs_high: list[int] = field(default_factory=list)
    outputs_low: list[int] = field(default_factory=list)
    outputs: list[int] = field(default_factory=list)

    def add(self, other: "SaturationStats") -> None:
        """Count the events of another run of the same model into this one."""
        if not self.outputs:
            self.weights, self.biases = list(other.weights), list(other.biases)  # per model
            self.outputs_high = [0] * len(other.outputs)
            self.outputs_low = [0] * len(other.outputs)
            self.outputs = [0] * len(other.outputs)
        self.inputs += other.inputs
        self.input_count += other.input_count
        for i in range(len(other.outputs)):
            self.outputs_high[i] += other.outputs_high[i]
            self.outputs_low[i] += other.outputs_low[i]
            self.outputs[i] += other.outputs[i]

    def any(self) -> bool:
        return bool(
            self.inputs or sum(self.weights) or sum(self.biases) or sum(self.outputs_high)
            or sum(self.outputs_low)
        )

    def report(self) -> str:
        """A small table, one row per layer, for humans sweeping bit widths."""
        lines = [f"inputs: {self.inputs} of {self.input_count} coordinates saturated"]
        lines.append("layer  weights  biases  out>max  out<min  outputs")
        for i in range(len(self.outputs)):
            lines.append(
                f"{i + 1:5d}  {self.weights[i]:7d}  {self.biases[i]:6d}  {self.outputs_high[i]:7d}"
                f"  {self.outputs_low[i]:7d}  {self.outputs[i]:7d}"
            )
        return "\n".join(lines)


class QuantizedNet:
    """Folded weights quantized to one fixed-point format, ready to run bit-exactly.

    ``weights[l]``: (D_{l+1}, D_l) int64, ``biases[l]``: (D_{l+1},) int64.
    """

    def __init__(self, folded, fmt: FixedPoint):
        self.fmt = fmt
        self.widths = tuple(int(d) for d in folded.widths)
        if max(self.widths) > MAX_LAYER_WIDTH:
            raise InputError(
                f"layer widths {self.widths}: the fixed-point model supports widths up to "
                f"{MAX_LAYER_WIDTH}"
            )
        self.weights: list[np.ndarray] = []
        self.biases: list[np.ndarray] = []
        self.weight_sat: list[int] = []
        self.bias_sat: list[int] = []
        for w, b in zip(folded.weights, folded.biases):
            wq, ws = quantize(w, fmt)
            bq, bs = quantize(b, fmt)
            self.weights.append(wq)
            self.biases.append(bq)
            self.weight_sat.append(ws)
            self.bias_sat.append(bs)
        self._bias_shift = [b << fmt.frac for b in self.biases]
        # A layer whose worst-case sum |sum_j w x| + |b << F| stays below 2**53 is exact with one
        # float64 product (W <= 20 on these widths); wider ones use the four-limb products.
        self._direct = [w.shape[1] * (1 << (2 * fmt.bits - 2)) + (1 << (fmt.bits - 1 + fmt.frac))
                        < (1 << 53) for w in self.weights]
        self._operands = [w.T.astype(np.float64) if direct else _split(w)
                          for w, direct in zip(self.weights, self._direct)]

    @property
    def num_layers(self) -> int:
        return len(self.weights)

    @property
    def feature_dim(self) -> int:
        return self.widths[-1]

    def quantize_points(self, points: np.ndarray) -> tuple[np.ndarray, int]:
        return quantize(points, self.fmt)

    def layer(self, l: int, x: np.ndarray) -> tuple[np.ndarray, int, int]:
        """Run layer l (0-based) on integer inputs x (N, D_l); returns (y, n_high, n_low)."""
        if self._direct[l]:
            acc = (x.astype(np.float64) @ self._operands[l]).astype(np.int64) + self._bias_shift[l]
            y = acc >> self.fmt.frac
        else:
            y = _exact_matmul_floor(x, self._operands[l], self._bias_shift[l], self.fmt.frac)
        n_high = int(np.count_nonzero(y > self.fmt.qmax))
        n_low = int(np.count_nonzero(y < self.fmt.qmin))
        # saturate then ReLU: the lower clip is to 0 directly.
        return np.clip(y, 0, self.fmt.qmax), n_high, n_low

    def forward_int(
        self, points_q: np.ndarray, stats: SaturationStats | None = None
    ) -> np.ndarray:
        """Global feature (K,) int64 of integer points (N, 3): the max over points, from 0."""
        return self.forward_int_argmax(points_q, stats)[0]

    def forward_int_argmax(
        self, points_q: np.ndarray, stats: SaturationStats | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Global feature (K,) int64 and its arg-max (K,) int64, the cores' index reply.

        The tie rule is the cores': the index is the first point whose output reaches the
        maximum (a later equal value does not replace it), and 0 for a feature that is 0 at
        every point. It does not depend on W.
        """
        phi = np.zeros(self.feature_dim, dtype=np.int64)
        idx = np.zeros(self.feature_dim, dtype=np.int64)
        if stats is not None:
            stats.weights = list(self.weight_sat)
            stats.biases = list(self.bias_sat)
            stats.outputs_high = [0] * self.num_layers
            stats.outputs_low = [0] * self.num_layers
            stats.outputs = [0] * self.num_layers
        for start in range(0, points_q.shape[0], _POINT_CHUNK):
            x = points_q[start:start + _POINT_CHUNK]
            for l in range(self.num_layers):
                x, n_high, n_low = self.layer(l, x)
                if stats is not None:
                    stats.outputs_high[l] += n_high
                    stats.outputs_low[l] += n_low
                    stats.outputs[l] += x.size
            arg = x.argmax(axis=0)                     # first index of each chunk's max
            top = x[arg, np.arange(x.shape[1])]
            won = top > phi                            # strictly: earlier points keep ties
            phi[won] = top[won]
            idx[won] = arg[won] + start
        return phi, idx

    def features(
        self, points: np.ndarray, stats: SaturationStats | None = None
    ) -> np.ndarray:
        """Quantize real points (N, 3) and return the integer global feature (K,) int64."""
        pq, n_sat = self.quantize_points(points)
        if stats is not None:
            stats.inputs = n_sat
            stats.input_count = pq.size
        return self.forward_int(pq, stats)

    def features_argmax(
        self, points: np.ndarray, stats: SaturationStats | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Quantize real points (N, 3); the integer feature (K,) and its arg-max (K,), int64."""
        pq, n_sat = self.quantize_points(points)
        if stats is not None:
            stats.inputs = n_sat
            stats.input_count = pq.size
        return self.forward_int_argmax(pq, stats)


def float_error_tolerance(folded, fmt: FixedPoint, points: np.ndarray,
                          sigmas: float = 6.0) -> np.ndarray:
    """Per-feature tolerance for |phi_fixed - phi_float|, derived from W and F, (K,).

    Propagates the mean and variance of the fixed-point error along the actual cloud. With x
    the float input of a layer and (mu, var) its input error, the pre-activation error is
        W' e + dW x + db + r,   r uniform in (-2**-F, 0]  (the floor shift)
    so mu' = W' mu + dW x + db - 2**-F / 2 and var' = (W' * W') var + 2**-2F / 12, with dW, db the
    actual quantization errors of W', b' and inputs rounded to 2**-F (var 2**-2F / 12). A neuron
    whose float pre-activation lies below -(|mu'| + sigmas * sd') is 0 in both (ReLU). The
    tolerance of a feature is the largest |mu| + sigmas * sd over the points. Valid while nothing
    saturates (the caller checks SaturationStats).
    """
    lsb = fmt.lsb
    x = np.asarray(points, dtype=np.float64)
    mu = np.zeros_like(x)
    var = np.full_like(x, lsb * lsb / 12.0)
    for w, b in zip(folded.weights, folded.biases):
        dw = fmt.to_real(quantize(w, fmt)[0]) - w
        db = fmt.to_real(quantize(b, fmt)[0]) - b
        a = x @ w.T + b
        mu = mu @ w.T + x @ dw.T + db - 0.5 * lsb
        var = var @ (w * w).T + lsb * lsb / 12.0
        off = a + np.abs(mu) + sigmas * np.sqrt(var) <= 0.0
        mu[off] = 0.0
        var[off] = 0.0
        x = np.maximum(a, 0.0)
    return (np.abs(mu) + sigmas * np.sqrt(var)).max(axis=0)
