"""An independent, deliberately plain implementation of the fixed-point contract
(docs/fixed_point.md).

Python integers only (arbitrary precision), written straight from the rules, sharing no code with
pnlk.quant, so that agreement between the two is evidence rather than tautology. It covers the
mixed formats: activations (W_a, F_a), weights W_w bits with F_w,l per layer; the uniform (W, F)
is W_a = W_w = W, F_a = F_w,l = F.
"""

from __future__ import annotations

import numpy as np

#: F_w,l is searched in 0..31 (regmap.json's max_weight_frac, restated here on purpose).
MAX_WEIGHT_FRAC = 31


def _clip(q: int, bits: int) -> tuple[int, bool]:
    lo, hi = -(2 ** (bits - 1)), 2 ** (bits - 1) - 1
    return max(lo, min(hi, q)), not lo <= q <= hi


def quantize_value(v: float, bits: int, frac: int) -> int:
    q = round(float(v) * (2 ** frac))  # Python's round() on a float rounds half to even
    return _clip(q, bits)[0]


def quantize_array(a, bits: int, frac: int) -> list:
    a = np.asarray(a, dtype=np.float64)
    return [[quantize_value(v, bits, frac) for v in row] for row in a.reshape(a.shape[0], -1)] \
        if a.ndim == 2 else [quantize_value(v, bits, frac) for v in a]


def default_weight_frac(w, weight_bits: int) -> int:
    """The largest F in 0..31 with round(max|w| * 2**F) <= 2**(W_w-1) - 1, else 0."""
    top = max(abs(float(v)) for v in np.asarray(w, dtype=np.float64).ravel())
    for f in range(MAX_WEIGHT_FRAC, -1, -1):
        if round(top * 2 ** f) <= 2 ** (weight_bits - 1) - 1:
            return f
    return 0


