"""An independent, deliberately plain implementation of the fixed-point contract
(docs/fixed_point.md).

Python integers only (arbitrary precision), written straight from the rules, sharing no code with
pnlk.quant, so that agreement between the two is evidence rather than tautology.
"""

from __future__ import annotations

import numpy as np


def quantize_value(v: float, bits: int, frac: int) -> int:
    q = round(float(v) * (2 ** frac))  # Python's round() on a float rounds half to even
    return max(-(2 ** (bits - 1)), min(2 ** (bits - 1) - 1, q))


def quantize_array(a, bits: int, frac: int) -> list:
    a = np.asarray(a, dtype=np.float64)
    return [[quantize_value(v, bits, frac) for v in row] for row in a.reshape(a.shape[0], -1)] \
        if a.ndim == 2 else [quantize_value(v, bits, frac) for v in a]


def reference_feature(folded, points, bits: int, frac: int) -> list[int]:
    """The integer global feature of ``points`` (N, 3) under the DESIGN.md semantics."""
    lo, hi = -(2 ** (bits - 1)), 2 ** (bits - 1) - 1
    layers = []
    for w, b in zip(folded.weights, folded.biases):
        wq = np.array(quantize_array(w, bits, frac), dtype=object)
        bq = [quantize_value(v, bits, frac) for v in b]
        layers.append((wq, bq))
    phi = [0] * folded.weights[-1].shape[0]
    for p in np.asarray(points, dtype=np.float64):
        x = np.array([quantize_value(v, bits, frac) for v in p], dtype=object)
        for wq, bq in layers:
            acc = wq.dot(x)  # object dtype: exact Python-int sums
            y = []
            for i, a in enumerate(acc):
                a = int(a) + (bq[i] << frac)
                v = a >> frac  # floor shift
                v = max(lo, min(hi, v))
                y.append(max(v, 0))
            x = np.array(y, dtype=object)
        phi = [max(u, int(v)) for u, v in zip(phi, x)]
    return phi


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