def reference_run(folded, points, act_bits: int, act_frac: int, weight_bits: int | None = None,
                  weight_frac=None) -> tuple[list[int], dict]:
    """The integer global feature of ``points`` (N, 3) and the saturation counts.

    ``weight_bits`` None: the uniform format (W_w = W_a, F_w,l = F_a). Otherwise ``weight_frac``
    is a list (one F_w,l per layer), an int (every layer), or None (the default rule). The counts:
    ``inputs`` coordinates, ``weights``/``biases`` per layer (clipped when quantized) and
    ``high``/``low`` per layer (outputs clipped at the top / bottom of the W_a-bit range).
    """
    n_layers = len(folded.weights)
    if weight_bits is None:
        weight_bits, fracs = act_bits, [act_frac] * n_layers
    elif weight_frac is None:
        fracs = [default_weight_frac(w, weight_bits) for w in folded.weights]
    elif isinstance(weight_frac, int):
        fracs = [weight_frac] * n_layers
    else:
        fracs = [int(f) for f in weight_frac]
    stats = {"inputs": 0, "weights": [], "biases": [], "high": [0] * n_layers,
             "low": [0] * n_layers, "fracs": fracs}
    layers = []
    for w, b, fw in zip(folded.weights, folded.biases, fracs):
        wq, bq, nw, nb = [], [], 0, 0
        for row in np.asarray(w, dtype=np.float64):
            out = []
            for v in row:
                q, sat = _clip(round(float(v) * 2 ** fw), weight_bits)
                out.append(q)
                nw += sat
            wq.append(out)
        for v in np.asarray(b, dtype=np.float64):   # biases: the activation format
            q, sat = _clip(round(float(v) * 2 ** act_frac), act_bits)
            bq.append(q)
            nb += sat
        stats["weights"].append(nw)
        stats["biases"].append(nb)
        layers.append((wq, bq, fw))
    phi = [0] * len(folded.biases[-1])
    for p in np.asarray(points, dtype=np.float64):
        x = []
        for v in p:
            q, sat = _clip(round(float(v) * 2 ** act_frac), act_bits)
            x.append(q)
            stats["inputs"] += sat
        for l, (wq, bq, fw) in enumerate(layers):
            y = []
            for row, bias in zip(wq, bq):
                acc = sum(wi * xi for wi, xi in zip(row, x)) + bias * 2 ** fw  # exact
                v, sat = _clip(acc // 2 ** fw, act_bits)  # // is the floor
                if sat:
                    stats["high" if v > 0 else "low"][l] += 1
                y.append(max(v, 0))
            x = y
        phi = [max(u, v) for u, v in zip(phi, x)]
    return phi, stats


def reference_feature(folded, points, bits: int, frac: int, weight_bits: int | None = None,
                      weight_frac=None) -> list[int]:
    """The integer global feature of ``points`` (N, 3) under the contract."""
    return reference_run(folded, points, bits, frac, weight_bits, weight_frac)[0]


def reference_argmax(folded, points, bits: int, frac: int) -> list[int]:
    """The index reply under the cores' tie rule: per feature, the first point whose output
    reaches the maximum (0 when the feature is 0 at every point). Plain Python integers."""
    lo, hi = -(2 ** (bits - 1)), 2 ** (bits - 1) - 1
    layers = [(np.array(quantize_array(w, bits, frac), dtype=object),
               [quantize_value(v, bits, frac) for v in b])
              for w, b in zip(folded.weights, folded.biases)]
    k = folded.weights[-1].shape[0]
    best, where = [0] * k, [0] * k
    for n, p in enumerate(np.asarray(points, dtype=np.float64)):
        x = np.array([quantize_value(v, bits, frac) for v in p], dtype=object)
        for wq, bq in layers:
            x = np.array([max(max(lo, min(hi, (int(a) + (bq[i] << frac)) >> frac)), 0)
                          for i, a in enumerate(wq.dot(x))], dtype=object)
        for i in range(k):
            if int(x[i]) > best[i]:
                best[i], where[i] = int(x[i]), n
    return where


def closed_form_jacobian(weights, points, idx) -> np.ndarray:
    """(K, 6) PointNetLK Jacobian d phi(exp(-x) P) / dx at x = 0, in closed form.

    The formulation of PointNetLK_Revisited (Li, Pontes, Lucey, CVPR 2021), re-derived: the
    feature Jacobian of each selected point is the product of the layers' Jacobians, taken on the
    *unfolded* network (FC, then BatchNorm as its own diagonal, then the ReLU's 0/1 diagonal),
    accumulated from the output back to the input one feature row at a time (reverse order, not
    the library's forward tangents); the warp Jacobian comes from the se(3) generators G_i,
    d(exp(-x) p)/dx_i = -G_i p, not from the cross-product form. Shares no code with
    pnlk.registration.jacobian.
    """
    P = np.asarray(points, dtype=np.float64)
    layers = weights.layers
    k_dim = layers[-1].weight.shape[0]
    gens = np.zeros((6, 4, 4))
    for i, (a, b) in enumerate(((2, 1), (0, 2), (1, 0))):     # so(3): e_x, e_y, e_z
        gens[i, a, b], gens[i, b, a] = 1.0, -1.0
    for i in range(3):                                       # translations
        gens[3 + i, i, 3] = 1.0
    J = np.zeros((k_dim, 6))
    for kk in range(k_dim):
        p = P[idx[kk]]
        # forward through the unfolded layers, keeping each layer's diagonal (BN scale * ReLU')
        x, diags = p, []
        for lp in layers:
            a = lp.weight @ x + lp.bias
            s = np.ones_like(a)
            if lp.has_bn:
                s = lp.bn_weight / np.sqrt(lp.bn_var + weights.bn_eps)
                a = (a - lp.bn_mean) * s + lp.bn_bias
            diags.append(s * (a > 0))
            x = np.maximum(a, 0.0)
        row = np.zeros(k_dim)
        row[kk] = 1.0
        for lp, d in zip(reversed(layers), reversed(diags)):
            row = (row * d) @ lp.weight                     # back through ReLU', BN, FC
        ph = np.append(p, 1.0)
        warp = np.stack([-(G @ ph)[:3] for G in gens], axis=1)   # (3, 6)
        J[kk] = row @ warp
    return J
